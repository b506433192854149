"""How long a ground station takes to connect to every vehicle, as QGroundControl does, through
swarmd while the swarm flies, beside the same station connected straight to the same fleet.

A vehicle is connected once it has answered QGroundControl's connect sequence (AUTOPILOT_VERSION;
AVAILABLE_MODES, COMPONENT_METADATA and PROTOCOL_VERSION refused; the whole parameter list; the
mission, fence and rally counts), played by tests/integration/qgc.py in a process of its own.
For each fleet size N, two runs:
- direct: sim-autopilot sends to the station, as PX4 SITL sends to QGroundControl's 14550;
- via swarmd: sim-autopilot sends to swarmd (the Daemon, in this process) flying a mission;
  once every vehicle is in OFFBOARD the station links to swarmd's port, which learns it by its
  heartbeat and routes it to the vehicles. Late guidance ticks during the connect are counted.
Times are wall seconds from the first vehicle heartbeat the station heard: all connected, and
the per-vehicle p50 / max. The issue's target: 25 vehicles "in seconds, not minutes". Both
runs show the station every vehicle, uncapped (`--gcs-vehicles all --gcs-rate off`), to time
the same connect as the direct one.
Run: `.venv/bin/python benchmarks/qgc_connect.py [--sizes 25 100]`.

`--forwarded N` measures instead what reaches a ground station (a `--gcs` endpoint counting in
a process of its own) per wall second from a flying fleet of N through swarmd, with the default
forwarding (forwarding.py), with every vehicle at the default cap, and with everything.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # tests.integration.qgc, the station

from swarmd.daemon.daemon import Daemon  # noqa: E402
from swarmd.daemon.demo import free_ports, stop_fleet  # noqa: E402
from swarmd.daemon.forwarding import ALL, NO_CAP, Vehicles  # noqa: E402
from swarmd.daemon.settings import Settings  # noqa: E402
from swarmd.mission import mission_from_data  # noqa: E402
from tests.integration.qgc import QgcStation  # noqa: E402

SIZES = [25, 100]
TIMEOUT_S = 300.0


def mission_data(n: int) -> dict[str, Any]:
    return {
        "name": f"qgc-connect-{n}",
        "duration": 3600.0,
        "fleet": {"count": n, "altitude": 3.0,
                  "layout": {"kind": "grid", "center": [0, 0], "spacing": 4}},
        "target": {"position": [2000, 2000]},
    }  # fmt: skip


def station_main(peer: str | None, bind: int, n: int) -> None:
    """`--station`: connect to `n` vehicles, print what it measured as one JSON line."""

    async def run() -> dict[str, Any]:
        where = None if peer is None else ("127.0.0.1", int(peer))
        async with QgcStation(where, ("127.0.0.1", bind)) as station:
            print("ready", flush=True)
            vehicles = await station.connected(n, TIMEOUT_S)
            ends = [v.done_at for v in vehicles if v.done_at is not None]
            first = station.first_heard or 0.0
            return {
                "connected": len(ends),
                "failed": [v.failed for v in vehicles if v.failed],
                "all_s": max(ends) - first if len(ends) == n else None,
                "per_vehicle_s": sorted(s for v in vehicles if (s := v.seconds) is not None),
                "rereads": sum(v.param_rereads for v in vehicles),
            }

    print(json.dumps(asyncio.run(run())), flush=True)


def start_station(peer: int | None, bind: int, n: int) -> subprocess.Popen[str]:
    argv = [sys.executable, __file__, "--station", str(n), "--bind", str(bind)]
    if peer is not None:
        argv += ["--peer", str(peer)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready"
    return proc


def station_result(proc: subprocess.Popen[str]) -> dict[str, Any]:
    out, _ = proc.communicate(timeout=TIMEOUT_S + 30)
    return dict(json.loads(out.strip().splitlines()[-1]))


def sim(path: Path, port: int) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(path),
         "--connect", f"udp:127.0.0.1:{port}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip


def direct(path: Path, n: int) -> dict[str, Any]:
    port = free_ports(1, 17550)
    station = start_station(None, port, n)
    fleet = sim(path, port)
    try:
        return station_result(station)
    finally:
        stop_fleet(fleet)


async def _via(data: dict[str, Any], port: int, n: int) -> dict[str, Any]:
    daemon = Daemon(
        Settings(mission_from_data(data), listen=("127.0.0.1", port), gcs=(),
                 learn_gcs=True, discovery_timeout=60.0, gcs_vehicles=ALL, gcs_rate=NO_CAP)
    )  # fmt: skip
    task = asyncio.create_task(daemon.run())
    while daemon.sortie.mission_t0 is None:
        if task.done():
            task.result()
        await asyncio.sleep(0.05)
    await asyncio.sleep(1.0)
    ticks0, late0 = len(daemon.sortie.timing.latency), daemon.sortie.timing.late
    station = await asyncio.to_thread(start_station, port, free_ports(1, 18550), n)
    result = await asyncio.to_thread(station_result, station)
    ticks = len(daemon.sortie.timing.latency) - ticks0
    result["late_pct"] = 100.0 * (daemon.sortie.timing.late - late0) / max(ticks, 1)
    result["left"] = sum("left the network" in e for e in daemon.sortie.events)
    daemon.stop("benchmark", land=False)
    await task
    return result


def via_swarmd(path: Path, data: dict[str, Any], n: int) -> dict[str, Any]:
    port = free_ports(1, 16540)
    fleet = sim(path, port)
    try:
        return asyncio.run(_via(data, port, n))
    finally:
        stop_fleet(fleet)


WATCH_S = 10.0  # wall seconds counted
SETTLE_S = 2.0  # after the mission starts


def frames_of(data: bytes) -> list[int]:
    """The system ids of the MAVLink frames in a datagram, from their headers alone."""
    sysids, at = [], 0
    while at + 8 <= len(data):
        magic, length = data[at], data[at + 1]
        if magic == 0xFD:
            sysids.append(data[at + 5])
            at += 12 + length + (13 if data[at + 2] & 1 else 0)
        elif magic == 0xFE:
            sysids.append(data[at + 3])
            at += 8 + length
        else:
            break
    return sysids


def counter_main(bind: int, seconds: float) -> None:
    """`--count`: frames reaching `bind` for `seconds`, per second, as one JSON line."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", bind))
    sock.settimeout(0.2)
    print("ready", flush=True)
    frames, datagrams, heard = 0, 0, set()
    start = time.monotonic()
    while (now := time.monotonic()) - start < seconds:
        try:
            data = sock.recv(65536)
        except TimeoutError:
            continue
        datagrams += 1
        sysids = frames_of(data)
        frames += len(sysids)
        heard.update(sysids)
    elapsed = now - start
    print(json.dumps({"frames_s": frames / elapsed, "datagrams_s": datagrams / elapsed,
                      "vehicles": len(heard - {255})}), flush=True)  # fmt: skip


