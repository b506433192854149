"""The fleet gathered for a mission: discovered by heartbeat (until the mission's fleet.count
answered, or discovery_timeout), the mission's vehicles chosen from those heard (roster.py; for a
served mission, from those that can fly: not terminated, a heartbeat within the link timeout;
those that cannot are said, and a mission short of vehicles flies with those it has) and given
the mission's per-vehicle state, then every one brought up (flight.py: rates, arm, takeoff,
setpoint stream, OFFBOARD) at once.
A vehicle that fails is said why and tried again while the mission flies (supervisor.py); a
mission with none up, or none that can fly, is a LinkError that says why."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from swarmd.daemon.flight import BringUp, FlightError, Pilot
from swarmd.daemon.gcs import GcsReporter
from swarmd.daemon.journal import Journal, log
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.outlet import Fanout
from swarmd.daemon.publish import Publisher
from swarmd.daemon.roster import Roster, label_of
from swarmd.daemon.settings import Settings
from swarmd.daemon.sortie import Sortie
from swarmd.errors import LinkError
from swarmd.mission import Mission


def bring_up_plan(mission: Mission) -> BringUp:
    """Position and attitude at twice the guidance rate: a pose at most half a tick old."""
    return BringUp(2.0 / mission.dt, mission.fleet.altitude, mission.dt)


class Muster:
    """Discovers, assigns and brings up the fleet of the Sortie it is handed."""

    def __init__(
        self,
        settings: Settings,
        roster: Roster,
        pilot: Pilot,
        link: MavlinkLink,
        journal: Journal,
        bridge: Callable[[], Fanout],
    ) -> None:
        self.s = settings
        self.roster = roster
        self.pilot = pilot
        self.link = link
        self.journal = journal
        self.bridge = bridge  # the outlets (MQTT, the views), once the daemon runs (empty: none)

    async def discover(self, s: Sortie) -> None:
        """Wait for the mission's fleet to answer, then assign it (unless the mission ended)."""
        want = s.mission.fleet.count
        where = ", ".join(f"udp:{self.s.listen[0]}:{p}" for p in self.link.ports)
        log.info("waiting for %d vehicles on %s", want, where)
        await self.pilot.until(
            lambda: len(self.roster.candidates) >= want or s.end.is_set(),
            self.s.discovery_timeout,
        )
        if s.end.is_set():
            return
        if not self.roster.candidates:
            raise LinkError(
                f"no vehicle heartbeat on {where} within {self.s.discovery_timeout:g} s: is "
                "sim-autopilot (or the fleet) sending there?"
            )
        self.assign(s, "answered")

    def assign(self, s: Sortie, heard: str, *, fit: bool = False) -> None:
        """The mission's fleet is set from the vehicles heard (`fit`: only from those that can
        fly now): per-vehicle state, and say who flies. The first mission's fleet is the one
        that answered discovery, every one just heard: a terminated one among them fails its
        bring-up, and is reported with the others that did."""
        now = self.pilot.clock.now()
        unfit = self.roster.unfit(now, self.s.link_timeout) if fit else {}
        extra = self.roster.assign(s.mission.fleet.count, unfit)
        n, want, j = self.roster.size, s.mission.fleet.count, self.journal
        s.unfit = {label_of(k): why for k, why in unfit.items()}
        keys = self.roster.keys
        bridge = self.bridge()
        publisher = None if not bridge else Publisher(bridge, s.mission_id, s.mission, keys)
        s.fleet(keys, GcsReporter(keys, self.s.signing_key), publisher)
        j.phase("starting")
        if extra:
            j.event(f"{len(extra)} vehicles beyond the mission's {want} left out: {extra}")
        if unfit:
            cannot = "; ".join(f"{k}: {why}" for k, why in s.unfit.items())
            j.event(f"{len(unfit)} vehicles heard cannot fly, left out: {cannot}")
        if n < want:
            can = "can fly" if unfit else heard
            j.event(f"only {n} of {want} vehicles {can}; flying with them")
        else:
            j.event(f"{s.mission_id}: {n} vehicles")

    async def bring_up_all(self, s: Sortie) -> None:
        """Every vehicle of the fleet up and in OFFBOARD, at once; LinkError if none is."""
        plan = bring_up_plan(s.mission)
        if self.roster.size == 0:
            why = "; ".join(f"{k}: {v}" for k, v in s.unfit.items()) or "none heard"
            raise LinkError(f"no vehicle can fly: {why}")

        async def one(i: int) -> None:
            try:
                await self.pilot.bring_up(i, plan)
                s.flying[i] = True
            except FlightError as exc:
                s.failures[self.roster.label(i)] = str(exc)
                again = "" if self.roster.terminated[i] else "; tried again while the mission flies"
                self.journal.event(f"{self.roster.label(i)}: not flying: {exc}{again}")

        await asyncio.gather(*(one(i) for i in range(self.roster.size)))
        if not s.flying.any():
            raise LinkError(
                "no vehicle reached OFFBOARD: "
                + "; ".join(f"{k}: {v}" for k, v in s.failures.items())
            )
        self.journal.event(f"{int(s.flying.sum())} vehicles in OFFBOARD, mission starts")
        self.journal.phase("flying")
        self.bridge().set_mission_state(s.mission_id, "flying")
