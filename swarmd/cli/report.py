"""``swarmd report``: a live mission's outputs (metrics.json, trajectory.npz, the figures)
rebuilt from what is on disk, for a swarmd that died before writing them (swarmd.daemon.rebuild).

`swarmd report DIR` reads DIR's tick journal (ticks.jsonl, which names its mission), or, without
one, DIR's flight.tlog with `--mission`; `swarmd report X.tlog --mission M.json --out D` works
on any tlog. Outputs that exist are never replaced: the command refuses, naming them."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from swarmd.daemon.rebuild import from_journal, from_tlog
from swarmd.daemon.ticklog import NAME as TICKS
from swarmd.daemon.ticklog import read
from swarmd.errors import ConfigError
from swarmd.mission import load_mission
from swarmd.record.figures import write_figures
from swarmd.record.output import trajectory_arrays, write_metrics, write_npz

TLOG = "flight.tlog"
OUTPUTS = ("metrics.json", "trajectory.npz", "trajectories.png", "timeseries.png")


def run_report(args: argparse.Namespace) -> int:
    """Handler of ``swarmd report``."""
    source = Path(args.source)
    if source.is_dir():
        journal, tlog = source / TICKS, source / TLOG
        out = Path(args.out) if args.out else source
    elif source.is_file():
        journal, tlog = None, source
        if not args.out:
            raise ConfigError(f"{source}: a tlog's outputs need --out DIR")
        out = Path(args.out)
    else:
        raise ConfigError(f"{source}: no such folder or tlog")
    if journal is not None and journal.is_file():
        j = read(journal)
        mission = j.mission
        if args.mission:
            print(f"note       {journal} names its mission: --mission is not used", file=sys.stderr)
        metrics, traj = from_journal(j)
    elif tlog.is_file():
        if not args.mission:
            where = f"{source} has no {TICKS}" if journal is not None else f"{source} is a tlog"
            raise ConfigError(f"{where}: say which mission was flown with --mission FILE")
        mission = load_mission(args.mission)
        metrics, traj = from_tlog(tlog, mission)
    else:
        raise ConfigError(f"{source}: neither {TICKS} nor {TLOG} in it: nothing to rebuild")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out: cannot create directory {str(out)!r}: {exc.strerror}") from None
    there = [str(out / name) for name in OUTPUTS if (out / name).exists()]
    if there:
        raise ConfigError(
            f"{', '.join(there)}: already there; report never replaces outputs (use --out DIR)"
        )
    written = [out / "metrics.json", out / "trajectory.npz"]
    write_metrics(written[0], metrics)
    write_npz(written[1], trajectory_arrays(traj))
    if not args.no_figures and traj.t.size:
        title = f"{mission.name} (live, rebuilt)"
        s, target = mission.spacing, mission.target
        written += write_figures(traj, s.r, s.eps, target.r_ft, title, out)
    rebuilt = metrics["rebuilt"]
    unknown = len(rebuilt["unknown"])
    print(
        f"rebuilt    {rebuilt['ticks']} ticks from {', '.join(rebuilt['from'])}; ended: "
        f"{metrics['ended'] or 'not recorded (swarmd died mid-flight)'}; {unknown} metrics "
        "unknown from what is on disk (null)"
    )
    print(f"outputs    {', '.join(str(p) for p in written)}")
    return 0


def add_report_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd report DIR | X.tlog [--mission M.json] [--out D]``."""
    parser = commands.add_parser(
        "report",
        help="rebuild a live run's metrics, trajectory and figures from its folder or a tlog",
    )
    parser.add_argument(
        "source", metavar="DIR|TLOG", help=f"a `swarmd run --out` folder ({TICKS}, {TLOG})"
    )
    parser.add_argument(
        "--mission", metavar="MISSION", help="the mission flown (needed without a tick journal)"
    )
    parser.add_argument("--out", metavar="DIR", help="where the outputs go (default: DIR)")
    parser.add_argument("--no-figures", action="store_true", help="skip the two PNG figures")
    parser.set_defaults(handler=run_report)
