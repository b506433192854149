"""Lockstep (sim_autopilot.lockstep): how much faster than real time a live mission flies when
the world steps on swarmd's setpoints, beside real time and the offline simulator.

For each fleet size N, sim-autopilot --lockstep and swarmd run --lockstep fly, as separate
processes on loopback, the attack scenario's fleet grown to N on its grid for a 200 s mission
(no predators, the target out of reach: the mission flies its whole duration, as in
benchmarks/live.py). `mission wall` is swarmd's wall time from its first tick to its last
(metrics.json's wall_time_s); `run wall` the whole command's, with the bring-up (arming,
taking off) and the landing, which step at --bring-up-scale times real time (nobody is
waited for then). The baselines, measured in the same run: real time (the mission's own
200 s), and `swarmd simulate` of the same mission (the compiled laws with no MAVLink at all).
Target (issue 15): the 200 s mission at N = 254 in less than 200 s of wall time.

Run: `.venv/bin/python benchmarks/lockstep.py [--sizes 25 254] [--duration 200]
[--fleet '--processes 2 --ports network']` (the fleet's layout: one process and a socket per
vehicle by default).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from swarmd.daemon.demo import free_ports
from swarmd.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]
TARGET_N = 254


def mission_data(n: int, duration: float) -> dict[str, Any]:
    data = load_mission(ROOT / "missions" / "attack.json").model_dump(mode="json")
    data["fleet"]["count"] = n
    data["fleet"]["altitude"] = 5.0
    data["predators"]["agents"] = []
    data["target"]["position"] = [0.0, 20000.0]
    data["duration"] = duration
    return data


def one(n: int, duration: float, scale: float, fleet: list[str]) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mission.json"
        path.write_text(json.dumps(mission_data(n, duration)))
        port = free_ports(1, 15740)
        t0 = time.perf_counter()
        sim = subprocess.Popen(
            [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(path),
             "--connect", f"udp:127.0.0.1:{port}", "--lockstep", "--time-scale", f"{scale:g}",
             *fleet],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            run = subprocess.run(
                [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(path),
                 "--listen", f"udp:127.0.0.1:{port}", "--out", f"{tmp}/live", "--lockstep",
                 "--no-gcs", "--quiet"],
                capture_output=True, text=True, check=False,
            )  # fmt: skip
            run_wall = time.perf_counter() - t0
        finally:
            sim.terminate()
            _, sim_log = sim.communicate(timeout=60)
        if run.returncode != 0:
            raise SystemExit(f"N = {n}: swarmd run failed:\n{run.stdout}{run.stderr}")
        live = json.loads((Path(tmp) / "live" / "metrics.json").read_text())
        offline_out = Path(tmp) / "offline"
        t1 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "swarmd.cli", "simulate", str(path),
             "--out", str(offline_out), "--no-figures", "--quiet"],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        offline_wall = time.perf_counter() - t1
        offline = json.loads(next(offline_out.rglob("metrics.json")).read_text())
    stats = [line for line in sim_log.splitlines() if "lockstep_timeouts" in line]
    waited = stats[-1].split("lockstep_timeouts=")[1].split(",")[0] if stats else "?"
    return {
        "n": n,
        "sim_s": live["sim_time_s"],
        "ticks": live["ticks"],
        "mission_wall_s": live["wall_time_s"],
        "run_wall_s": run_wall,
        "offline_wall_s": offline["wall_time_s"],
        "offline_process_s": offline_wall,
        "swarmd_timeouts": live["lockstep_timeouts"],
        "sim_timeouts": waited,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[25, 254], help="fleet sizes")
    parser.add_argument("--duration", type=float, default=200.0, help="mission seconds")
    parser.add_argument(
        "--bring-up-scale", type=float, default=10.0, help="sim-autopilot --time-scale"
    )
    parser.add_argument(
        "--fleet",
        default="",
        help="more sim-autopilot flags, e.g. '--processes 2' or '--ports network'",
    )
    args = parser.parse_args()
    fleet = shlex.split(args.fleet)
    print(f"# a {args.duration:g} s mission under lockstep (sim-autopilot --lockstep "
          f"--time-scale {args.bring_up_scale:g}{' ' * bool(fleet)}{args.fleet}, swarmd run "
          "--lockstep), beside real time and swarmd simulate")  # fmt: skip
    header = (
        f"{'N':>5} {'ticks':>6} {'mission wall s':>15} {'x real time':>12} {'run wall s':>11} "
        f"{'simulate s':>11} {'lockstep waits (swarmd/sim)':>28}   target"
    )
    print(header)
    print("-" * len(header))
    for n in args.sizes:
        r = one(n, args.duration, args.bring_up_scale, fleet)
        target = ""
        if n == TARGET_N:
            met = r["mission_wall_s"] < args.duration
            target = f"{args.duration:g} s in < {args.duration:g} s wall " + (
                "(met)" if met else "(missed)"
            )
        print(
            f"{n:5d} {r['ticks']:6d} {r['mission_wall_s']:15.1f} "
            f"{r['sim_s'] / r['mission_wall_s']:12.1f} {r['run_wall_s']:11.1f} "
            f"{r['offline_wall_s']:11.2f} {r['swarmd_timeouts']:>13}/{r['sim_timeouts']:<14}"
            f"   {target}"
        )


if __name__ == "__main__":
    main()
