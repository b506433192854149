"""The live daemon at 10 Hz in real time: how late its ticks are and how long they take.

For each fleet size N, a fresh process starts sim-autopilot (its own process, as in the field)
with the attack scenario's fleet grown to N on its grid, and flies it with `swarmd run`'s
Daemon on loopback. Once the mission has started (every vehicle in OFFBOARD), the guidance
loop is measured for `--seconds` of wall time: late ticks (setpoints out more than a tenth of
a period after the deadline), tick latency (newest telemetry read to the last setpoint sent)
p50 / p99, and the CPU of swarmd and of the simulator (process time over wall time; one core
= 100 %). The mission is then stopped with a hold. Targets: issue 4 at N = 254, < 0.1 % late
ticks and p99 <= 5 ms; issue 15 at N = 1000 (4 MAVLink networks), < 0.5 % late ticks, p99 <=
10 ms, swarmd <= 60 % of a core. A fleet whose mission has not started within
`--start-timeout` (the simulator cannot keep up) is reported as such, with how many vehicles
swarmd heard, instead of waiting for ever.

Each size is flown twice (`--ports both`): with a UDP port per vehicle, as PX4 SITL has it (the
baseline), and with one port per MAVLink network (`sim-autopilot --ports network`), as a fleet
is reached through a radio or a MAVLink router in the field, frames packed into datagrams of at
most 1,400 bytes both ways.

On a machine with two cores or more each process gets a core of its own (sched_setaffinity:
swarmd on CPU 0, the simulator on CPU 1), as they would have on separate machines in the field;
`--shared` lets the scheduler move them, which on this 2-core machine costs the tail: the
simulator's 254 sockets and the daemon's loop then take turns on the same caches.
Run: `.venv/bin/python benchmarks/live.py [--seconds S] [--shared] [--ports vehicle|network|both]`.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from swarmd.daemon.daemon import Daemon
from swarmd.daemon.demo import free_ports, stop_fleet
from swarmd.daemon.settings import READ_PAUSE, Settings
from swarmd.mission import load_mission, mission_from_data

SIZES = [25, 254, 508, 1000]
TARGETS = {  # N: (late %, p99 ms, swarmd CPU %), below which the size is on target
    254: (0.1, 5.0, math.inf),
    1000: (0.5, 10.0, 60.0),
}
ROOT = Path(__file__).resolve().parents[1]


def proc_cpu_s(pid: int) -> float:
    """User + system CPU seconds of process `pid` and its live children (Linux /proc): the
    simulator's link processes with `--sim-processes`."""
    total = 0.0
    for p in [pid, *_children(pid)]:
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def pinned() -> bool:
    """Whether swarmd and the simulator can each have a core."""
    return len(os.sched_getaffinity(0)) >= 2


def one(
    n: int,
    seconds: float,
    pin: bool,
    start_timeout: float,
    sims: int,
    ports: str,
    read_pause: float = READ_PAUSE,
) -> dict[str, Any]:
    data = load_mission(ROOT / "missions" / "attack.json").model_dump(mode="json")
    data["fleet"]["count"] = n
    data["fleet"]["altitude"] = 5.0  # a short climb: the loop is what is measured
    # No predators: in the grown grid they start among the vehicles and catch some still on
    # the ground, and "flown" would measure the scenario instead of the daemon.
    data["predators"]["agents"] = []
    # Out of reach: a fleet gathered on the target ends the mission, and the measurement with it.
    data["target"]["position"] = [0.0, 20000.0]
    data["duration"] = 3600.0
    mission = mission_from_data(data)
    port = free_ports(1, 15540)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mission.json"
        path.write_text(json.dumps(data))
        sim = subprocess.Popen(
            [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(path),
             "--connect", f"udp:127.0.0.1:{port}", *(["--processes", str(sims)] * (sims > 1)),
             *(["--ports", ports] * (ports != "vehicle"))],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )  # fmt: skip
        if pin:
            cpus = sorted(os.sched_getaffinity(0))
            os.sched_setaffinity(0, {cpus[0]})
            os.sched_setaffinity(sim.pid, {cpus[1]})
        try:
            settings = Settings(mission, listen=("127.0.0.1", port), discovery_timeout=60.0,
                                read_pause=read_pause)  # fmt: skip
            return asyncio.run(_measure(settings, sim.pid, n, seconds, start_timeout))
        finally:
            stop_fleet(sim)