async def _forwarded(data: dict[str, Any], port: int, how: tuple[Vehicles | None, float | None]
                     ) -> dict[str, Any]:  # fmt: skip
    gcs = free_ports(1, 19550)
    vehicles, rate = how
    daemon = Daemon(
        Settings(mission_from_data(data), listen=("127.0.0.1", port), gcs=(("127.0.0.1", gcs),),
                 discovery_timeout=60.0, gcs_vehicles=vehicles, gcs_rate=rate)
    )  # fmt: skip
    task = asyncio.create_task(daemon.run())
    while daemon.sortie.mission_t0 is None:
        if task.done():
            task.result()
        await asyncio.sleep(0.05)
    await asyncio.sleep(SETTLE_S)
    argv = [sys.executable, __file__, "--count", str(WATCH_S), "--bind", str(gcs)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert await asyncio.to_thread(proc.stdout.readline) == "ready\n"
    ticks0, late0 = len(daemon.sortie.timing.latency), daemon.sortie.timing.late
    out, _ = await asyncio.to_thread(proc.communicate, timeout=WATCH_S + 30)
    ticks = len(daemon.sortie.timing.latency) - ticks0
    result = dict(json.loads(out.strip().splitlines()[-1]))
    result["late_pct"] = 100.0 * (daemon.sortie.timing.late - late0) / max(ticks, 1)
    result["shown"] = daemon.router.forwarding.describe()
    daemon.stop("benchmark", land=False)
    await task
    return result


def forwarded(n: int) -> None:
    """Frames per second reaching a ground station from a fleet of `n`, three ways."""
    data = mission_data(n)
    print(f"# frames a second reaching one ground station from a flying fleet of {n}, "
          f"{WATCH_S:g} wall s")  # fmt: skip
    header = f"{'forwarding':<28} {'vehicles':>8} {'frames/s':>9} {'datagrams/s':>11} {'late %':>6}"
    print(header)
    print("-" * len(header))
    ways = {"default": (None, None), "--gcs-vehicles all": (ALL, None),
            "all, --gcs-rate off": (ALL, NO_CAP)}  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mission.json"
        path.write_text(json.dumps(data))
        for name, how in ways.items():
            port = free_ports(1, 16540)
            fleet = sim(path, port)
            try:
                r = asyncio.run(_forwarded(data, port, how))
            finally:
                stop_fleet(fleet)
            print(f"{name:<28} {r['vehicles']:8d} {r['frames_s']:9.0f} {r['datagrams_s']:11.0f} "
                  f"{r['late_pct']:6.2f}   ({r['shown']})", flush=True)  # fmt: skip


def row(n: int, how: str, r: dict[str, Any]) -> str:
    per = r["per_vehicle_s"]
    p50 = f"{per[len(per) // 2]:6.2f}" if per else "     -"
    worst = f"{per[-1]:6.2f}" if per else "     -"
    total = f"{r['all_s']:7.2f}" if r["all_s"] is not None else "      -"
    late = f"{r['late_pct']:6.2f}" if "late_pct" in r else "     -"
    line = (f"{n:5d} {how:<11} {r['connected']:4d}/{n:<4d} {total} {p50} {worst} "
            f"{r['rereads']:8d} {late}")  # fmt: skip
    if r["failed"]:
        line += f"   failed: {r['failed'][0]} (+{len(r['failed']) - 1})"
    return line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=SIZES, help="fleet sizes")
    parser.add_argument("--forwarded", type=int, metavar="N", help="frames/s to a station")
    parser.add_argument("--station", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--count", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--bind", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--peer", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.station:
        station_main(args.peer, args.bind, args.station)
        return
    if args.count:
        counter_main(args.bind, args.count)
        return
    if args.forwarded:
        forwarded(args.forwarded)
        return
    print("# QGroundControl's connect sequence to every vehicle; wall seconds from the first "
          "heartbeat heard")  # fmt: skip
    header = (f"{'N':>5} {'link':<11} {'connected':>9} {'all s':>7} {'p50 s':>6} {'max s':>6} "
              f"{'rereads':>8} {'late %':>6}")  # fmt: skip
    print(header)
    print("-" * len(header))
    for n in args.sizes:
        data = mission_data(n)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "mission.json"
            path.write_text(json.dumps(data))
            print(row(n, "direct", direct(path, n)), flush=True)
            print(row(n, "via swarmd", via_swarmd(path, data, n)), flush=True)


if __name__ == "__main__":
    main()
