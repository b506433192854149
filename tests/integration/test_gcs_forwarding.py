"""A fleet larger than QGroundControl takes, flown with swarmd's default forwarding (real UDP on
127.0.0.1): a QGroundControl-like station linked to swarmd's port (tests/integration/qgc.py)
hears only the fleet's first SHOWN_BY_DEFAULT vehicles, their streams thinned to the default
rate per vehicle and message type, and still connects to each of them (version, every
parameter, the mission counts); a command for a vehicle it was not shown is not routed."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import defaultdict

import pytest

from sim_autopilot.fleet import FleetHost
from sim_autopilot.px4 import Mode
from swarmd import mavlink as mav
from swarmd.daemon.daemon import Daemon
from swarmd.daemon.demo import free_ports
from swarmd.daemon.forwarding import DEFAULT_RATE_HZ, SHOWN_BY_DEFAULT
from swarmd.daemon.settings import Settings
from swarmd.mission import mission_from_data
from tests.integration.qgc import QgcStation, Vehicle

pytestmark = pytest.mark.integration

FLEET = SHOWN_BY_DEFAULT + 3
CONNECT_S = 120.0  # a bound on the wait, far above the few seconds it takes
WATCH_S = 4.0  # wall seconds of telemetry watched after the connect
RTL = 20
HIDDEN = FLEET  # the last vehicle: not shown


class CountingStation(QgcStation):
    """QgcStation keeping when it heard each (sysid, component, type)."""

    def __init__(self, peer: tuple[str, int]) -> None:
        super().__init__(peer)
        self.times: dict[tuple[int, int, str], list[float]] = defaultdict(list)

    def _take(self, msg: mav.Message) -> None:
        key = (msg.get_srcSystem(), msg.get_srcComponent(), msg.get_type())
        self.times[key].append(time.monotonic())
        super()._take(msg)


async def fly() -> tuple[list[Vehicle], CountingStation, Daemon, list[Mode], tuple[float, float]]:
    m = mission_from_data(
        {
            "name": "gcs-forwarding",
            "duration": 600.0,
            "fleet": {
                "count": FLEET,
                "altitude": 3.0,
                "layout": {"kind": "grid", "center": [0, 0], "spacing": 4},
            },
            "target": {"position": [400, 400]},
        }
    )
    port = free_ports(1, 26540)
    host = FleetHost(m, ("127.0.0.1", port), time_scale=1.0)
    ready = asyncio.Event()
    serving = asyncio.create_task(host.run(ready))
    await ready.wait()
    daemon = Daemon(Settings(m, listen=("127.0.0.1", port), gcs=(), learn_gcs=True))
    flying = asyncio.create_task(daemon.run())
    try:
        while daemon.sortie.mission_t0 is None:
            assert not flying.done(), flying
            await asyncio.sleep(0.05)
        async with CountingStation(("127.0.0.1", port)) as station:
            vehicles = await station.connected(SHOWN_BY_DEFAULT, CONNECT_S)
            # An operator's return for a vehicle it was never shown, as a script might send.
            station.send(
                mav.build(
                    "COMMAND_LONG", target_system=HIDDEN, target_component=1, command=RTL,
                    confirmation=0, param1=0, param2=0, param3=0, param4=0, param5=0,
                    param6=0, param7=0,
                )
            )  # fmt: skip
            start = time.monotonic()
            await asyncio.sleep(WATCH_S)
            window = (start, time.monotonic())
        modes = [v.state.mode for v in host.vehicles]
        daemon.stop("test over", land=False)
        await asyncio.wait_for(flying, 60)
    finally:
        serving.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await serving
    return vehicles, station, daemon, modes, window


def test_a_large_fleet_shows_its_first_vehicles_thinned_and_they_connect() -> None:
    vehicles, station, daemon, modes, (start, end) = asyncio.run(fly())
    shown = list(range(1, SHOWN_BY_DEFAULT + 1))
    # Connected to every vehicle it is shown, and to no other.
    assert [v.sysid for v in vehicles] == shown
    assert [v.failed for v in vehicles if v.failed] == []
    assert all(v.done_at is not None and v.version and v.param_count for v in vehicles)
    assert all(len(v.params) == v.param_count for v in vehicles)
    heard = {sysid for sysid, _, _ in station.times}
    assert heard == {*shown, 255}  # the hidden ones not at all, swarmd's own component yes
    # The streams were thinned to the cap: counted over the watched window (at most the cap
    # and one frame of credit), for every vehicle and type above it (ATTITUDE at 15 Hz).
    attitude = 0
    for (_, _, kind), times in station.times.items():
        if kind in ("ATTITUDE", "GLOBAL_POSITION_INT", "ADSB_VEHICLE", "VFR_HUD"):
            inside = sum(start <= t <= end for t in times)
            assert inside <= DEFAULT_RATE_HZ * (end - start) + 2, kind
            attitude += kind == "ATTITUDE" and inside > 0
    assert attitude == SHOWN_BY_DEFAULT  # thinned, not cut off
    forwarding = daemon.router.forwarding
    assert forwarding.thinned > 0
    assert forwarding.hidden > 0
    # Heartbeats pass whole: about 1 Hz of each shown vehicle.
    beats = [
        sum(start <= t <= end for t in station.times[sysid, 1, "HEARTBEAT"]) for sysid in shown
    ]
    assert min(beats) >= WATCH_S - 2
    # The command for the vehicle not shown reached no one: it flies on in OFFBOARD.
    assert daemon.router.unshown >= 1
    assert modes == [Mode.OFFBOARD] * FLEET
    assert not [e for e in daemon.sortie.events if "taken over" in e]
    assert daemon.sortie.ended == "test over"
