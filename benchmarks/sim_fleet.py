"""How many simulated vehicles one sim-autopilot process hosts, with full telemetry.

Each fleet size runs in a fresh subprocess: the mission's world (the attack scenario's fleet
grown to N on a 4 m grid, its two predators, the target) is served by `FleetHost` for a few
seconds of wall time, every vehicle streaming PX4's default telemetry with its position
messages (GLOBAL_POSITION_INT, LOCAL_POSITION_NED) raised to 10 Hz, into sink sockets nobody
reads (the kernel drops what overflows; the sending is what costs). Reported: the physics rate
kept against the one asked for, late ticks, CPU per vehicle (process time over wall time, one
core = 100 %), datagrams per second, and resident memory per vehicle (RSS growth from before
the host was built, over N; that growth includes what every fleet loads once, the compiled
laws, so the figure to hold to the target is the marginal one printed under the table: the
growth from the smallest fleet to the largest over the vehicles added). Target (issue 3): 1000
vehicles on one core at 10 Hz position telemetry, <= 50 KiB per vehicle.
Run: `.venv/bin/python benchmarks/sim_fleet.py [--seconds S]`.

Then the same fleets split over K processes (`--processes K`, default 2, as `sim-autopilot
--processes K` splits them: the world's process serves the first slice and steps the physics,
K - 1 link processes the rest, each tick exchanged over TCP on loopback): the physics rate the
world's process keeps, its late ticks, the CPU of each process, and the memory per vehicle
summed over the processes. Target (issue 15): 10 ticks/s at N = 1000 with full telemetry.

Last, the first table's fleets with a UDP port per MAVLink network (`--ports network`, as behind
a radio or a router): the same frames, packed into datagrams of at most 1,400 bytes.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import resource
import socket
import subprocess
import sys
import time
from typing import Any

from sim_autopilot import telemetry
from sim_autopilot.cli import split
from sim_autopilot.fleet import FleetHost
from sim_autopilot.netport import NetworkPorts
from sim_autopilot.slicehost import SliceHost
from swarmd.cli.types import IDS_PER_NETWORK
from swarmd.mavlink import msg_id
from swarmd.mission import load_mission, mission_from_data

SIZES = [25, 254, 1000]
SPLIT_SIZES = [254, 1000]
RATE_HZ = 10.0  # physics ticks per second asked for (the mission's dt)
POSITION_HZ = 10.0


def rss_kib() -> int:
    """Current resident set size of this process, KiB (Linux /proc)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() // 1024


