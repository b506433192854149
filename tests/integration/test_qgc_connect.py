"""A ground station connecting through swarmd, as QGroundControl does, to a fleet of 25 that is
flying a mission (real UDP on 127.0.0.1): every vehicle answers the whole connect sequence
(AUTOPILOT_VERSION, the requests it refuses, every parameter, the mission, fence and rally
counts), each answer from the vehicle it was asked of (through the default rate cap), and the
mission flies on meanwhile with no vehicle leaving the network. How long it takes is measured
by benchmarks/qgc_connect.py."""

from __future__ import annotations

import asyncio
import contextlib

import pytest

from sim_autopilot import params
from sim_autopilot.fleet import FleetHost
from swarmd.daemon.daemon import Daemon
from swarmd.daemon.demo import free_ports
from swarmd.daemon.forwarding import ALL
from swarmd.daemon.settings import Settings
from swarmd.mission import mission_from_data
from tests.integration.qgc import (
    AUTOPILOT_VERSION,
    AVAILABLE_MODES,
    COMPONENT_METADATA,
    MISSION_TYPES,
    PROTOCOL_VERSION,
    QgcStation,
    Vehicle,
)

pytestmark = pytest.mark.integration

FLEET = 25
CONNECT_S = 120.0  # a bound on the wait, far above the few seconds it takes


async def connect_while_flying() -> tuple[list[Vehicle], Daemon, list[str]]:
    m = mission_from_data(
        {
            "name": "qgc-connect",
            "duration": 600.0,
            "fleet": {
                "count": FLEET,
                "altitude": 3.0,
                "layout": {"kind": "grid", "center": [0, 0], "spacing": 4},
            },
            "target": {"position": [400, 400]},
        }
    )
    port = free_ports(1, 25540)
    host = FleetHost(m, ("127.0.0.1", port), time_scale=1.0)
    ready = asyncio.Event()
    serving = asyncio.create_task(host.run(ready))
    await ready.wait()
    # Every vehicle shown (the default shows a fleet of 25 its first 7), at the default cap:
    # the connect sequence's answers pass it.
    daemon = Daemon(
        Settings(m, listen=("127.0.0.1", port), gcs=(), learn_gcs=True, gcs_vehicles=ALL)
    )
    flying = asyncio.create_task(daemon.run())
    try:
        while daemon.sortie.mission_t0 is None:
            assert not flying.done(), flying
            await asyncio.sleep(0.05)
        # QGroundControl with a UDP link to swarmd's port: swarmd learns it by its heartbeat.
        async with QgcStation(("127.0.0.1", port)) as station:
            vehicles = await station.connected(FLEET, CONNECT_S)
        events = list(daemon.sortie.events)
        daemon.stop("test over", land=False)
        await asyncio.wait_for(flying, 60)
    finally:
        serving.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await serving
    return vehicles, daemon, events


def test_every_vehicle_connects_through_swarmd_while_the_mission_flies() -> None:
    vehicles, daemon, events = asyncio.run(connect_while_flying())
    assert [v.sysid for v in vehicles] == list(range(1, FLEET + 1))
    assert [v.failed for v in vehicles if v.failed] == []
    for v in vehicles:
        assert v.done_at is not None
        assert v.version
        # AUTOPILOT_VERSION accepted; the rest refused at once (UNSUPPORTED), never left to
        # QGroundControl's timeouts.
        unsupported = dict.fromkeys((AVAILABLE_MODES, COMPONENT_METADATA, PROTOCOL_VERSION), 3)
        assert v.acks == {AUTOPILOT_VERSION: 0, **unsupported}
        assert v.param_count == len(params.SPECS)
        assert sorted(v.params.items()) == [(i, s.name) for i, s in enumerate(params.SPECS)]
        assert v.counts == dict.fromkeys(MISSION_TYPES, 0)
    # The ground station was routed: swarmd learnt it, and its requests reached the vehicles.
    assert any("ground station 127.0.0.1" in e for e in events)
    assert daemon.router.frames_to_vehicles >= FLEET * 8
    assert daemon.router.unroutable == 0
    # The swarm flew on: nobody dropped out of the network while 25 vehicles connected.
    assert not [e for e in events if "left the network" in e]
    assert daemon.sortie.ended == "test over"
