"""The ``sim-autopilot`` command line: host a mission's simulated fleet, predators and target.

sim-autopilot --mission MISSION [--connect udp:127.0.0.1:14540] [--gcs udp:HOST:PORT]
              [--time-scale S] [--loss P] [--latency-ms MS [--jitter-ms MS]] [--duplicate P]
              [--ports vehicle|network]

The impairment flags act on every vehicle's link, both ways, from the start of the process (the
mission's own `faults` start with the mission), on top of the mission's faults.

The fleet over several processes or machines (sim_autopilot.worldlink): one process owns the
world and steps its physics, the others serve the MAVLink links of slices of the fleet:

sim-autopilot --mission M --connect udp:H:P --world-serve tcp:HOST:PORT [--networks 0:1]
sim-autopilot --mission M --connect udp:H:P --world tcp:HOST:PORT --networks 1:2
sim-autopilot --mission M --connect udp:H:P --processes K     (the same, K processes here)

The world's process serves the links of the first slice (--slice 0:HI or --networks 0:B, none
by default), the link processes the rest between them, each any contiguous slice.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import logging
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Callable
from typing import Any

from sim_autopilot import faults
from sim_autopilot.fleet import FleetHost
from sim_autopilot.netport import NetworkPorts, Ports, VehiclePorts
from sim_autopilot.slicehost import SliceHost
from swarmd import cache
from swarmd.cli.types import IDS_PER_NETWORK, ids_per_network, number_in, resolve, udp_address
from swarmd.clock import MAX_SCALE
from swarmd.errors import SwarmdError
from swarmd.mavlink import signing_key
from swarmd.mission import Duplication, Fault, Latency, PacketLoss, load_mission
from swarmd.mission.model import MAX_LATENCY_MS

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_LINK = 3  # the world link failed: the other process went away or misbehaved
MAX_PROCESSES = 64
SIGNING_ENV = "SIM_AUTOPILOT_SIGNING_PASSPHRASE"
PORTS: dict[str, Callable[[], Ports]] = {"vehicle": VehiclePorts, "network": NetworkPorts}


def closed_range(low: float, high: float, unit: str = "") -> Callable[[str], float]:
    """argparse type: a number in [low, high], `unit` naming it in the messages."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not low <= value <= high:  # NaN fails this too
            where = f" {unit}" if unit else ""
            raise argparse.ArgumentTypeError(f"must be in [{low:g}, {high:g}]{where}, got {text}")
        return value

    return parse


