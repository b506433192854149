"""What the daemon tells of the mission flying: its events (stamped with mission time, into the
Sortie's log and the log), a vehicle's events (to the ground stations as that vehicle's
companion, and to MQTT when the topic tree names their kind), the mission's phase (to MQTT), and
what the vehicles themselves say. One place, so that every part tells it the same way."""

from __future__ import annotations

import logging
from collections.abc import Awaitable, Callable

from swarmd.clock import Timekeeper
from swarmd.daemon import gcs
from swarmd.daemon.flight import FlightError
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.roster import Roster
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.transport import Addr
from swarmd.mqtt.payloads import EventKind, MissionPhase

# The daemon's one logger, shared by the modules it was split into: its lines keep their name.
log = logging.getLogger("swarmd.daemon.daemon")

Current = Callable[[], Sortie]
"""The Sortie of the mission flying now (a new one for each mission)."""


class Journal:
    """Tells the current Sortie's story through the log, the link and its publisher."""

    def __init__(
        self, clock: Timekeeper, roster: Roster, link: MavlinkLink, current: Current
    ) -> None:
        self.clock = clock
        self.roster = roster
        self.link = link
        self.current = current

    def event(self, text: str) -> None:
        """A line in the mission's events, stamped with mission seconds, and in the log."""
        s = self.current()
        stamp = self.clock.now() - (s.mission_t0 or 0.0)
        s.events.append(f"t={stamp:7.1f} s  {text}")
        log.info("%s", text)

    def vehicle_event(
        self, i: int, text: str, severity: int = gcs.INFO, kind: EventKind | None = None
    ) -> None:
        """An event of one vehicle: logged, told to the ground stations as that vehicle's
        companion, and published on MQTT when it is of a kind the topic tree names."""
        s = self.current()
        self.event(f"{self.roster.label(i)} {text}")
        if kind is not None and s.publisher is not None:
            s.publisher.event(kind, s.t, text, i)
        if s.reporter is not None:
            for msg in s.reporter.texts(severity, text):
                network, frame = s.reporter.vehicle(i, msg)
                self.link.send_gcs(network, frame)

    def moved(self, key: tuple[int, int], old: Addr, new: Addr) -> None:
        """A vehicle is heard from a new address (after silence at the old one): an event, as
        it is what an attacker who had taken the address over would cause."""
        text = f"moved from {old[0]}:{old[1]} to {new[0]}:{new[1]}"
        i = self.roster.index.get(key)
        if i is None:
            network, sysid = key
            self.event(f"sysid {sysid} (network {network}, not flying) {text}")
        else:
            self.vehicle_event(i, text, gcs.WARNING, "address_changed")

    def refused(self, key: tuple[int, int], known: Addr, addr: Addr) -> None:
        """A vehicle's system id heard from an address not its own: a spoofer, most likely
        (said once per vehicle; every such frame is counted as wrong_address)."""
        network, sysid = key
        where = f"sysid {sysid}" if network == 0 else f"sysid {sysid} (network {network})"
        log.warning(
            "%s heard from %s:%d, not from its own address %s:%d: discarded (counted as "
            "wrong_address, said once)", where, addr[0], addr[1], known[0], known[1],
        )  # fmt: skip

    def phase(self, phase: MissionPhase, reasons: tuple[str, ...] = ()) -> None:
        """The mission's phase, published; its final state to the mission's status too, an
        `aborted` with its reasons (never none: the mission's `ended` at least)."""
        s = self.current()
        s.phase = phase
        if phase == "aborted" and not reasons:
            reasons = (s.ended or "aborted",)
        if s.publisher is None:
            return
        s.publisher.phase(s.t, phase, self.roster.size)
        if phase in ("done", "aborted"):
            s.publisher.bridge.set_mission_state(s.mission_id, phase, reasons)

    def vehicle_text(self, index: int, severity: int, text: str) -> None:
        """A vehicle's STATUSTEXT: its warnings and worse are worth a line; its chatter
        ("Landing detected", times 25) is for --verbose logs only."""
        level = logging.WARNING if severity <= 4 else logging.DEBUG  # MAV_SEVERITY_WARNING
        log.log(level, "%s says: %s", self.roster.label(index), text)

    async def attempt(self, i: int, step: Awaitable[None]) -> None:
        """A procedure on vehicle `i` whose failure is an event, not the end of its caller."""
        try:
            await step
        except FlightError as exc:
            self.event(f"{self.roster.label(i)}: {exc}")
