"""The daemon's inbound router alone (swarmd/daemon/dispatch.py), over the in-memory transport
with the scripted fleet behind it (tests/fakes.py), no Daemon running: vehicles' messages reach
the roster and an unused type is logged once; a ground station's heartbeat makes it an
endpoint; its frames reach the vehicle they address, every vehicle for a broadcast (once, when
they are behind one router's address), none for a system id the fleet does not have; a
takeover is noted only once the mission flies."""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import pytest

from swarmd import mavlink as mav
from swarmd.clock import Clock
from swarmd.daemon import protocol
from swarmd.daemon.dispatch import REQUEST_MESSAGE, Dispatch
from swarmd.daemon.forwarding import Forwarding, Vehicles
from swarmd.daemon.gcs import GcsReporter
from swarmd.daemon.journal import Journal
from swarmd.daemon.link import COMPID, SYSID, MavlinkLink
from swarmd.daemon.roster import Roster
from swarmd.daemon.router import Router
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.transport import Addr, MemoryTransport
from tests.fakes import GCS_ADDR, GCS_SYSID, ScriptedFleet
from tests.integration.small import FLEET, small_mission


@dataclass
class Parts:
    """A Dispatch and what it is handed, wired as the Daemon wires them."""

    fleet: ScriptedFleet
    sortie: Sortie
    roster: Roster
    router: Router
    clock: Clock
    dispatch: Dispatch


def with_dispatch(
    test: Callable[[Parts], None],
    gcs: tuple[Addr, ...] = (),
    learn: bool = False,
    forwarding: Forwarding | None = None,
    wall: Callable[[], float] = time.monotonic,
    router: Addr | None = None,
) -> None:
    """`test` on a Dispatch whose fleet has been heard and assigned, the link open; the
    router learns ground stations if `learn`, forwards as `forwarding` says at `wall`; the
    fleet behind one `router` address, if given."""
    mission = small_mission("dispatch", 60.0)
    transport = MemoryTransport()
    fleet = ScriptedFleet(mission, transport, 1.0, router)
    sortie = Sortie.of(mission, "dispatch")
    clock = Clock()
    roster = Roster(sortie.geodesy, sortie.contacts, SYSID, COMPID)
    router = Router(gcs, 1, learn=learn, forwarding=forwarding, wall=wall)
    link = MavlinkLink(transport, 1, clock, router=router)
    journal = Journal(clock, roster, link, lambda: sortie)
    dispatch = Dispatch(clock, roster, router, link, journal, lambda: sortie)
    link.attach(dispatch.inbound, dispatch.from_gcs)

    async def main() -> None:
        async with link:
            fleet.report()  # discovery: the heartbeats
            roster.assign(FLEET)
            sortie.fleet(roster.keys, GcsReporter(roster.keys, None), None)
            fleet.report()  # and the assigned fleet's telemetry
            test(Parts(fleet, sortie, roster, router, clock, dispatch))

    asyncio.run(main())


def set_mode(sysid: int, mode: int) -> mav.Message:
    return protocol.command_long(protocol.set_mode(mode), sysid, 0)


def routed(fleet: ScriptedFleet, since: int) -> list[int]:
    """The vehicles that got a ground station's command since `since`."""
    return [r.sysid for r in fleet.commands(since) if r.msg.get_srcSystem() == GCS_SYSID]


def test_vehicles_reach_the_roster_and_an_unused_type_is_logged_once(
    caplog: pytest.LogCaptureFixture,
) -> None:
    def test(p: Parts) -> None:
        assert len(p.roster.candidates) == FLEET
        assert (p.roster.has_pose()).all()
        assert (p.roster.custom_mode == protocol.POSCTL).all()
        vibration = mav.build(
            "VIBRATION", time_usec=0, vibration_x=0.0, vibration_y=0.0, vibration_z=0.0,
            clipping_0=0, clipping_1=0, clipping_2=0,
        )  # fmt: skip
        with caplog.at_level(logging.INFO, logger="swarmd.daemon.daemon"):
            for sysid in (1, 2, 1):
                p.fleet.send(sysid, vibration)
        assert p.roster.counts.unused_types["VIBRATION"] == 3
        lines = [r.getMessage() for r in caplog.records if "not used" in r.getMessage()]
        assert lines == ["not used by the guidance: VIBRATION (counted)"]

    with_dispatch(test)


