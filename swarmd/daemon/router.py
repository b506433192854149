"""Ground-station endpoints, as a MAVLink router keeps them: the configured ones (`--gcs`, network
k on the port + k, since a system id is unique within one network only) and, only when allowed
(`--learn-gcs`), the ones learned from a GCS heartbeat arriving at swarmd's own port
(QGroundControl given a UDP link to swarmd). The fleet's traffic goes to all of them; their
messages go to the vehicles they address. A ground station commands the fleet, so learning is
off by default (issue 11: without signing, one heartbeat made anyone a trusted station), at
most `limit` are learned per network (3,000 fake ones had swarmd forward 103,000 datagrams a
second) and one silent for `timeout` wall seconds is forgotten (QGroundControl beats at 1 Hz).
What of the fleet they are shown, both ways, the router's `forwarding` decides (forwarding.py)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from swarmd import mavlink as mav
from swarmd.cli.types import resolve
from swarmd.daemon import protocol
from swarmd.daemon.forwarding import Forwarding

Addr = tuple[str, int]

# Commands through which an operator takes a vehicle out of the swarm's hands.
TAKEOVER_COMMANDS = frozenset(
    mav.const(f"MAV_CMD_{name}")
    for name in (
        "DO_SET_MODE", "NAV_LAND", "NAV_RETURN_TO_LAUNCH", "NAV_LOITER_UNLIM", "NAV_TAKEOFF",
        "COMPONENT_ARM_DISARM", "DO_REPOSITION", "MISSION_START", "DO_PAUSE_CONTINUE",
    )
)  # fmt: skip


LEARNED_LIMIT = 4  # per network: QGroundControl, a MAVProxy, a logger and one spare
LEARNED_TIMEOUT = 10.0  # wall seconds: ten missed heartbeats


class Router:
    """Where ground stations are, per network."""

    def __init__(
        self,
        gcs: tuple[Addr, ...],
        networks: int,
        *,
        learn: bool = False,
        limit: int = LEARNED_LIMIT,
        timeout: float = LEARNED_TIMEOUT,
        wall: Callable[[], float] = time.monotonic,
        forwarding: Forwarding | None = None,
    ) -> None:
        if limit < 0:
            raise ValueError(f"The 'limit' of a Router must be >= 0. Got {limit!r} instead.")
        if not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"The 'timeout' of a Router must be > 0. Got {timeout!r} instead.")
        resolved = [(resolve(h, "--gcs"), p) for h, p in gcs]  # once: datagrams come from addresses
        self.configured = [{(h, p + k) for h, p in resolved} for k in range(networks)]
        self.allow_learning = learn
        self.limit = limit
        self.timeout = timeout
        self.wall = wall  # the time the forwarding decisions are made in
        self.forwarding = forwarding if forwarding is not None else Forwarding()
        self.learned: list[dict[Addr, float]] = [{} for _ in range(networks)]  # -> last heard
        # Read for every datagram from a vehicle: kept, rebuilt only when the stations change.
        self._endpoints = [sorted(c) for c in self.configured]
        self.frames_to_gcs = 0
        self.frames_to_vehicles = 0
        self.unroutable = 0  # GCS frames for a system id the fleet does not have
        self.unshown = 0  # GCS frames for a vehicle the stations are not shown (not routed)
        self.refused = 0  # GCS heartbeats not learned: learning off, or the bound reached

    def is_gcs(self, network: int, addr: Addr) -> bool:
        return addr in self.configured[network] or addr in self.learned[network]

    def learn(self, network: int, addr: Addr) -> bool:
        """Take `addr` as a ground station of `network`, if learning is allowed and there is
        room (silent stations expired first); whether it was."""
        self.expire()
        learned = self.learned[network]
        if not self.allow_learning or len(learned) >= self.limit:
            self.refused += 1
            return False
        learned[addr] = self.wall()
        self._rebuild(network)
        return True

    def heard(self, network: int, addr: Addr) -> None:
        """A learned station spoke: it is not silent."""
        if addr in self.learned[network]:
            self.learned[network][addr] = self.wall()

    def expire(self) -> list[tuple[int, Addr]]:
        """Forget the learned stations silent for the timeout; which were forgotten."""
        now = self.wall()
        gone = [
            (k, a)
            for k, learned in enumerate(self.learned)
            for a, t in learned.items()
            if now - t > self.timeout
        ]
        for k, a in gone:
            del self.learned[k][a]
        for k in {k for k, _ in gone}:
            self._rebuild(k)
        return gone

    def _rebuild(self, network: int) -> None:
        self._endpoints[network] = sorted(self.configured[network] | self.learned[network].keys())

    def endpoints(self, network: int) -> list[Addr]:
        return self._endpoints[network]


def target_of(msg: mav.Message) -> int:
    """The system a message is for; 0 for a broadcast or a message without a target."""
    return mav.integer(msg, "target_system") if mav.has(msg, "target_system") else 0


# What PX4 flies in OFFBOARD: the newest of these from any sender (it keeps no owner).
SETPOINT_MESSAGES = frozenset(
    {"SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET"}
)


def is_setpoint(msg: mav.Message) -> bool:
    """Whether `msg` is an offboard setpoint: from a ground station, its operator flies the
    vehicle (MAVSDK's offboard plugin streams these, then switches to OFFBOARD)."""
    return msg.get_type() in SETPOINT_MESSAGES


def takeover(msg: mav.Message) -> str | None:
    """What an operator's message does to a vehicle, if it takes it over: the command's name
    ('NAV_RETURN_TO_LAUNCH', 'set mode POSCTL', ...), or None. Switching to OFFBOARD hands the
    vehicle back to the swarm and is not a takeover."""
    kind = msg.get_type()
    if kind == "SET_MODE":
        mode = mav.integer(msg, "custom_mode")
        return None if mode == protocol.OFFBOARD else f"set mode {protocol.mode_name(mode)}"
    if kind not in ("COMMAND_LONG", "COMMAND_INT"):
        return None
    command = mav.integer(msg, "command")
    if command not in TAKEOVER_COMMANDS:
        return None
    if command == protocol.CMD_SET_MODE:
        p2, p3 = mav.flt(msg, "param2"), mav.flt(msg, "param3")
        if not mav.is_finite(p2, p3) or not (0 <= p2 < 256 and 0 <= p3 < 256):
            return "DO_SET_MODE"
        mode = protocol.px4_mode(int(p2), int(p3))
        return None if mode == protocol.OFFBOARD else f"set mode {protocol.mode_name(mode)}"
    return mav.enum_name("MAV_CMD", command).removeprefix("MAV_CMD_")
