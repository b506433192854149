"""``swarmd replay DIR``: a recorded flight (the outputs of `swarmd simulate` or `swarmd run`)
served on the swarm console with play, pause, speed and a time slider (swarmd.web.replay),
until SIGINT or SIGTERM. Loopback by default; the console's credentials as for `swarmd run
--web`, or a one-off password printed once when none are set."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
from collections.abc import Callable
from pathlib import Path

from swarmd.cli.web import DEMO_ADDRESS, add_web_options, announce, console_gate, free_web_port
from swarmd.geodesy import Geodesy
from swarmd.web.app import Console
from swarmd.web.replay import Replay, load
from swarmd.web.server import serve


async def _serve(console: Console, host: str, port: int, said: Callable[[str], None]) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):
            loop.add_signal_handler(sig, stop.set)
    async with serve(console, host, port) as url:
        said(url)
        await stop.wait()


def run_replay(args: argparse.Namespace) -> int:
    """Handler of ``swarmd replay``."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    rec = load(Path(args.dir), args.mission)
    gate, password = console_gate(args, one_off_allowed=True)
    host, port = args.web if args.web is not None else free_web_port(DEMO_ADDRESS)
    geodesy = Geodesy.of(rec.mission)
    console = Console(Replay(rec), gate, lambda: geodesy, tiles=args.web_tiles)
    steps = rec.traj.t.size
    print(
        f"replay     {rec.source}: {rec.mission.name}, {rec.traj.fleet_pose.shape[1]} UAVs, "
        f"{steps} ticks ({rec.traj.t[-1]:.1f} s)",
        flush=True,
    )
    asyncio.run(_serve(console, host, port, announce(password)))
    return 0


def add_replay_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd replay DIR [--mission M] [--web [HOST:]PORT]``."""
    parser = commands.add_parser(
        "replay", help="a recorded flight on the swarm console, with play, pause and a slider"
    )
    parser.add_argument(
        "dir",
        metavar="DIR",
        help="outputs of swarmd simulate (trajectory.npz, mission.json) or swarmd run "
        "(ticks.jsonl, or flight.tlog with --mission)",
    )
    parser.add_argument(
        "--mission",
        metavar="FILE",
        help="the mission flown, for a DIR that does not name it (a tlog, an old simulate)",
    )
    add_web_options(parser, f"{DEMO_ADDRESS[0]}:{DEMO_ADDRESS[1]} or any free port", switch=False)
    parser.set_defaults(handler=run_replay)
