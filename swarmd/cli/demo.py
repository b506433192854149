"""``swarmd demo [MISSION]``: the whole thing on loopback in one command. Starts a simulated
fleet (sim-autopilot, a separate process: swarmd only speaks MAVLink to it) and flies the
mission with the daemon, showing progress; the vehicles also stream straight to a ground
station address, where QGroundControl listens by default. Both processes compile their laws
(the first time on a machine) before the daemon looks for the fleet: sim-autopilot before it
serves a vehicle, swarmd meanwhile in a thread, so that no discovery times out and no tick of
the mission waits for a compiler.

The default time scale, 2x, is one a 2-core laptop keeps with both processes on it (at 4x a
fifth of the ticks or more were late there); when more than LATE_HINT of the ticks were late
anyway, the demo says so and suggests a slower clock."""

from __future__ import annotations

import argparse
import json
import sys
import threading
from pathlib import Path

from swarmd import cache
from swarmd.cli.run import DEFAULT_MISSION, add_live_options, builtin_mission, gcs_endpoints, live
from swarmd.cli.web import DEMO_ADDRESS, add_web_options, free_web_port
from swarmd.daemon.demo import HOST, SIM_LOG, free_ports, start_fleet, stop_fleet, wait_fleet
from swarmd.daemon.tick import prepare
from swarmd.mission import load_mission

TIME_SCALE = 2.0  # the demo's default: mission seconds per wall second
LATE_HINT = 0.1  # of the ticks late: the machine did not keep the clock


def late_hint(metrics: Path, time_scale: float) -> str | None:
    """A line for the operator when the mission's ticks were often late, else None."""
    try:
        late = json.loads(metrics.read_text()).get("late_tick_fraction")
    except (OSError, ValueError):
        return None
    if not isinstance(late, float | int) or late <= LATE_HINT:
        return None
    slower = max(1.0, time_scale / 2)
    return (
        f"demo       {late:.0%} of the ticks were late: this machine (with what else it runs) "
        f"did not keep {time_scale:g}x; try --time-scale {slower:g}"
    )


def run_demo(args: argparse.Namespace) -> int:
    """Handler of ``swarmd demo``."""
    path = Path(args.mission) if args.mission else builtin_mission(DEFAULT_MISSION)
    mission = load_mission(path)
    args.out = args.out or "out/demo"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.web is None and not args.no_web:  # the default address, or any free port
        args.web_default = free_web_port(DEMO_ADDRESS)
    networks = -(-mission.fleet.count // args.ids_per_network)
    port = free_ports(networks)
    print(
        f"demo       {mission.name}: {mission.fleet.count} simulated vehicles and swarmd on "
        f"loopback, {args.time_scale:g}x real time; vehicles send to udp:{HOST}:{port}",
        file=sys.stderr,
    )
    for host, gcs_port in gcs_endpoints(args):
        print(
            f"QGC        swarmd forwards the fleet to udp:{host}:{gcs_port}: open "
            "QGroundControl (it listens on UDP 14550 by default) to watch and command it",
            file=sys.stderr,
        )
    proc = start_fleet(
        path,
        port,
        out / SIM_LOG,
        ids_per_network=args.ids_per_network,
        time_scale=args.time_scale,
        signing_passphrase=args.signing_passphrase,
    )
    try:
        if cache.cold():
            print(f"demo       {cache.COMPILING}", file=sys.stderr, flush=True)
        warming = threading.Thread(target=prepare, name="prepare", daemon=True)
        warming.start()
        wait_fleet(proc, out / SIM_LOG)
        warming.join()
        code = live(args, mission, (HOST, port))
    finally:
        stop_fleet(proc)
    hint = late_hint(out / "metrics.json", args.time_scale)
    if hint is not None:
        print(hint, file=sys.stderr)
    return code


def add_demo_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd demo [MISSION]``."""
    parser = commands.add_parser(
        "demo", help="a simulated fleet and the daemon on loopback, one command, no setup"
    )
    parser.add_argument(
        "mission",
        nargs="?",
        metavar="MISSION",
        help="mission JSON file (default: the paper's attack scenario, built in)",
    )
    parser.add_argument("--out", metavar="DIR", help="outputs directory (default out/demo)")
    add_live_options(parser, TIME_SCALE)
    add_web_options(parser, f"{DEMO_ADDRESS[0]}:{DEMO_ADDRESS[1]}")
    parser.set_defaults(handler=run_demo, web_default=DEMO_ADDRESS, web_one_off=True)