def link_faults(
    loss: float, latency_ms: float | None, jitter_ms: float | None, duplicate: float
) -> tuple[faults.Scheduled, ...]:
    """The impairment flags as windows on every link, both ways, from the process's start."""
    out: list[Fault] = []
    if loss > 0.0:
        out.append(PacketLoss(kind="packet_loss", to_vehicle=loss, from_vehicle=loss))
    if latency_ms is not None:
        out.append(Latency(kind="latency", mean_ms=latency_ms, jitter_ms=jitter_ms or 0.0))
    if duplicate > 0.0:
        out.append(Duplication(kind="duplication", probability=duplicate))
    return tuple(s for f in out for s in faults.from_fault(f, start=faults.BOOT))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sim-autopilot",
        description="Simulated PX4-like MAVLink vehicles flying a swarmd mission's world.",
    )
    parser.add_argument("--mission", required=True, metavar="MISSION", help="mission JSON file")
    parser.add_argument(
        "--connect",
        type=udp_address,
        default=("127.0.0.1", 14540),
        metavar="udp:HOST:PORT",
        help="where the vehicles send (swarmd listens); network k uses PORT + k",
    )
    parser.add_argument(
        "--connect-wait",
        type=number_in(0.0, 3600.0, "seconds"),
        default=0.0,
        metavar="S",
        help="seconds to wait for the --connect host's name to resolve (default: fail at once); "
        "compose starts the fleet before swarmd, whose name resolves once its container runs",
    )
    parser.add_argument(
        "--gcs", type=udp_address, metavar="udp:HOST:PORT", help="a direct ground-station link"
    )
    parser.add_argument(
        "--ids-per-network",
        type=ids_per_network,
        default=IDS_PER_NETWORK,
        help="system ids per MAVLink network (default 254: a system id is one byte)",
    )
    parser.add_argument(
        "--rate", type=number_in(0.0, 1000.0, "Hz"), default=50.0, help="physics rate, Hz"
    )
    parser.add_argument(
        "--time-scale",
        type=number_in(0.0, MAX_SCALE),
        default=1.0,
        metavar="S",
        help=(
            "simulated seconds per wall second, in (0, 50] (default 1): physics, telemetry, "
            "timeouts, time_boot_ms and fault times all run on the simulated clock"
        ),
    )
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="step the world once per mission dt, each step once the setpoints of every vehicle "
        "in OFFBOARD have come (with swarmd run --lockstep: as fast as the machine allows, the "
        "same every run; sim_autopilot/lockstep.py); --rate does not apply; with the fleet over "
        "several processes, the world's and every link process's must say it",
    )
    parser.add_argument(
        "--ports",
        choices=PORTS,
        default="vehicle",
        help="a UDP socket per vehicle, as PX4 SITL (vehicle, the default), or one per MAVLink "
        "network, its vehicles' frames packed into shared datagrams, as behind a radio's bridge "
        "or a MAVLink router (network; sim_autopilot/netport.py)",
    )
    impair = parser.add_argument_group(
        "link impairment (every vehicle, both ways, from the start; on simulated time)"
    )
    probability = closed_range(0.0, 1.0)
    ms = closed_range(0.0, MAX_LATENCY_MS, "ms")
    impair.add_argument(
        "--loss", type=probability, default=0.0, metavar="P", help="datagram loss, in [0, 1]"
    )
    impair.add_argument(
        "--latency-ms", type=ms, metavar="MS", help="mean one-way delay, ms (normal jitter)"
    )
    impair.add_argument(
        "--jitter-ms",
        type=ms,
        metavar="MS",
        help="standard deviation of the delay, ms (delays cut at 0; reorders datagrams)",
    )
    impair.add_argument(
        "--duplicate", type=probability, default=0.0, metavar="P", help="duplication, in [0, 1]"
    )
    parser.add_argument(
        "--signing-passphrase",
        default=os.environ.get(SIGNING_ENV),
        metavar="TEXT",
        help=(
            "MAVLink 2 signing on every vehicle's link, key = SHA-256 of TEXT (as MAVProxy and "
            f"QGroundControl derive it); default from ${SIGNING_ENV}, so it need not be in argv"
        ),
    )
    split = parser.add_argument_group(
        "the fleet over several processes (one owns the world, the others links of slices)"
    )
    split.add_argument(
        "--world-serve",
        type=tcp_address,
        metavar="tcp:HOST:PORT",
        help="own the world and serve it there to the link processes of the rest of the fleet",
    )
    split.add_argument(
        "--world",
        type=tcp_address,
        metavar="tcp:HOST:PORT",
        help="serve the links of a slice (--slice or --networks) of the world served there",
    )
    split.add_argument(
        "--world-wait",
        type=number_in(0.0, 3600.0, "seconds"),
        default=30.0,
        metavar="S",
        help="with --world: seconds to keep trying to reach the world (default 30)",
    )
    where = split.add_mutually_exclusive_group()
    where.add_argument(
        "--slice", type=span, metavar="LO:HI", help="the fleet indices LO..HI-1 served here"
    )
    where.add_argument(
        "--networks", type=span, metavar="A:B", help="the MAVLink networks A..B-1 served here"
    )
    split.add_argument(
        "--processes",
        type=int,
        metavar="K",
        help="the fleet in K processes on this machine: this one owns the world and the first "
        "slice and starts K - 1 link processes for the rest (networks kept whole if K <= "
        "networks)",
    )
    return parser


def tcp_address(text: str) -> tuple[str, int]:
    """argparse type: 'tcp:HOST:PORT' -> (host, port)."""
    scheme, _, rest = text.partition(":")
    host, sep, port = rest.rpartition(":")
    if scheme != "tcp" or not sep or not host or not port.isdigit() or int(port) > 65535:
        raise argparse.ArgumentTypeError(f"expected tcp:HOST:PORT, got {text!r}")
    return host, int(port)