GCS_HEARTBEAT = mav.build(
    "HEARTBEAT", type=protocol.GCS_TYPE, autopilot=protocol.NO_AUTOPILOT, base_mode=0,
    custom_mode=0, system_status=0, mavlink_version=3,
)  # fmt: skip


def test_a_ground_station_heartbeat_makes_it_an_endpoint_when_learning() -> None:
    def test(p: Parts) -> None:
        assert not p.router.is_gcs(0, GCS_ADDR)
        p.fleet.from_gcs(GCS_HEARTBEAT)
        assert p.router.is_gcs(0, GCS_ADDR)
        assert p.roster.size == FLEET  # not taken for a vehicle
        (event,) = p.sortie.events
        assert event.endswith(f"ground station 127.0.0.9:14550 (sysid {GCS_SYSID}) joined")
        mark = len(p.fleet.log)
        p.fleet.from_gcs(set_mode(3, protocol.POSCTL))  # from now on, its frames are routed
        assert routed(p.fleet, mark) == [3]

    with_dispatch(test, learn=True)


def test_without_learning_a_ground_station_heartbeat_makes_it_nothing(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Issue 11: one heartbeat made any host a trusted ground station. Not learned, not
    routed, refused (said once, counted), and the vehicles hear nothing of it."""

    def test(p: Parts) -> None:
        with caplog.at_level(logging.WARNING):
            for _ in range(3):
                p.fleet.from_gcs(GCS_HEARTBEAT)
        mark = len(p.fleet.log)
        p.fleet.from_gcs(set_mode(3, protocol.POSCTL))
        assert routed(p.fleet, mark) == []
        assert not p.router.is_gcs(0, GCS_ADDR)
        assert p.router.refused == 3
        assert p.sortie.events == []
        lines = [r.message for r in caplog.records if "ground station" in r.message]
        assert lines == [f"ground station 127.0.0.9:14550 (sysid {GCS_SYSID}) not taken: see "
                         "--learn-gcs (refusals counted)"]  # fmt: skip

    with_dispatch(test)


ROUTER: Addr = ("10.0.0.1", 14550)


@pytest.mark.parametrize("router", [None, ROUTER])
def test_frames_go_to_the_vehicle_addressed_to_all_for_a_broadcast_to_none_unknown(
    router: Addr | None,
) -> None:
    def test(p: Parts) -> None:
        mark = len(p.fleet.log)
        p.fleet.from_gcs(set_mode(2, protocol.POSCTL))
        assert routed(p.fleet, mark) == [2]
        assert p.fleet.vehicle(2).mode == protocol.POSCTL
        mark = len(p.fleet.log)
        p.fleet.from_gcs(set_mode(0, protocol.HOLD))  # target_system 0: everyone
        assert sorted(routed(p.fleet, mark)) == list(range(1, FLEET + 1))
        mark = len(p.fleet.log)
        p.fleet.from_gcs(set_mode(9, protocol.HOLD))  # no such vehicle
        assert routed(p.fleet, mark) == []
        broadcast = FLEET if router is None else 1  # once an address
        assert (p.router.frames_to_vehicles, p.router.unroutable) == (1 + broadcast, 1)

    with_dispatch(test, gcs=(GCS_ADDR,), router=router)


class Wall:
    """A wall clock the test moves."""

    t = 100.0

    def __call__(self) -> float:
        return self.t


def heard(p: Parts, since: int) -> list[tuple[int, str]]:
    """(sysid, type) of the vehicles' frames the ground station got since `since`."""
    codec = mav.Codec(0, 0)
    return [
        (m.get_srcSystem(), m.get_type())
        for d in p.fleet.to_gcs[since:]
        for m in codec.parse(d.data).messages
        if m.get_srcSystem() != SYSID
    ]


@pytest.mark.parametrize("router", [None, ROUTER])
def test_a_station_gets_the_vehicles_it_is_shown_thinned_and_what_it_asked_for(
    router: Addr | None,
) -> None:
    """Behind a router, the fleet's packed hot frames are forwarded each as its sender's."""
    wall = Wall()

    def test(p: Parts) -> None:
        mark = len(p.fleet.to_gcs)
        wall.t += 1.0
        p.fleet.report()
        assert sorted(heard(p, mark)) == sorted(
            (s, k) for s in (1, 2)
            for k in ("HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "EXTENDED_SYS_STATE")
        )  # fmt: skip
        mark = len(p.fleet.to_gcs)
        p.fleet.report()  # at once: over the 1 Hz cap, but the heartbeats
        assert sorted(heard(p, mark)) == [(1, "HEARTBEAT"), (2, "HEARTBEAT")]
        attitude = float(mav.msg_id("ATTITUDE"))
        request = protocol.Command(REQUEST_MESSAGE, (attitude, 0, 0, 0, 0, 0, 0), "request")
        ask = protocol.command_long(request, 1, 0)
        p.fleet.from_gcs(ask)
        mark = len(p.fleet.to_gcs)
        p.fleet.report()
        assert sorted(heard(p, mark)) == [(1, "ATTITUDE"), (1, "HEARTBEAT"), (2, "HEARTBEAT")]

    shown = Forwarding(Vehicles.parse("0:1-2"), 1.0)
    with_dispatch(test, gcs=(GCS_ADDR,), forwarding=shown, wall=wall, router=router)


def test_a_station_commands_only_the_vehicles_it_is_shown() -> None:
    def test(p: Parts) -> None:
        mark = len(p.fleet.log)
        p.fleet.from_gcs(set_mode(2, protocol.POSCTL))
        p.fleet.from_gcs(set_mode(3, protocol.HOLD))  # in the fleet, not shown
        assert routed(p.fleet, mark) == [2]
        mark = len(p.fleet.log)
        p.fleet.from_gcs(set_mode(0, protocol.HOLD))  # a broadcast: to the shown ones
        assert sorted(routed(p.fleet, mark)) == [1, 2]
        assert [p.fleet.vehicle(i).mode == protocol.HOLD for i in (1, 2, 3)] == [1, 1, 0]
        assert (p.router.unshown, p.router.unroutable) == (1, 0)

    with_dispatch(test, gcs=(GCS_ADDR,), forwarding=Forwarding(Vehicles.parse("1-2")))


def test_a_takeover_is_noted_once_the_mission_flies() -> None:
    def test(p: Parts) -> None:
        p.fleet.from_gcs(set_mode(2, protocol.POSCTL))  # in bring-up: swarmd's to command
        assert p.sortie.takeovers.free.all()
        assert p.sortie.events == []
        p.sortie.start_clock(p.clock.now())
        told = len(p.fleet.to_gcs)
        p.fleet.from_gcs(set_mode(2, protocol.POSCTL))
        assert p.sortie.takeovers.free.tolist() == [True, False, True, True]
        (event,) = p.sortie.events
        by = f"an operator at {GCS_ADDR[0]}:{GCS_ADDR[1]}"
        assert event.endswith(f"sysid 2 taken over by {by} (set mode POSCTL): held off")
        texts = [
            (m.get_srcSystem(), m.get_type())
            for d in p.fleet.to_gcs[told:]
            for m in mav.Codec(0, 0).parse(d.data).messages
        ]
        assert (2, "STATUSTEXT") in texts  # told to the ground station as sysid 2's companion
        p.fleet.from_gcs(set_mode(3, protocol.OFFBOARD))  # OFFBOARD is no takeover
        assert p.sortie.takeovers.free.tolist() == [True, False, True, True]

    with_dispatch(test, gcs=(GCS_ADDR,))


def test_a_ground_stations_setpoints_take_their_vehicles_over_a_broadcast_all() -> None:
    def test(p: Parts) -> None:
        p.fleet.from_gcs(mav.velocity_setpoint(2, 0, 1.0, 0.0, 0.0))  # in bring-up
        assert p.sortie.takeovers.free.all()  # swarmd's to bring up ...
        assert p.sortie.takeovers.streamed(p.clock.now()).tolist() == [False, True, False, False]
        p.sortie.start_clock(p.clock.now())  # ... though it streams nothing to it (loop.py)
        p.fleet.from_gcs(mav.velocity_setpoint(2, 0, 1.0, 0.0, 0.0))
        assert p.sortie.takeovers.free.tolist() == [True, False, True, True]
        p.fleet.from_gcs(mav.velocity_setpoint(0, 0, 1.0, 0.0, 0.0))  # to every vehicle
        assert not p.sortie.takeovers.free.any()
        held = [e for e in p.sortie.events if "taken over" in e]
        assert len(held) == FLEET  # each once
        assert held[0].endswith("sysid 2 taken over by an operator at 127.0.0.9:14550 "
                                "(setpoints: SET_POSITION_TARGET_LOCAL_NED): held off")  # fmt: skip

    with_dispatch(test, gcs=(GCS_ADDR,))