async def _measure(
    settings: Settings, pid: int, n: int, seconds: float, start_timeout: float
) -> dict[str, Any]:
    daemon = Daemon(settings)
    task = asyncio.create_task(daemon.run())
    deadline = time.perf_counter() + start_timeout
    while daemon.sortie.mission_t0 is None:
        if task.done():
            task.result()
        if time.perf_counter() > deadline:
            heard = len(daemon.roster.candidates)
            daemon.stop("benchmark", land=False)
            await task
            why = f"mission not started within {start_timeout:g} s ({heard} of {n} vehicles heard)"
            return {"n": n, "not_started": why}
        await asyncio.sleep(0.05)
    await asyncio.sleep(1.0)  # warm-up
    t0 = daemon.sortie.timing
    ticks0, late0 = len(t0.latency), t0.late
    cpu0, sim0, wall0 = time.process_time(), proc_cpu_s(pid), time.perf_counter()
    await asyncio.sleep(seconds)
    wall = time.perf_counter() - wall0
    cpu, sim_cpu = time.process_time() - cpu0, proc_cpu_s(pid) - sim0
    lat = sorted(daemon.sortie.timing.latency[ticks0:])
    sending = sorted(daemon.sortie.timing.sending[ticks0:])
    late = daemon.sortie.timing.late - late0
    behind = sorted(daemon.sortie.timing.behind[ticks0:])
    daemon.stop("benchmark", land=False)
    await task

    def pct(q: float, xs: list[float] = lat) -> float:
        return xs[min(len(xs) - 1, round(q * (len(xs) - 1)))] * 1e3

    return {
        "n": n,
        "flown": int(daemon.sortie.flying.sum()),
        "ticks": len(lat),
        "rate": len(lat) / wall,
        "late_pct": 100.0 * late / max(len(lat), 1),
        "p50_ms": pct(0.50),
        "p99_ms": pct(0.99),
        "send_p50_ms": pct(0.50, sending),
        "send_p99_ms": pct(0.99, sending),
        "behind_p99_ms": pct(0.99, behind),
        "behind_max_ms": behind[-1] * 1e3 if behind else None,
        "swarmd_cpu_pct": 100.0 * cpu / wall,
        "sim_cpu_pct": 100.0 * sim_cpu / wall,
        "failures": sorted(set(daemon.sortie.failures.values())),
        "ended": daemon.sortie.ended,
        "events": daemon.sortie.events[-5:],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="measured wall time per size")
    parser.add_argument("--sizes", type=int, nargs="+", default=SIZES, help="fleet sizes")
    parser.add_argument(
        "--shared", action="store_true", help="do not give each process a core of its own"
    )
    parser.add_argument(
        "--start-timeout", type=float, default=300.0, help="wall s to wait for the mission"
    )
    parser.add_argument(
        "--sim-processes",
        type=int,
        default=1,
        help="sim-autopilot --processes K: the fleet over K processes (all on the simulator's "
        "core when pinned)",
    )
    parser.add_argument(
        "--ports",
        choices=["vehicle", "network", "both"],
        default="both",
        help="sim-autopilot --ports: a UDP port per vehicle (PX4 SITL's layout, the baseline), "
        "one per MAVLink network (a router's or radio's: frames packed), or both, each size "
        "(default both)",
    )
    parser.add_argument(
        "--read-pause",
        type=float,
        nargs="+",
        default=[READ_PAUSE * 1e3],
        metavar="MS",
        help="swarmd's pause in reading before each deadline (ms; swarmd.daemon.loop), each "
        "size flown with each (0: reading never paused, as before; default the daemon's)",
    )
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    pin = pinned() and not args.shared
    if args.one:
        r = one(args.one, args.seconds, pin, args.start_timeout, args.sim_processes, args.ports,
                args.read_pause[0] / 1e3)  # fmt: skip
        print(json.dumps(r))
        return
    layouts = ["vehicle", "network"] if args.ports == "both" else [args.ports]
    cores = "one core each (swarmd CPU 0, simulator CPU 1)" if pin else "cores shared"
    print(f"# swarmd run on loopback, guidance at 10 Hz in real time, {args.seconds:g} s "
          f"measured per size after the fleet is in OFFBOARD; {cores}")  # fmt: skip
    header = (
        f"{'N':>5} {'ports':>8} {'pause':>6} {'flown':>6} {'ticks/s':>8} {'late %':>7} "
        f"{'p50 ms':>7} {'p99 ms':>7} {'out p99/max ms':>15} {'swarmd CPU %':>13} "
        f"{'sim CPU %':>10}   target"
    )
    print(header)
    print("-" * len(header))
    for n, layout, pause in itertools.product(args.sizes, layouts, args.read_pause):
        out = subprocess.run(
            [
                sys.executable,
                __file__,
                "--one",
                str(n),
                "--seconds",
                str(args.seconds),
                "--start-timeout",
                str(args.start_timeout),
                "--sim-processes",
                str(args.sim_processes),
                "--ports",
                layout,
                "--read-pause",
                str(pause),
            ]
            + (["--shared"] if args.shared else []),
            capture_output=True,
            text=True,
            check=True,
        )
        r = json.loads(out.stdout.strip().splitlines()[-1])
        if "not_started" in r:
            print(f"{n:5d} {layout:>8} {pause:4g}ms   {r['not_started']}")
            continue
        target = ""
        if n in TARGETS:
            late, p99, cpu = TARGETS[n]
            met = r["late_pct"] < late and r["p99_ms"] <= p99 and r["swarmd_cpu_pct"] <= cpu
            target = f"late < {late} %, p99 <= {p99} ms" + (
                f", CPU <= {cpu:g} %" if math.isfinite(cpu) else ""
            )
            target += " (met)" if met else " (missed)"
        print(
            f"{r['n']:5d} {layout:>8} {pause:4g}ms {r['flown']:6d} {r['rate']:8.2f} "
            f"{r['late_pct']:7.2f} {r['p50_ms']:7.2f} {r['p99_ms']:7.2f} "
            f"{r['behind_p99_ms']:7.2f}/{r['behind_max_ms']:<7.2f} "
            f"{r['swarmd_cpu_pct']:13.1f} {r['sim_cpu_pct']:10.1f}   {target}"
        )
        if r["failures"]:
            print(f"      not flown: {'; '.join(r['failures'])}")


if __name__ == "__main__":
    main()
