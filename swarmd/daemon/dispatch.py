"""Where inbound MAVLink goes, as the link hands it over (link.py): a vehicle's messages to the
roster (roster.py: a dispatch table, unused types counted and logged once here; the link
decodes the hot frames of the fleet vehicles at their addresses without pymavlink), a heartbeat
of a ground station not yet known to the router as a new endpoint, and a ground station's
frames, as they came, to the vehicle they address (every vehicle of the network for a
broadcast, once to each address) if the stations are shown it (forwarding.py), an
operator's takeover of a vehicle (a command, or a setpoint stream of their own) noted
(takeover.py) so that swarmd lets it be."""

from __future__ import annotations

from swarmd import mavlink as mav
from swarmd.clock import Timekeeper
from swarmd.daemon import gcs, protocol
from swarmd.daemon.journal import Current, Journal, log
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.roster import Roster
from swarmd.daemon.router import Router, is_setpoint, takeover, target_of
from swarmd.daemon.transport import Addr

REQUEST_MESSAGE = mav.const("MAV_CMD_REQUEST_MESSAGE")  # param1: the message wanted


class Dispatch:
    """The link's two inbound callbacks: `inbound` (vehicles) and `from_gcs` (ground stations)."""

    def __init__(
        self,
        clock: Timekeeper,
        roster: Roster,
        router: Router,
        link: MavlinkLink,
        journal: Journal,
        current: Current,
    ) -> None:
        self.clock = clock
        self.roster = roster
        self.router = router
        self.link = link
        self.journal = journal
        self.current = current
        self.unused_logged: set[str] = set()  # message types already said to be unused
        link.attach_hot(roster.owner)  # the hot path (link.py)

    def inbound(self, network: int, addr: Addr, msg: mav.Message) -> None:
        """A message from a vehicle, or a new ground station's first heartbeat."""
        if (
            msg.get_type() == "HEARTBEAT"
            and mav.integer(msg, "type") == protocol.GCS_TYPE
            and not self.router.is_gcs(network, addr)
            and not self._a_vehicles(network, addr)  # its link stays the vehicle's
        ):
            sysid = msg.get_srcSystem()
            if self.router.learn(network, addr):  # a ground station given a link to swarmd
                self.journal.event(f"ground station {addr[0]}:{addr[1]} (sysid {sysid}) joined")
            elif self.router.refused == 1:
                why = "the bound reached" if self.router.allow_learning else "see --learn-gcs"
                log.warning(
                    "ground station %s:%d (sysid %d) not taken: %s (refusals counted)",
                    addr[0], addr[1], sysid, why,
                )  # fmt: skip
            return
        self.roster.handle(network, addr, msg, self.clock.now())
        for kind in self.roster.counts.unused_types.keys() - self.unused_logged:
            self.unused_logged.add(kind)
            log.info("not used by the guidance: %s (counted)", kind)

    def _a_vehicles(self, network: int, addr: Addr) -> bool:
        """Whether `addr` is where a vehicle of `network` (in the fleet or not) is heard."""
        candidates = self.roster.candidates.items()  # every vehicle heard, the fleet's too
        return any(net == network and c.addr == addr for (net, _), c in candidates)

    def from_gcs(self, network: int, addr: Addr, msg: mav.Message) -> None:
        """Route a ground station's message to the vehicle it addresses (to every vehicle of
        the network for a broadcast), as it came; note an operator's takeover."""
        self.router.heard(network, addr)
        frame = mav.frame_bytes(msg)
        target = target_of(msg)
        shown = self.router.forwarding.shown
        if target == 0:  # once an address: behind a router's, each vehicle hears one copy
            vehicles = list(
                dict.fromkeys(
                    a for (net, i), a in self.roster.addresses() if net == network and shown(net, i)
                )
            )
        elif not shown(network, target):  # a station commands only what it was shown
            self.router.unshown += 1
            return
        else:
            found = self.roster.address_of(network, target)
            if found is None:
                self.router.unroutable += 1
                return
            vehicles = [found]
        if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT") and (
            mav.integer(msg, "command") == REQUEST_MESSAGE
            and mav.is_finite(param := mav.flt(msg, "param1"))
            and 0 <= param < 1 << 24
        ):  # its answer passes the rate cap
            self.router.forwarding.asked(network, target, int(param), self.router.wall())
        for a in vehicles:
            self.link.send_raw(network, a, frame)
        self.router.frames_to_vehicles += len(vehicles)
        s, now, index = self.current(), self.clock.now(), self.roster.index
        if is_setpoint(msg):  # the operator flies it: swarmd sends it nothing (loop.py)
            streamed = f"setpoints: {msg.get_type()}"
            if target == 0:  # a broadcast: to every vehicle of the network
                hit = [i for (net, _), i in index.items() if net == network]
            else:
                hit = [i] if (i := index.get((network, target))) is not None else []
            hold = s.mission_t0 is not None
            for i in hit:
                if i < s.takeovers.state.size and s.takeovers.stream(i, now, hold=hold):
                    self._taken(i, addr, streamed)
            return
        i = index.get((network, target)) if target else None
        if i is None or i >= s.takeovers.state.size or s.mission_t0 is None:
            return
        what = takeover(msg)
        if what is not None and s.takeovers.take(i, now):
            self._taken(i, addr, what)

    def _taken(self, i: int, addr: Addr, what: str) -> None:
        text = f"taken over by an operator at {addr[0]}:{addr[1]} ({what}): held off"
        self.journal.vehicle_event(i, text, gcs.WARNING, "taken_over")
