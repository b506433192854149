"""``swarmd simulate``: fly a mission offline and write its outputs."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from tqdm import tqdm

from swarmd import cache
from swarmd.core.jit import COMPILED
from swarmd.errors import ConfigError
from swarmd.mission import load_mission
from swarmd.record.figures import write_figures
from swarmd.record.output import summary, trajectory_arrays, write_metrics, write_npz
from swarmd.sim.runner import Progress, simulate


def _seed(text: str) -> int:
    """argparse type for --seed: a non-negative integer."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {value}")
    return value


def _progress_bar(label: str, enabled: bool) -> tqdm[None]:
    """A tqdm bar on stderr; tqdm leaves it out when stderr is not a terminal."""
    return tqdm(
        total=1,
        desc=label,
        unit="tick",
        file=sys.stderr,
        leave=False,
        disable=None if enabled else True,
    )


def _callback(bar: tqdm[None]) -> Progress:
    def update(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    return update


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``swarmd simulate``."""
    if args.uncompiled and COMPILED:
        return _uncompiled(args)
    mission = load_mission(args.mission)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out: cannot create directory {str(out)!r}: {exc.strerror}") from None
    if not args.quiet and cache.cold():  # else the bar stands still with no word for 40 s
        print(cache.COMPILING, file=sys.stderr, flush=True)
    with _progress_bar(mission.name, not args.quiet) as bar:
        result = simulate(mission, args.seed, progress=_callback(bar), wire=args.wire)
    traj = result.trajectory
    assert traj is not None
    written = [out / "metrics.json", out / "trajectory.npz", out / "mission.json"]
    write_metrics(written[0], result.metrics)
    write_npz(written[1], trajectory_arrays(traj))
    flown = mission.model_copy(update={"seed": result.seed})  # what `swarmd replay` shows
    written[2].write_text(flown.model_dump_json(indent=2) + "\n", encoding="utf-8")
    spacing, target = mission.spacing, mission.target
    if not args.no_figures:
        title = f"{mission.name} (seed {result.seed})"
        written += write_figures(traj, spacing.r, spacing.eps, target.r_ft, title, out)
    print(summary(result.metrics, spacing.r, spacing.eps, target.r_ft))
    print(f"outputs    {', '.join(str(p) for p in written)}")
    return 0


def _uncompiled(args: argparse.Namespace) -> int:
    """The same command in a child process whose laws run as plain Python: numba reads
    NUMBA_DISABLE_JIT once, when it is first imported, so this process cannot switch."""
    argv = [sys.executable, "-m", "swarmd.cli", "simulate", args.mission, "--out", args.out]
    argv += [] if args.seed is None else ["--seed", str(args.seed)]
    argv += ["--no-figures"] * args.no_figures + ["--quiet"] * args.quiet + ["--wire"] * args.wire
    return subprocess.call(argv, env={**os.environ, "NUMBA_DISABLE_JIT": "1"})


def add_simulate_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd simulate MISSION --out DIR [--seed S]``."""
    parser = commands.add_parser(
        "simulate", help="fly a mission offline with the model core and write its outputs"
    )
    parser.add_argument("mission", metavar="MISSION", help="mission JSON file")
    parser.add_argument(
        "--out", metavar="DIR", required=True, help="directory for metrics, trajectory, figures"
    )
    parser.add_argument(
        "--seed", type=_seed, default=None, help="override the mission's seed (integer >= 0)"
    )
    parser.add_argument(
        "--uncompiled",
        action="store_true",
        help="run the laws as plain Python (NUMBA_DISABLE_JIT=1), to step through them with a "
        "debugger: the same laws and results, a hundred times slower",
    )
    parser.add_argument(
        "--wire",
        action="store_true",
        help="fly through MAVLink's wire as a lockstep live flight does: positions read at "
        "1e-7 degree, yaws and setpoints at float32 (swarmd.sim.wire); tick by tick, slower",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the two PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run_simulate)