def span(text: str) -> range:
    """argparse type: 'LO:HI' (0 <= LO <= HI) -> range(LO, HI)."""
    lo, sep, hi = text.partition(":")
    if not sep or not lo.isdigit() or not hi.isdigit() or int(lo) > int(hi):
        raise argparse.ArgumentTypeError(f"expected LO:HI with 0 <= LO <= HI, got {text!r}")
    return range(int(lo), int(hi))


def hosted_range(args: argparse.Namespace, count: int) -> range | None:
    """The fleet indices the flags say this process serves (None: no flag)."""
    if args.slice is not None:
        given: range = args.slice
        return given
    if args.networks is not None:
        k = args.ids_per_network
        return range(min(args.networks.start * k, count), min(args.networks.stop * k, count))
    return None


def split(count: int, ids_per_network: int, k: int) -> list[range]:
    """The fleet in k contiguous slices, as even as whole networks allow (as even as vehicles
    allow when there are fewer networks than slices)."""
    networks = -(-count // ids_per_network)
    unit, units = (ids_per_network, networks) if networks >= k else (1, count)
    cuts = [min(count, (units * i // k) * unit) for i in range(k + 1)]
    return [range(a, b) for a, b in itertools.pairwise(cuts) if b > a]


STATS_PERIOD = 10.0  # simulated s between the stats lines on stderr


def _stats_line(host: FleetHost) -> str:
    return "sim-autopilot stats: " + ", ".join(f"{k}={v}" for k, v in host.report().items())


async def _serve(host: FleetHost) -> int:
    task = asyncio.create_task(host.run())
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):
            loop.add_signal_handler(sig, task.cancel)

    async def stats() -> None:
        while True:
            await host.clock.sleep(STATS_PERIOD)
            print(_stats_line(host), file=sys.stderr, flush=True)

    reporter = asyncio.create_task(stats())
    code = EXIT_OK
    try:
        with contextlib.suppress(asyncio.CancelledError):
            await task
    except* SwarmdError as group:  # the world or a link process went away, or misbehaved
        for error in group.exceptions:
            print(f"sim-autopilot: {error}", file=sys.stderr, flush=True)
        code = EXIT_LINK
    finally:
        reporter.cancel()
        print(_stats_line(host), file=sys.stderr, flush=True)
    return code


def _impairment_words(args: argparse.Namespace) -> str:
    words = []
    if args.loss:
        words.append(f"loss {args.loss:g}")
    if args.latency_ms is not None:
        words.append(
            f"latency {args.latency_ms:g} ms"
            + (f" +/- {args.jitter_ms:g}" if args.jitter_ms else "")
        )
    if args.duplicate:
        words.append(f"duplication {args.duplicate:g}")
    return f", links impaired: {', '.join(words)}" if words else ""


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sim-autopilot``; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if args.jitter_ms is not None and args.latency_ms is None:
        print("sim-autopilot: --jitter-ms needs --latency-ms (the mean delay)", file=sys.stderr)
        return EXIT_USAGE
    cache.enable()  # the world's compiled laws from the disk cache
    try:
        mission = load_mission(args.mission)
    except SwarmdError as error:
        for line in getattr(error, "problems", None) or [str(error)]:
            print(line, file=sys.stderr)
        return EXIT_USAGE
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.signing_passphrase is not None and not args.signing_passphrase:
        print("--signing-passphrase: must not be empty", file=sys.stderr)
        return EXIT_USAGE
    key = None if args.signing_passphrase is None else signing_key(args.signing_passphrase)
    try:  # names (a compose service, host.docker.internal) looked up once, not per datagram
        connect = (resolve(args.connect[0], "--connect", args.connect_wait), args.connect[1])
        gcs = None if args.gcs is None else (resolve(args.gcs[0], "--gcs"), args.gcs[1])
        count = mission.fleet.count
        plan = _plan(args, count)
    except (SwarmdError, ValueError) as error:
        print(f"sim-autopilot: {error}", file=sys.stderr)
        return EXIT_USAGE
    hosted, serve, children = plan
    options: dict[str, Any] = {
        "gcs": gcs,
        "ids_per_network": args.ids_per_network,
        "rate_hz": args.rate,
        "signing_key": key,
        "time_scale": args.time_scale,
        "lockstep": args.lockstep,
        "ports": PORTS[args.ports](),
        "link_faults": link_faults(args.loss, args.latency_ms, args.jitter_ms, args.duplicate),
    }
    host: FleetHost
    if args.world is not None:
        assert hosted is not None
        host = SliceHost(
            mission, connect, args.world, hosted, world_wait=args.world_wait, **options
        )
    else:
        host = FleetHost(mission, connect, hosted=hosted, world_serve=serve, **options)
    n_networks = -(-count // args.ids_per_network)
    where = "" if hosted is None else f" (fleet slice {hosted.start}:{hosted.stop} here)"
    print(
        f"sim-autopilot: {mission.name}: {count} vehicles{where} on {n_networks} MAVLink "
        f"network(s), sending to {args.connect[0]}:{args.connect[1]}"
        + (f"..{args.connect[1] + n_networks - 1}" if n_networks > 1 else "")
        + (", signed" if key is not None else "")
        + (f", time scale {args.time_scale:g}x" if args.time_scale != 1.0 else "")
        + (", in lockstep" if args.lockstep else "")
        + (", a UDP port per network" if args.ports == "network" else "")
        + _impairment_words(args),
        file=sys.stderr,
    )
    procs = [_spawn(argv, args.world_serve_addr, s) for s in children]
    try:
        return asyncio.run(_serve(host))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


Plan = tuple[range | None, tuple[str, int] | socket.socket | None, list[range]]


def _plan(args: argparse.Namespace, count: int) -> Plan:
    """(the fleet indices served here or None for all, where the world is served, the slices
    of the link processes to start here); ValueError naming a bad combination of flags."""
    modes = [f for f in ("world_serve", "world", "processes") if getattr(args, f) is not None]
    if len(modes) > 1:
        flags = " and ".join("--" + m.replace("_", "-") for m in modes)
        raise ValueError(f"{flags} exclude each other")
    hosted = hosted_range(args, count)
    args.world_serve_addr = None
    if args.world is not None:
        if hosted is None or not hosted:
            raise ValueError("--world needs a non-empty --slice LO:HI or --networks A:B")
        if hosted.stop > count:
            raise ValueError(f"--slice {hosted.start}:{hosted.stop}: the fleet is 0:{count}")
        return hosted, None, []
    if args.processes is not None:
        if not 2 <= args.processes <= MAX_PROCESSES:
            raise ValueError(f"--processes must be in 2..{MAX_PROCESSES}, got {args.processes}")
        if hosted is not None:
            raise ValueError("--processes chooses the slices itself: no --slice or --networks")
        slices = split(count, args.ids_per_network, args.processes)
        listener = socket.create_server(("127.0.0.1", 0))
        args.world_serve_addr = listener.getsockname()[:2]
        return slices[0], listener, slices[1:]
    if hosted is not None and hosted.start != 0:
        raise ValueError(
            f"the world's process serves the first slice of the fleet (0:HI), got "
            f"{hosted.start}:{hosted.stop}; another process may serve any slice with --world"
        )
    if args.world_serve is not None:
        return hosted or range(0), args.world_serve, []
    if hosted is not None and hosted.stop < count:
        raise ValueError(
            f"--slice {hosted.start}:{hosted.stop} leaves the rest of the fleet unserved: "
            "give --world-serve tcp:HOST:PORT for its link processes"
        )
    return None, None, []


def _spawn(
    argv: list[str] | None, world: tuple[str, int], hosted: range
) -> subprocess.Popen[bytes]:
    """A link process for `hosted` of this command's mission, its world this process."""
    own = list(sys.argv[1:] if argv is None else argv)
    rest, skip = [], False
    for a in own:
        if skip:
            skip = False
        elif a == "--processes":
            skip = True
        elif not a.startswith("--processes="):
            rest.append(a)
    cmd = [sys.executable, "-m", "sim_autopilot.cli", *rest, "--world",
           f"tcp:{world[0]}:{world[1]}", "--slice", f"{hosted.start}:{hosted.stop}"]  # fmt: skip
    return subprocess.Popen(cmd)


if __name__ == "__main__":
    sys.exit(main())
