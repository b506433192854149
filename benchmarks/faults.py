"""A paper mission flown live under faults: what loss, latency and lost vehicles cost.

For each case a fresh sim-autopilot (its own process, the link impaired by its transport: the
`--loss`, `--latency-ms`/`--jitter-ms` flags, or a mission `process_death` fault) and a fresh
`swarmd run` (another process) fly the mission over UDP on 127.0.0.1, as in the field, at
`--time-scale` (both processes). The table gives, from swarmd's metrics.json: how the mission
ended, survivors, spacing compliance, minimum separation, time to target (mission s), swarmd's
late ticks, and the vehicles that left the network (fell out of OFFBOARD, or lost the link or
arming: swarmd's events; leave events / distinct vehicles); and the datagrams the faults
dropped (sim-autopilot's stats). Numbers depend on the machine's load: on a shared machine
(other processes on the cores) late ticks and bring-up times are noisy.

Run: `nice .venv/bin/python benchmarks/faults.py [--mission missions/fig11-spread.json]
[--time-scale 2] [--cases clean loss-20 ...]`.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarmd.daemon.demo import free_ports, stop_fleet
from swarmd.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "fig11-spread.json"
DEATH_AT = 10.0  # mission s: the lost vehicles' processes die (and never come back)
TIMEOUT = 300.0  # wall s for one case


@dataclass(frozen=True)
class Case:
    """One fault: sim-autopilot flags, or a share of the fleet whose processes die."""

    name: str
    flags: tuple[str, ...] = ()
    lost_share: float = 0.0
    faults: list[dict[str, Any]] = field(default_factory=list)


CASES = [
    Case("clean"),
    Case("loss-5", ("--loss", "0.05")),
    Case("loss-20", ("--loss", "0.2")),
    Case("loss-40", ("--loss", "0.4")),
    Case("latency-50", ("--latency-ms", "50", "--jitter-ms", "25")),
    Case("latency-100", ("--latency-ms", "100", "--jitter-ms", "50")),
    Case("latency-300", ("--latency-ms", "300", "--jitter-ms", "100")),
    Case("lost-10%", lost_share=0.1),
]


def mission_data(path: Path, case: Case) -> dict[str, Any]:
    """The mission, with process deaths for the case's share of the fleet (rounded up)."""
    data = load_mission(path).model_dump(mode="json")
    n = data["fleet"]["count"]
    lost = math.ceil(case.lost_share * n)
    # The last indices of the grid: the far corner from the target, so they die mid-flight.
    data["faults"] = list(data["faults"]) + [
        {"kind": "process_death", "vehicle": i, "start_s": DEATH_AT, "end_s": None}
        for i in range(n - lost, n)
    ]
    return data


def stats_of(stderr: str) -> dict[str, str]:
    """sim-autopilot's last stats line as a dict."""
    lines = [ln for ln in stderr.splitlines() if ln.startswith("sim-autopilot stats: ")]
    if not lines:
        return {}
    return dict(kv.split("=", 1) for kv in lines[-1].split(": ", 1)[1].split(", "))


def left(events: list[str]) -> tuple[int, int]:
    """Leave events other than termination, and the distinct vehicles that left."""
    leaving = [e for e in events if "left the network" in e and "flight terminated" not in e]
    who = {e.split("left the network")[0].split("s  ", 1)[-1].strip() for e in leaving}
    return len(leaving), len(who)


def one(path: Path, case: Case, scale: float) -> dict[str, Any]:
    """Fly one case; the row of the table."""
    port = free_ports(1, 19540)
    with tempfile.TemporaryDirectory() as tmp:
        mission = Path(tmp) / path.name
        mission.write_text(json.dumps(mission_data(path, case)))
        out = Path(tmp) / "out"
        sim = subprocess.Popen(
            [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(mission),
             "--connect", f"udp:127.0.0.1:{port}", "--time-scale", f"{scale:g}", *case.flags],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        wall0 = time.monotonic()
        try:
            run = subprocess.run(
                [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(mission),
                 "--listen", f"udp:127.0.0.1:{port}", "--out", str(out),
                 "--time-scale", f"{scale:g}", "--no-figures"],
                capture_output=True, text=True, timeout=TIMEOUT, check=False,
            )  # fmt: skip
        finally:
            stop_fleet(sim)  # type: ignore[arg-type]
        wall = time.monotonic() - wall0
        _, sim_err = sim.communicate(timeout=30)
        metrics_path = out / "metrics.json"
        if not metrics_path.exists():
            tail = (run.stderr or "").strip().splitlines()[-3:]
            return {"case": case.name, "exit": run.returncode, "error": " | ".join(tail)}
        metrics = json.loads(metrics_path.read_text())
    events = metrics.get("events", [])
    leaves, leavers = left(events)
    stats = stats_of(sim_err)
    return {
        "case": case.name,
        "exit": run.returncode,
        "ended": metrics.get("ended"),
        "survivors": metrics.get("survivors"),
        "fleet": metrics.get("fleet_size"),
        "flown": metrics.get("vehicles_flown"),
        "compliance": metrics.get("spacing_compliance"),
        "min_sep": metrics.get("min_separation"),
        "t_target": metrics.get("time_to_target_s"),
        "late": metrics.get("late_tick_fraction"),
        "leaves": leaves,
        "leavers": leavers,
        "dropped": int(stats.get("fault_dropped", 0)),
        "deaths": int(stats.get("deaths", 0)),
        "wall_s": wall,
        "failures": metrics.get("bring_up_failures") or {},
    }


def _num(value: Any, fmt: str, width: int) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:{width}{fmt}}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", type=Path, default=MISSION, help="mission JSON file")
    parser.add_argument(
        "--time-scale", type=float, default=2.0, help="both processes' scale (default 2x)"
    )
    parser.add_argument(
        "--cases", nargs="+", choices=[c.name for c in CASES], help="a subset, by name"
    )
    args = parser.parse_args()
    cases = [c for c in CASES if not args.cases or c.name in args.cases]
    m = load_mission(args.mission)
    print(f"# {m.name}: {m.fleet.count} vehicles, live over UDP on 127.0.0.1, sim-autopilot and "
          f"swarmd run as separate processes at {args.time_scale:g}x; r = {m.spacing.r:g} m, "
          f"r/2 = {m.spacing.r / 2:g} m")  # fmt: skip
    header = (
        f"{'case':<12} {'ended':<24} {'surv':>5} {'compl':>6} {'min sep':>8} {'t target':>9} "
        f"{'late %':>7} {'left (veh)':>11} {'dropped':>8} {'wall s':>7}"
    )
    print(header)
    print("-" * len(header))
    for case in cases:
        r = one(args.mission, case, args.time_scale)
        if "error" in r:
            print(f"{r['case']:<12} swarmd exited {r['exit']} without metrics: {r['error']}")
            continue
        late = None if r["late"] is None else 100.0 * r["late"]
        print(
            f"{r['case']:<12} {str(r['ended'])[:24]:<24} {r['survivors']:>2}/{r['fleet']:<2} "
            f"{_num(r['compliance'], '.3f', 6)} {_num(r['min_sep'], '.2f', 8)} "
            f"{_num(r['t_target'], '.1f', 9)} {_num(late, '.2f', 7)} "
            f"{r['leaves']:>6} ({r['leavers']:>2}) {r['dropped']:>8} {r['wall_s']:7.1f}",
            flush=True,
        )
        if r["failures"]:
            print(f"{'':<12} not flown: {r['failures']}")


if __name__ == "__main__":
    main()
