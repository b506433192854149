"""Ground-station endpoints, as a MAVLink router keeps them: the configured ones (`--gcs`, network
k on the port + k, since a system id is unique within one network only) and the ones learned
from a GCS heartbeat arriving at swarmd's own port (QGroundControl given a UDP link to swarmd).
The fleet's traffic goes to all of them; their messages go to the vehicles they address."""

from __future__ import annotations

from swarmd import mavlink as mav
from swarmd.cli.types import resolve
from swarmd.daemon import protocol

Addr = tuple[str, int]

# Commands through which an operator takes a vehicle out of the swarm's hands.
TAKEOVER_COMMANDS = frozenset(
    mav.const(f"MAV_CMD_{name}")
    for name in (
        "DO_SET_MODE", "NAV_LAND", "NAV_RETURN_TO_LAUNCH", "NAV_LOITER_UNLIM", "NAV_TAKEOFF",
        "COMPONENT_ARM_DISARM", "DO_REPOSITION", "MISSION_START", "DO_PAUSE_CONTINUE",
    )
)  # fmt: skip


class Router:
    """Where ground stations are, per network."""

    def __init__(self, gcs: tuple[Addr, ...], networks: int) -> None:
        resolved = [(resolve(h, "--gcs"), p) for h, p in gcs]  # once: datagrams come from addresses
        self.configured = [{(h, p + k) for h, p in resolved} for k in range(networks)]
        self.learned: list[set[Addr]] = [set() for _ in range(networks)]
        # Read for every datagram from a vehicle: kept, rebuilt only when a station is learned.
        self._endpoints = [sorted(c) for c in self.configured]
        self.frames_to_gcs = 0
        self.frames_to_vehicles = 0
        self.unroutable = 0  # GCS frames for a system id the fleet does not have

    def is_gcs(self, network: int, addr: Addr) -> bool:
        return addr in self.configured[network] or addr in self.learned[network]

    def learn(self, network: int, addr: Addr) -> None:
        self.learned[network].add(addr)
        self._endpoints[network] = sorted(self.configured[network] | self.learned[network])

    def endpoints(self, network: int) -> list[Addr]:
        return self._endpoints[network]


def target_of(msg: mav.Message) -> int:
    """The system a message is for; 0 for a broadcast or a message without a target."""
    return mav.integer(msg, "target_system") if mav.has(msg, "target_system") else 0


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