def grown(n: int) -> Any:
    """The attack scenario's mission with its fleet grown to n."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, min(hard, n + 256)), hard))
    base = load_mission("missions/attack.json").model_dump(mode="json")
    base["fleet"]["count"] = n
    return mission_from_data(base)


def instrument(host: FleetHost, sent: list[int]) -> None:
    """Position telemetry at POSITION_HZ on every vehicle, and every datagram counted."""
    now = host.clock.now()
    for sim in host.vehicles:
        for name in ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"):
            sim.state = telemetry.reschedule(sim.state, msg_id(name), 1 / POSITION_HZ, now)
        original = sim.transport.send

        def counting(data: bytes, addr: Any, original: Any = original) -> None:
            sent[0] += 1
            original(data, addr)

        sim.transport.send = counting  # type: ignore[method-assign]


def _datagrams_out(host: FleetHost) -> int:
    """The datagrams the ports sent with a port per network; 0 with a socket per vehicle (a
    datagram a frame, counted as frames)."""
    return host.ports.report().get("port_datagrams_out", 0)


def one(n: int, seconds: float, processes: int = 1, ports: str = "vehicle") -> dict[str, Any]:
    """Serve N vehicles for `seconds` after a one-second warm-up; measure. With processes >
    1 this process owns the world and the first slice, and starts the link processes; with
    `ports` "network" each network's vehicles share a port (sim-autopilot --ports network)."""
    mission = grown(n)
    sinks = []
    port = 0
    for _ in range(50):  # consecutive ports, one per network
        first = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        first.bind(("127.0.0.1", 0))
        port = first.getsockname()[1]
        sinks = [first]
        try:
            for k in range(1, (n - 1) // 254 + 1):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.bind(("127.0.0.1", port + k))
                sinks.append(s)
            break
        except OSError:
            for s in sinks:
                s.close()
    before = rss_kib()
    slices = split(n, IDS_PER_NETWORK, processes)
    listener = socket.create_server(("127.0.0.1", 0)) if processes > 1 else None
    host = FleetHost(
        mission,
        ("127.0.0.1", port),
        rate_hz=RATE_HZ,
        hosted=slices[0],
        world_serve=listener,
        ports=NetworkPorts() if ports == "network" else None,
    )
    sent = [0]
    links = []
    if listener is not None:
        world = listener.getsockname()[1]
        links = [
            subprocess.Popen(
                [
                    sys.executable,
                    __file__,
                    "--link",
                    f"{n}:{s.start}:{s.stop}:{port}:{world}",
                    "--seconds",
                    str(seconds),
                ],
                stdout=subprocess.PIPE,
                text=True,
            )
            for s in slices[1:]
        ]

    async def main() -> dict[str, Any]:
        ready = asyncio.Event()
        task = asyncio.create_task(host.run(ready))
        await ready.wait()
        instrument(host, sent)
        waited = [0.0]
        if host.server is not None:  # the world's wall time spent waiting for the links' answers
            exchange = host.server.exchange

            async def timed(tick: int, t: float | None) -> Any:
                start = time.perf_counter()
                try:
                    return await exchange(tick, t)
                finally:
                    waited[0] += time.perf_counter() - start

            host.server.exchange = timed  # type: ignore[method-assign]
        await asyncio.sleep(1.0)
        waited0 = waited[0]
        ticks0, late0, sent0 = host.stats.ticks, host.stats.late_ticks, sent[0]
        packed0 = _datagrams_out(host)
        cpu0, wall0 = time.process_time(), time.perf_counter()
        await asyncio.sleep(seconds)
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        ticks = host.stats.ticks - ticks0
        late = host.stats.late_ticks - late0
        datagrams = sent[0] - sent0  # frames: a datagram each with a socket per vehicle
        packed = _datagrams_out(host) - packed0
        kib = rss_kib() - before
        others = [json.loads(await asyncio.to_thread(_line, p)) for p in links]
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        cpus = [100.0 * cpu / wall] + [o["cpu_pct"] for o in others]
        return {
            "n": n,
            "processes": processes,
            "rate": ticks / wall,
            "late_pct": 100.0 * late / max(ticks, 1),
            "cpu_pct": sum(cpus),
            "cpu_each": cpus,
            "cpu_per_vehicle_pct": sum(cpus) / n,
            "datagrams_s": (datagrams + sum(o["datagrams"] for o in others)) / wall,
            "packed_s": packed / wall,
            "kib_per_vehicle": (kib + sum(o["kib"] for o in others)) / n,
            "wait_pct": 100.0 * (waited[0] - waited0) / wall,
        }

    try:
        return asyncio.run(main())
    finally:
        for p in links:
            p.terminate()
            p.wait()
        for s in sinks:
            s.close()


def _line(proc: subprocess.Popen[str]) -> str:
    assert proc.stdout is not None
    return proc.stdout.readline()


def link(spec: str, seconds: float) -> None:
    """A link process of `one`: serve slice LO:HI of N's fleet, measure the same window, print
    its CPU, datagrams and memory as a JSON line, and serve on until terminated."""
    n, lo, hi, port, world = (int(v) for v in spec.split(":"))
    mission = grown(n)
    before = rss_kib()
    host = SliceHost(
        mission, ("127.0.0.1", port), ("127.0.0.1", world), range(lo, hi), rate_hz=RATE_HZ
    )
    sent = [0]

    async def main() -> None:
        ready = asyncio.Event()
        task = asyncio.create_task(host.run(ready))
        await ready.wait()
        instrument(host, sent)
        await asyncio.sleep(1.0)
        sent0, cpu0, wall0 = sent[0], time.process_time(), time.perf_counter()
        await asyncio.sleep(seconds)
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        out = {"cpu_pct": 100.0 * cpu / wall, "datagrams": (sent[0] - sent0) * 1.0,
               "kib": rss_kib() - before}  # fmt: skip
        print(json.dumps(out), flush=True)
        await task

    asyncio.run(main())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="measured wall time per size")
    parser.add_argument(
        "--processes", type=int, default=2, help="processes of the split fleets (default 2)"
    )
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--ports", default="vehicle", help=argparse.SUPPRESS)
    parser.add_argument("--link", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.link:
        link(args.link, args.seconds)
        return
    if args.one:
        print(json.dumps(one(args.one, args.seconds, args.processes, args.ports)))
        return
    print(f"# sim-autopilot fleet host: physics asked {RATE_HZ:g} Hz, position telemetry "
          f"{POSITION_HZ:g} Hz, {args.seconds:g} s measured per size")  # fmt: skip
    header = (
        f"{'N':>6} {'ticks/s':>8} {'late %':>7} {'CPU %':>7} {'CPU %/veh':>10} "
        f"{'datagrams/s':>12} {'KiB/veh':>8}"
    )
    print(header)
    print("-" * len(header))
    grown: dict[int, float] = {}
    for n in SIZES:
        r = _measure(n, args.seconds, 1)
        grown[n] = r["kib_per_vehicle"] * n
        print(
            f"{r['n']:6d} {r['rate']:8.1f} {r['late_pct']:7.1f} {r['cpu_pct']:7.1f} "
            f"{r['cpu_per_vehicle_pct']:10.3f} {r['datagrams_s']:12.0f} {r['kib_per_vehicle']:8.1f}"
        )
    lo, hi = min(grown), max(grown)
    if hi > lo:  # the growth over N includes what any fleet loads once (the compiled laws)
        marginal = (grown[hi] - grown[lo]) / (hi - lo)
        print(f"memory per vehicle, marginal (N = {lo} -> {hi}): {marginal:.1f} KiB")
    print(f"target: 1000 vehicles on one core (CPU % <= 100) keeping {RATE_HZ:g} ticks/s, "
          "<= 50 KiB per vehicle")  # fmt: skip
    print(f"\n# the same fleets over {args.processes} processes (world + first slice, links)")
    header = (
        f"{'N':>6} {'ticks/s':>8} {'late %':>7} {'CPU % per process':>20} "
        f"{'datagrams/s':>12} {'KiB/veh':>8} {'wait %':>7}"
    )
    print(header)
    print("-" * len(header))
    for n in SPLIT_SIZES:
        r = _measure(n, args.seconds, args.processes)
        each = " + ".join(f"{c:.0f}" for c in r["cpu_each"])
        print(
            f"{r['n']:6d} {r['rate']:8.1f} {r['late_pct']:7.1f} {each:>20} "
            f"{r['datagrams_s']:12.0f} {r['kib_per_vehicle']:8.1f} {r['wait_pct']:7.1f}"
        )
    print("wait %: the world's wall time waiting for the link processes' commands")
    print(f"target (issue 15): {RATE_HZ:g} ticks/s at N = 1000, <= 50 KiB per vehicle")
    print("\n# the same fleets in one process, a UDP port per MAVLink network (--ports network)")
    header = (
        f"{'N':>6} {'ticks/s':>8} {'late %':>7} {'CPU %':>7} {'frames/s':>10} "
        f"{'datagrams/s':>12} {'KiB/veh':>8}"
    )
    print(header)
    print("-" * len(header))
    for n in SIZES:
        r = _measure(n, args.seconds, 1, "network")
        print(
            f"{r['n']:6d} {r['rate']:8.1f} {r['late_pct']:7.1f} {r['cpu_pct']:7.1f} "
            f"{r['datagrams_s']:10.0f} {r['packed_s']:12.0f} {r['kib_per_vehicle']:8.1f}"
        )


def _measure(n: int, seconds: float, processes: int, ports: str = "vehicle") -> dict[str, Any]:
    cmd = [sys.executable, __file__, "--one", str(n), "--seconds", str(seconds),
           "--processes", str(processes), "--ports", ports]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


if __name__ == "__main__":
    main()
