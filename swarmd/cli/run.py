"""``swarmd run``: fly a mission live over MAVLink (the daemon, swarmd.daemon) and write its
outputs; the options it shares with ``swarmd demo``.

Nothing recorded is ever overwritten (outdir.py): `--out DIR` is the run's folder unless it
holds an earlier run's files, when the run goes to the first free DIR/run-2, DIR/run-3, ...
(said on stderr); with --serve each mission's outputs go to <run folder>/<mission id>/ (or
<mission id>-2, ... if taken). Each mission's ticks are journalled as it flies (ticks.jsonl,
swarmd.daemon.ticklog), so that `swarmd report` rebuilds the outputs of a swarmd that was
killed. The served queue is kept in DIR/queue.json (or --state FILE) and read back on start."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import signal
import sys
import time
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from swarmd import cache
from swarmd.cli.outdir import STATE, Journals, republishing, run_dir, served_queue
from swarmd.cli.types import IDS_PER_NETWORK, ids_per_network, number_in, udp_address
from swarmd.cli.web import add_web_options, console_address, console_views
from swarmd.clock import MAX_SCALE
from swarmd.daemon import forwarding
from swarmd.daemon.daemon import Daemon, MqttFactory
from swarmd.daemon.outlet import ViewFactory
from swarmd.daemon.router import LEARNED_LIMIT, LEARNED_TIMEOUT
from swarmd.daemon.settings import LiveResult, OnMissionDone, Settings, Status
from swarmd.daemon.tlog import Tlog
from swarmd.errors import ConfigError
from swarmd.mavlink import signing_key
from swarmd.mission import Mission, load_mission
from swarmd.mqtt.settings import add_mqtt_options, mqtt_settings
from swarmd.record.figures import write_figures
from swarmd.record.output import summary, trajectory_arrays, write_metrics, write_npz

SIGNING_ENV = "SWARMD_SIGNING_PASSPHRASE"
EXIT_OK, EXIT_FAILURE, EXIT_INTERRUPTED = 0, 1, 130
DEFAULT_MISSION = "attack.json"
PROGRESS_PERIOD = 10.0  # mission seconds between progress lines when not on a terminal


def builtin_mission(name: str = DEFAULT_MISSION) -> Path:
    """A mission shipped with swarmd (the files of missions/)."""
    return Path(str(resources.files("swarmd.mission") / "scenarios" / name))


def _out_dir(text: str | None) -> Path | None:
    if text is None:
        return None
    out = Path(text)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out: cannot create directory {text!r}: {exc.strerror}") from None
    return out


def _key(passphrase: str | None) -> bytes | None:
    if passphrase is None:
        return None
    if not passphrase:
        raise ConfigError("--signing-passphrase: must not be empty")
    return signing_key(passphrase)


class Progress:
    """A status line: rewritten in place on a terminal, a line every PROGRESS_PERIOD otherwise."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.next_t = 0.0
        self.next_wall = 0.0

    def __call__(self, s: Status) -> None:
        if not self.enabled:
            return
        wall = time.monotonic()
        if (self.tty and wall < self.next_wall) or (not self.tty and s.t < self.next_t):
            return
        self.next_wall, self.next_t = wall + 0.25, s.t + PROGRESS_PERIOD
        modes = " ".join(f"{k} {v}" for k, v in s.modes.items() if v)
        line = (
            f"t {s.t:6.1f} s | {modes} | clusters {s.clusters} | survivors {s.survivors}/{s.fleet}"
        )
        if self.tty:
            print(f"\r{line:<100}", end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled and self.tty:
            print(file=sys.stderr)


async def fly(
    settings: Settings,
    progress: Progress,
    on_mission_done: OnMissionDone | None = None,
    mqtt: MqttFactory | None = None,
    views: Sequence[ViewFactory] = (),
) -> tuple[LiveResult, str]:
    """Run the daemon with SIGINT/SIGTERM ending the mission (hold, no landing) and the
    service; the last mission's result and why the daemon ended."""
    daemon = Daemon(settings, progress, on_mission_done, mqtt=mqtt, views=views)
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):
            loop.add_signal_handler(sig, daemon.shutdown, f"signal {signal.Signals(sig).name}")
    try:
        result = await daemon.run()
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError):
                loop.remove_signal_handler(sig)
    return result, daemon.exit_reason or daemon.sortie.ended


def write_outputs(
    result: LiveResult, mission: Mission, out: Path | None, figures: bool
) -> list[Path]:
    """metrics.json, trajectory.npz and the figures (if any tick was flown) in `out`."""
    if out is None:
        return []
    written = [out / "metrics.json"]
    write_metrics(written[0], result.metrics)
    traj = result.trajectory
    if traj.t.size:
        written.append(out / "trajectory.npz")
        write_npz(written[-1], trajectory_arrays(traj))
        if figures:
            spacing, target = mission.spacing, mission.target
            title = f"{mission.name} (live)"
            written += write_figures(traj, spacing.r, spacing.eps, target.r_ft, title, out)
    return written


