"""The ``sim-autopilot`` command line: host a mission's simulated fleet, predators and target.

sim-autopilot --mission MISSION [--connect udp:127.0.0.1:14540] [--gcs udp:HOST:PORT]
              [--time-scale S] [--loss P] [--latency-ms MS [--jitter-ms MS]] [--duplicate P]

The impairment flags act on every vehicle's link, both ways, from the start of the process (the
mission's own `faults` start with the mission), on top of the mission's faults.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import signal
import sys
from collections.abc import Callable

from sim_autopilot import faults
from sim_autopilot.fleet import FleetHost
from swarmd import cache
from swarmd.cli.types import IDS_PER_NETWORK, ids_per_network, number_in, resolve, udp_address
from swarmd.clock import MAX_SCALE
from swarmd.errors import SwarmdError
from swarmd.mavlink import signing_key
from swarmd.mission import Duplication, Fault, Latency, PacketLoss, load_mission
from swarmd.mission.model import MAX_LATENCY_MS

EXIT_OK = 0
EXIT_USAGE = 2
SIGNING_ENV = "SIM_AUTOPILOT_SIGNING_PASSPHRASE"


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
    return parser


STATS_PERIOD = 10.0  # simulated s between the stats lines on stderr


def _stats_line(host: FleetHost) -> str:
    return "sim-autopilot stats: " + ", ".join(f"{k}={v}" for k, v in host.report().items())


async def _serve(host: FleetHost) -> None:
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
    with contextlib.suppress(asyncio.CancelledError):
        await task
    reporter.cancel()
    print(_stats_line(host), file=sys.stderr, flush=True)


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
    except SwarmdError as error:
        print(error, file=sys.stderr)
        return EXIT_USAGE
    host = FleetHost(
        mission,
        connect,
        gcs=gcs,
        ids_per_network=args.ids_per_network,
        rate_hz=args.rate,
        signing_key=key,
        time_scale=args.time_scale,
        link_faults=link_faults(args.loss, args.latency_ms, args.jitter_ms, args.duplicate),
    )
    n_networks = host.slots[-1].network + 1
    print(
        f"sim-autopilot: {mission.name}: {len(host.slots)} vehicles on {n_networks} MAVLink "
        f"network(s), sending to {args.connect[0]}:{args.connect[1]}"
        + (f"..{args.connect[1] + n_networks - 1}" if n_networks > 1 else "")
        + (", signed" if key is not None else "")
        + (f", time scale {args.time_scale:g}x" if args.time_scale != 1.0 else "")
        + _impairment_words(args),
        file=sys.stderr,
    )
    asyncio.run(_serve(host))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
