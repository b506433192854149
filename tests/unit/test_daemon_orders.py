"""What operations decide, carried out alone (swarmd/daemon/orders.py), on a Sortie with no
Daemon, no vehicle and no broker: hold pauses (and, in the air, flies everyone to HOLD), resume
flies on, abort ends the mission returning home, an upload answers its verdict and wakes the
idle service."""

from __future__ import annotations

import asyncio

from swarmd.clock import Clock
from swarmd.daemon.journal import Journal
from swarmd.daemon.link import COMPID, SYSID, MavlinkLink
from swarmd.daemon.operations import Operations
from swarmd.daemon.orders import Orders
from swarmd.daemon.roster import Roster
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.transport import MemoryTransport
from swarmd.mqtt.payloads import Command
from tests.integration.small import small_mission


class Recorded:
    """An Orders on a fresh Sortie, and what it asked of the rest of the daemon."""

    def __init__(self, serve: bool = True) -> None:
        self.sortie = Sortie.of(small_mission("first", 60.0), "first")
        clock = Clock()
        roster = Roster(self.sortie.geodesy, self.sortie.contacts, SYSID, COMPID)
        link = MavlinkLink(MemoryTransport(), 1, clock)
        journal = Journal(clock, roster, link, lambda: self.sortie)
        self.pauses = 0
        self.held: list[int] = []
        self.stops: list[tuple[str, bool]] = []
        self.wake = asyncio.Event()
        self.orders = Orders(
            Operations(serve, 1, 254), journal, lambda: self.sortie,
            pause=self.pause, stop=lambda reason, land: self.stops.append((reason, land)),
            wake=self.wake, hold=self.held.append,
        )  # fmt: skip

    def pause(self) -> None:
        self.pauses += 1


def test_hold_in_bring_up_waits_and_in_the_air_holds_now_and_resume_flies_on() -> None:
    r = Recorded()
    r.orders.on_command(Command(command="hold"))  # starting: the vehicles hold once brought up
    assert (r.sortie.paused, r.pauses) == (True, 0)
    r.orders.on_command(Command(command="resume"))
    assert (r.sortie.paused, r.sortie.resumed) == (False, False)
    r.sortie.phase = "flying"
    r.orders.on_command(Command(command="hold"))
    assert (r.sortie.paused, r.pauses) == (True, 1)
    r.sortie.phase = "held"
    r.orders.on_command(Command(command="resume"))
    assert (r.sortie.paused, r.sortie.resumed, r.sortie.phase) == (False, True, "flying")
    assert r.sortie.events[-1].endswith("resumed: flying every vehicle back to OFFBOARD")
    assert r.stops == []


def test_abort_returns_home_and_start_supersedes() -> None:
    r = Recorded()
    r.sortie.phase = "flying"
    assert r.orders.on_upload("next-1", small_mission("next", 3.0)) == "queued"
    assert r.wake.is_set()
    r.orders.on_command(Command(command="abort"))
    assert r.sortie.return_home
    assert r.stops == [("command abort", True)]
    r.wake.clear()
    r.orders.on_command(Command(command="start"))
    assert r.stops[-1] == ("superseded by start", False)
    assert r.wake.is_set()
