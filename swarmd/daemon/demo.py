"""``swarmd demo [MISSION]``: the whole thing on loopback in one command. Starts a simulated
fleet (sim-autopilot, a separate process: swarmd only speaks MAVLink to it) and flies the
mission with the daemon, showing progress; the vehicles also stream straight to a ground
station address, where QGroundControl listens by default."""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
from pathlib import Path

from swarmd.daemon.commands import (
    DEFAULT_MISSION,
    add_live_options,
    builtin_mission,
    gcs_endpoints,
    live,
)
from swarmd.errors import LinkError
from swarmd.mission import load_mission

HOST = "127.0.0.1"
FIRST_PORT = 14540
SIM_LOG = "sim-autopilot.log"


def free_ports(count: int, first: int = FIRST_PORT, tries: int = 200) -> int:
    """The lowest base port >= `first` with `count` consecutive free UDP ports on loopback."""
    for base in range(first, first + tries * count, count):
        socks: list[socket.socket] = []
        try:
            for port in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((HOST, port))
        except OSError:
            continue
        else:
            return base
        finally:
            for s in socks:
                s.close()
    raise LinkError(f"no {count} consecutive free UDP ports on {HOST} from {first}")


def start_fleet(
    mission: Path, port: int, args: argparse.Namespace, log: Path
) -> subprocess.Popen[bytes]:
    """sim-autopilot in its own process, sending to swarmd at `port`, logging to `log`."""
    cmd = [
        sys.executable,
        "-m",
        "sim_autopilot.cli",
        "--mission",
        str(mission),
        "--connect",
        f"udp:{HOST}:{port}",
        "--ids-per-network",
        str(args.ids_per_network),
        "--time-scale",
        f"{args.time_scale:g}",
    ]
    env = None
    if args.signing_passphrase is not None:
        env = {**os.environ, "SIM_AUTOPILOT_SIGNING_PASSPHRASE": args.signing_passphrase}
    with log.open("wb") as sink:
        return subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT, env=env)


def stop_fleet(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_demo(args: argparse.Namespace) -> int:
    """Handler of ``swarmd demo``."""
    path = Path(args.mission) if args.mission else builtin_mission(DEFAULT_MISSION)
    mission = load_mission(path)
    args.out = args.out or "out/demo"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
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
    proc = start_fleet(path, port, args, out / SIM_LOG)
    try:
        return live(args, mission, (HOST, port))
    finally:
        stop_fleet(proc)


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
    add_live_options(parser, 4.0)
    parser.set_defaults(handler=run_demo)