def print_summary(result: LiveResult, mission: Mission, written: list[Path]) -> None:
    m: dict[str, Any] = result.metrics
    if m.get("steps"):
        print(summary(m, mission.spacing.r, mission.spacing.eps, mission.target.r_ft))
    print(
        f"live       ended: {m['ended']}; {m['vehicles_flown']}/{m['vehicles_discovered']} "
        f"vehicles flown, {m['terminated']} terminated; {m['ticks']} ticks, "
        f"{m['late_ticks']} late, latency p50 {m['tick_latency_ms_p50']} ms, "
        f"p99 {m['tick_latency_ms_p99']} ms"
    )
    for label, why in m["bring_up_failures"].items():
        print(f"failed     {label}: {why}")
    if written:
        print(f"outputs    {', '.join(str(p) for p in written)}")


def _exit_code(ended: str) -> int:
    if ended == "signal SIGINT":
        return EXIT_INTERRUPTED
    failed = ("not flown", "fleet lost", "lost its clock", "internal")
    if ended == "not started" or ended.startswith(failed):
        return EXIT_FAILURE
    return EXIT_OK


def live(args: argparse.Namespace, mission: Mission, listen: tuple[str, int]) -> int:
    """Fly `mission` with the daemon listening on `listen` (then, with --serve, every upload
    after it); outputs, summary, exit code."""
    base = _out_dir(args.out)
    out = None if base is None else run_dir(base)
    serve = bool(getattr(args, "serve", False))
    if serve and args.mqtt is None and console_address(args, args.web_default) is None:
        raise ConfigError(
            "--serve: needs --mqtt URL or --web [HOST:]PORT, where missions are uploaded"
        )
    lockstep = bool(getattr(args, "lockstep", False))
    if lockstep and args.time_scale != 1.0:
        raise ConfigError("--lockstep: the world's steps set the pace; no --time-scale")
    if getattr(args, "state", None) and not serve:
        raise ConfigError("--state: keeps the served queue; only with --serve")
    logging.basicConfig(
        level=logging.WARNING if args.quiet else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    progress = Progress(not args.quiet)
    if not args.quiet and cache.cold():  # the daemon compiles before it arms a vehicle
        print(cache.COMPILING, file=sys.stderr, flush=True)
    if out is not None and out != base:
        print(f"outputs in {out}: {base} holds an earlier run's", file=sys.stderr, flush=True)
    with contextlib.ExitStack() as stack:
        tlog = None if out is None else stack.enter_context(Tlog(out / "flight.tlog"))
        journals = None if out is None else Journals(out, per_mission=serve)
        if journals is not None:
            stack.callback(journals.close)
        queue = served_queue(args, base) if serve else None
        mqtt = mqtt_settings(args)
        settings = Settings(
            mission,
            listen=listen,
            ids_per_network=args.ids_per_network,
            time_scale=args.time_scale,
            lockstep=lockstep,
            discovery_timeout=args.discovery_timeout,
            signing_key=_key(args.signing_passphrase),
            tlog=tlog,
            gcs=gcs_endpoints(args),
            learn_gcs=args.learn_gcs,
            gcs_vehicles=args.gcs_vehicles,
            gcs_rate=args.gcs_rate,
            mqtt=mqtt,
            serve=serve,
            ticklog=journals,
            queue=queue,
        )

        def each(result: LiveResult, flown: Mission, _mission_id: str) -> None:
            """--serve: each mission's outputs in DIR/<mission id>/ (its journal's folder) as
            soon as it ends."""
            where = None if journals is None else journals.end(result.metrics["ended"])
            written = write_outputs(result, flown, where, not args.no_figures)
            progress.close()
            print_summary(result, flown, written)

        factory = None if queue is None or mqtt is None else republishing(mqtt, queue)
        views = console_views(args, mission, args.web_default, args.web_one_off)
        try:
            result, ended = asyncio.run(
                fly(settings, progress, each if serve else None, factory, views)
            )
        finally:
            progress.close()
        if journals is not None and not serve:
            journals.end(result.metrics["ended"])
    if not serve:
        written = write_outputs(result, mission, out, not args.no_figures)
        if out is not None:
            written.append(out / "flight.tlog")
        print_summary(result, mission, written)
    elif out is not None:
        print(f"tlog       {out / 'flight.tlog'}")
    return _exit_code(ended)


DEFAULT_GCS = ("127.0.0.1", 14550)  # where QGroundControl listens by default


def gcs_endpoints(args: argparse.Namespace) -> tuple[tuple[str, int], ...]:
    """--gcs endpoints (QGroundControl's default port unless given), none with --no-gcs."""
    if args.no_gcs:
        return ()
    return tuple(dict.fromkeys(args.gcs or [DEFAULT_GCS]))


def gcs_vehicles(text: str) -> forwarding.Vehicles:
    """argparse type of --gcs-vehicles (forwarding.Vehicles.parse, its error as usage)."""
    try:
        return forwarding.Vehicles.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def gcs_rate(text: str) -> float:
    """argparse type of --gcs-rate: Hz, or 'off'."""
    try:
        return forwarding.parse_rate(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def run_live(args: argparse.Namespace) -> int:
    """Handler of ``swarmd run``."""
    return live(args, load_mission(args.mission), args.listen)


def add_live_options(parser: argparse.ArgumentParser, time_scale: float) -> None:
    """The options `run` and `demo` share."""
    add_mqtt_options(parser)
    parser.add_argument(
        "--gcs",
        type=udp_address,
        action="append",
        metavar="udp:HOST:PORT",
        help="a ground station to forward the fleet to and route back from, as a MAVLink "
        "router does (repeatable; network k goes to PORT + k; default udp:127.0.0.1:14550, "
        "where QGroundControl listens)",
    )
    parser.add_argument(
        "--no-gcs",
        action="store_true",
        help="forward to no ground station (with --learn-gcs one may still connect to swarmd's "
        "port itself)",
    )
    parser.add_argument(
        "--learn-gcs",
        action="store_true",
        help="take any host whose ground-station heartbeat reaches swarmd's port as a ground "
        f"station (at most {LEARNED_LIMIT} per network, forgotten after {LEARNED_TIMEOUT:g} s "
        "of silence); without signing, anyone who reaches the port then commands the fleet",
    )
    parser.add_argument(
        "--gcs-vehicles",
        type=gcs_vehicles,
        metavar="all|none|LIST",
        help="the vehicles the ground stations are shown and may command: all, none (swarmd's "
        "own component only), or SYSIDS on every network and NETWORK:SYSIDS, a SYSIDS one id "
        "or a range, e.g. 1-10,0:17,1:3-5 (default: all of a fleet of at most "
        f"{forwarding.SHOWN_BY_DEFAULT}, else its first {forwarding.SHOWN_BY_DEFAULT}: "
        "QGroundControl is not usable with many more)",
    )
    parser.add_argument(
        "--gcs-rate",
        type=gcs_rate,
        metavar="HZ|off",
        help="at most HZ frames a second per vehicle and message type to the ground stations; "
        "heartbeats, STATUSTEXT, acks, PARAM_*, MISSION_* and replies always pass (default: "
        f"off for a fleet of at most {forwarding.SHOWN_BY_DEFAULT}, else "
        f"{forwarding.DEFAULT_RATE_HZ:g})",
    )
    parser.add_argument(
        "--time-scale",
        type=number_in(0.0, MAX_SCALE, "x real time"),
        default=time_scale,
        help=f"mission seconds per wall second; the vehicles must run the same (default "
        f"{time_scale:g})",
    )
    parser.add_argument(
        "--ids-per-network",
        type=ids_per_network,
        default=IDS_PER_NETWORK,
        help="system ids per MAVLink network; network k listens on PORT + k (default 254)",
    )
    parser.add_argument(
        "--discovery-timeout",
        type=number_in(0.0, 3600.0, "seconds"),
        default=30.0,
        help="mission seconds to wait for the whole fleet's heartbeats (default 30)",
    )
    parser.add_argument(
        "--signing-passphrase",
        default=os.environ.get(SIGNING_ENV),
        metavar="TEXT",
        help=f"MAVLink 2 signing, key = SHA-256 of TEXT; default from ${SIGNING_ENV}",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the two PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress line, warnings only")


def add_run_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd run --mission MISSION [--listen udp:127.0.0.1:14540] [--out DIR]``."""
    parser = commands.add_parser(
        "run", help="fly a mission live: guidance over MAVLink to the fleet's autopilots"
    )
    parser.add_argument("--mission", required=True, metavar="MISSION", help="mission JSON file")
    parser.add_argument(
        "--listen",
        type=udp_address,
        default=("127.0.0.1", 14540),
        metavar="udp:HOST:PORT",
        help="where the vehicles send (default udp:127.0.0.1:14540)",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="directory for metrics, trajectory, figures, flight.tlog, ticks.jsonl (a folder "
        "holding an earlier run's gets the new one in DIR/run-2, run-3, ...)",
    )
    parser.add_argument(
        "--state",
        metavar="FILE",
        help=f"--serve: where the queue is kept across restarts (default DIR/{STATE} with "
        "--out; without either it is kept in memory only)",
    )
    parser.add_argument(
        "--serve",
        action="store_true",
        help="stay up after the mission and fly the missions uploaded over MQTT or the "
        "console (needs --mqtt or --web), one after another, until SIGINT or SIGTERM; each "
        "mission's outputs go to DIR/<mission id>/",
    )
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="fly on the simulated world's clock, each tick on the whole fleet's report of one "
        "physics step, as fast as the machine allows (the fleet must run sim-autopilot "
        "--lockstep; sim_autopilot/lockstep.py); not with --time-scale",
    )
    add_live_options(parser, 1.0)
    add_web_options(parser, None)
    parser.set_defaults(handler=run_live, web_default=None, web_one_off=False)
