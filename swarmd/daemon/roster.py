"""The fleet as swarmd hears it: discovery by heartbeat, then the newest state of each vehicle,
kept in arrays indexed by fleet index so a tick reads the whole fleet at once.

Inbound messages go through a dispatch table (`Roster.handle`), the hot frames too (HEARTBEAT,
ATTITUDE, GLOBAL_POSITION_INT, ADSB_VEHICLE from the fleet vehicles at an address, `owner`,
which the link decodes without pymavlink into light messages: link.py). Only a
vehicle's own link changes what swarmd believes about it: a vehicle's address is learned from
an authentic frame (one whose signature verifies with signing on; the vehicle's own HEARTBEAT
without), and everything its autopilot's system id sends from another address is discarded
(`wrong_address`): a spoofed heartbeat neither latches termination nor changes a mode, and
unsigned traffic (ADSB_VEHICLE, accepted unsigned as PX4 does) counts only from the known
address, and not at all from a vehicle once it has been heard signing it (with signing on,
sim_autopilot and PX4 sign every frame they send: an unsigned one is a forged source address,
`unsigned`). The address moves only when an authentic frame comes from elsewhere after the known
one has been silent for `rebind_after` (the vehicle has left the network there anyway, as a
vehicle that rebooted onto a new port has), and the move is reported (`on_moved`).

What is done with odd input:
- from a system id that is not in the fleet (another ground station, a vehicle that appeared
  after discovery, a component other than the autopilot): not used, counted (`unknown_system`,
  `other_component`); a vehicle's heartbeat still makes it a candidate for the next mission's
  fleet (`assign`), unless it is terminated or silent (`unfit`);
- a position or attitude whose time_boot_ms is not newer than the last one used from that
  vehicle: discarded as out of order or duplicated (`out_of_order`), unless it is more than
  REBOOT_JUMP older, which is a reboot: used, and the vehicle's clock restarts there;
- non-finite or out-of-range values: discarded (`bad_values`);
- stale data is kept but flagged: the guidance leaves out a vehicle whose heartbeat or position
  is older than its timeout (see `Roster.fresh`), and takes it back once fresh again;
- a message type swarmd does not use: counted per type, logged once by the caller.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from swarmd import mavlink as mav
from swarmd.core.geometry import BoolArray, FloatArray
from swarmd.daemon import protocol
from swarmd.daemon.contacts import Contacts
from swarmd.geodesy import Geodesy, from_e7, heading_of_yaw

Addr = tuple[str, int]
Key = tuple[int, int]  # (MAVLink network, system id): a system id is unique per network only
AckHook = Callable[[int, int, int], None]  # (fleet index, command, result)
MoveHook = Callable[[Key, Addr, Addr], None]  # (vehicle, old address, new address)
RefusedHook = Callable[[Key, Addr, Addr], None]  # (vehicle, its address, the one refused)
TextHook = Callable[[int, int, str], None]  # (fleet index, severity, text)

REBOOT_JUMP_MS = 10_000
# Mission seconds a vehicle's heartbeat may be missing while its telemetry flows: two 1 Hz
# heartbeats lost in a row (a lossy link's everyday luck) are not a lost vehicle; MAVLink's
# heartbeat service counts a system gone on RF links after four or five.
HEARTBEAT_LOSS = 3.5
IGNORED = frozenset(  # streamed by a PX4 vehicle, not needed by the guidance
    {
        "SYS_STATUS",
        "GPS_RAW_INT",
        "LOCAL_POSITION_NED",
        "VFR_HUD",
        "HOME_POSITION",
        "BATTERY_STATUS",
        "PARAM_VALUE",
        "TIMESYNC",
        "AUTOPILOT_VERSION",
        "MESSAGE_INTERVAL",
        "PING",
        "SYSTEM_TIME",
    }
)


@dataclass(slots=True)
class Counts:
    """Input that was not used, by reason."""

    unknown_system: int = 0
    other_component: int = 0
    out_of_order: int = 0
    bad_values: int = 0
    wrong_address: int = 0  # a vehicle's system id heard from an address not its own
    unsigned: int = 0  # unsigned traffic from a vehicle that signs its own
    unused_types: Counter[str] = field(default_factory=Counter)


@dataclass(slots=True)
class Candidate:
    """A vehicle heard during discovery."""

    addr: Addr
    first: float
    last: float  # its newest heartbeat
    heard: float = -math.inf  # its newest authentic frame from `addr`
    terminated: bool = False  # a heartbeat of its said flight termination: for good


class Roster:
    """Discovered vehicles and their newest telemetry (arrays of length N once assigned)."""

    def __init__(
        self,
        geodesy: Geodesy,
        contacts: Contacts,
        own_sysid: int = 255,
        own_compid: int = 191,
        *,
        signing: bool = False,
        rebind_after: float = 1.5,
    ) -> None:
        self.own_sysid = own_sysid  # swarmd's system and component ids, that acks are
        self.own_compid = own_compid  # addressed to
        self.signing = signing  # the link checks signatures: only signed frames are authentic
        self.rebind_after = rebind_after  # silence at the known address before it may move
        self.geodesy = geodesy
        self.contacts = contacts
        self.candidates: dict[Key, Candidate] = {}
        self.keys: list[Key] = []
        self.index: dict[Key, int] = {}
        self.counts = Counts()
        self.on_ack: AckHook | None = None
        self.on_text: TextHook | None = None
        self.on_moved: MoveHook | None = None
        self.on_refused: RefusedHook | None = None  # once per vehicle: see _from_own
        self.on_time: Callable[[int], None] | None = None  # a used position's or attitude's ms
        self._refused: set[Key] = set()
        self._owners: dict[tuple[int, Addr], dict[int, int]] = {}  # see owner()
        self._alloc(0)

    def _alloc(self, n: int) -> None:
        self.addr: list[Addr] = [("", 0)] * n
        # Every array below is per fleet index: _STATE names them, for assign() to carry over.
        self.heartbeat_t = np.full(n, -math.inf)
        self.heard_t = np.full(n, -math.inf)  # any frame of its autopilot's, from its address
        self.custom_mode = np.zeros(n, dtype=np.int64)
        self.armed = np.zeros(n, dtype=bool)
        self.terminated = np.zeros(n, dtype=bool)
        self.signs_traffic = np.zeros(n, dtype=bool)  # heard sending ADSB_VEHICLE signed
        self.landed = np.full(n, -1, dtype=np.int64)  # MAV_LANDED_STATE, -1 unknown
        self.lat = np.zeros(n)
        self.lon = np.zeros(n)
        self.amsl = np.zeros(n)
        self.rel_alt = np.zeros(n)  # m above home
        self.vel = np.zeros((n, 2))  # world east, north m/s, with the position
        self.position_t = np.full(n, -math.inf)
        self.position_ms = np.full(n, -1, dtype=np.int64)
        self.yaw = np.zeros(n)
        self.attitude_t = np.full(n, -math.inf)
        self.attitude_ms = np.full(n, -1, dtype=np.int64)

    # Discovery ---------------------------------------------------------------------------

    def unfit(self, now: float, link_timeout: float) -> dict[Key, str]:
        """The vehicles heard that cannot fly a mission now, and why: terminated, or no
        heartbeat within `link_timeout`."""
        out: dict[Key, str] = {}
        for k, c in sorted(self.candidates.items()):
            if c.terminated:
                out[k] = "terminated"
            elif now - c.last > link_timeout:
                out[k] = f"not heard for {now - c.last:.1f} s"
        return out

    def assign(self, count: int, exclude: Collection[Key] = ()) -> list[Key]:
        """Close discovery: the first `count` vehicles by (network, system id), of those not
        in `exclude` (see `unfit`), become fleet indices 0..n-1 (sim_autopilot's layout, so
        index i is the mission's UAV i). Returns the keys of vehicles heard but left out (more
        than the mission's fleet).

        Called again for a later mission, it picks from every vehicle heard so far (heartbeats
        keep being heard after discovery), and a vehicle already in the fleet keeps what is
        known of it: its newest telemetry stays valid across the change."""
        before = {k: (i, self.addr[i]) for k, i in self.index.items()}
        old = {name: getattr(self, name) for name in _STATE}
        ordered = sorted(k for k in self.candidates if k not in exclude)
        self.keys = ordered[:count]
        self.index = {k: i for i, k in enumerate(self.keys)}
        self._alloc(len(self.keys))
        kept_new, kept_old = [], []
        for i, k in enumerate(self.keys):
            if k in before:
                j, self.addr[i] = before[k]
                kept_new.append(i)
                kept_old.append(j)
            else:
                self.addr[i] = self.candidates[k].addr
                self.heartbeat_t[i] = self.candidates[k].last
                self.heard_t[i] = self.candidates[k].heard
        for name, values in old.items():
            getattr(self, name)[kept_new] = values[kept_old]
        self._reown()
        return ordered[count:]

    def _reown(self) -> None:
        """Rebuild the address -> fleet vehicles table of `owner` (several vehicles at one
        address, as behind a router or a radio's bridge: all of them)."""
        owners: dict[tuple[int, Addr], dict[int, int]] = {}
        for i, ((network, sysid), addr) in enumerate(zip(self.keys, self.addr, strict=True)):
            owners.setdefault((network, addr), {})[sysid] = i
        self._owners = owners

    def owner(self, network: int, addr: Addr) -> Mapping[int, int] | None:
        """{system id: fleet index} of the fleet vehicles whose known address `addr` is on
        `network` (one, at a vehicle's own address), or None: what the link's hot path
        (link.py) may take from that address. Not to be changed by the caller."""
        return self._owners.get((network, addr))

    def places(self) -> list[tuple[int, Addr]]:
        """Every distinct (network, address) vehicles are heard from (see `addresses`), in
        order: where a message to no one in particular (a HEARTBEAT) goes, once each, so that
        the vehicles behind a router's address hear it once, not once per vehicle there."""
        return list(dict.fromkeys((network, addr) for (network, _), addr in self.addresses()))

    @property
    def size(self) -> int:
        return len(self.keys)

    def label(self, index: int) -> str:
        """How a vehicle is named in messages: 'sysid 4' (and its network when not 0)."""
        return label_of(self.keys[index])

    # Inbound -----------------------------------------------------------------------------

    def handle(self, network: int, addr: Addr, msg: mav.Message, now: float) -> None:
        """Fold one parsed message from `addr` on `network` into the roster."""
        kind = msg.get_type()
        key = (network, msg.get_srcSystem())
        if msg.get_srcComponent() == protocol.AUTOPILOT and not self._from_own(key, addr, msg, now):
            self.counts.wrong_address += 1
            return
        if not self.keys:  # discovering
            return
        i = self.index.get(key)
        if i is None:
            self.counts.unknown_system += 1
            return
        if msg.get_srcComponent() != protocol.AUTOPILOT:
            self.counts.other_component += 1
            return
        self.heard_t[i] = now  # its autopilot, from its own address: the link is up
        handler = _HANDLERS.get(kind)
        if handler is None:
            self.counts.unused_types[kind] += 1
            return
        handler(self, i, msg, now)

    def _from_own(self, key: Key, addr: Addr, msg: mav.Message, now: float) -> bool:
        """Whether an autopilot's message comes from its vehicle's own address, learning the
        address from the first authentic heartbeat (discovery never ends: see assign()) and
        moving it on an authentic frame from elsewhere once the known one has gone silent."""
        beat = msg.get_type() == "HEARTBEAT" and _is_vehicle(msg)
        authentic = mav.signed(msg) if self.signing else beat
        c = self.candidates.get(key)
        if c is None:
            if beat and authentic:
                dead = mav.integer(msg, "system_status") == protocol.FLIGHT_TERMINATION
                self.candidates[key] = Candidate(addr, now, now, now, dead)
            return True  # a system id not heard of: no one's belief to protect
        if addr != c.addr:
            if not authentic or now - c.heard <= self.rebind_after:
                if key not in self._refused and self.on_refused is not None:
                    self._refused.add(key)  # the first is told, the rest counted
                    self.on_refused(key, c.addr, addr)
                return False
            old, c.addr = c.addr, addr
            self._refused.discard(key)  # a spoofer of the new address is told again
            i = self.index.get(key)
            if i is not None:
                self.addr[i] = addr
                self._reown()
            if self.on_moved is not None:
                self.on_moved(key, old, addr)
        if authentic:
            c.heard = now
            if beat:
                c.last = now
                c.terminated |= mav.integer(msg, "system_status") == protocol.FLIGHT_TERMINATION
        return True

    def _heartbeat(self, i: int, msg: mav.Message, now: float) -> None:
        if not _is_vehicle(msg):
            self.counts.other_component += 1
            return
        self.heartbeat_t[i] = now
        self.custom_mode[i] = mav.integer(msg, "custom_mode")
        self.armed[i] = bool(mav.integer(msg, "base_mode") & protocol.ARMED_FLAG)
        if mav.integer(msg, "system_status") == protocol.FLIGHT_TERMINATION:
            self.terminated[i] = True  # for good: a terminated vehicle never flies again

    def _newer(self, last: np.ndarray, i: int, ms: int) -> bool:
        prev = int(last[i])
        if prev >= 0 and ms <= prev and prev - ms <= REBOOT_JUMP_MS:
            self.counts.out_of_order += 1
            return False
        last[i] = ms
        if self.on_time is not None:  # lockstep: the world's time, as this vehicle says it
            self.on_time(ms)
        return True

    def _position(self, i: int, msg: mav.Message, now: float) -> None:
        lat, lon = from_e7(mav.integer(msg, "lat")), from_e7(mav.integer(msg, "lon"))
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or (lat, lon) == (0.0, 0.0):
            self.counts.bad_values += 1  # (0, 0) is what a vehicle without a fix sends
            return
        if not self._newer(self.position_ms, i, mav.integer(msg, "time_boot_ms")):
            return
        self.lat[i], self.lon[i] = lat, lon
        self.amsl[i] = mav.integer(msg, "alt") * 1e-3
        self.rel_alt[i] = mav.integer(msg, "relative_alt") * 1e-3
        self.vel[i] = (mav.integer(msg, "vy") * 0.01, mav.integer(msg, "vx") * 0.01)  # NED cm/s
        self.position_t[i] = now

    def _attitude(self, i: int, msg: mav.Message, now: float) -> None:
        yaw = mav.flt(msg, "yaw")
        if not math.isfinite(yaw):
            self.counts.bad_values += 1
            return
        if self._newer(self.attitude_ms, i, mav.integer(msg, "time_boot_ms")):
            self.yaw[i] = yaw
            self.attitude_t[i] = now

    def _extended(self, i: int, msg: mav.Message, now: float) -> None:
        del now
        self.landed[i] = mav.integer(msg, "landed_state")

    def _ack(self, i: int, msg: mav.Message, now: float) -> None:
        """An ack addressed to another station on a shared link is not swarmd's answer: nor
        one to another component of its system id (QGroundControl is 255/190 where swarmd is
        255/191, and an operator's DO_SET_MODE must not pass for swarmd's)."""
        del now
        if mav.integer(msg, "target_system") not in (0, self.own_sysid):
            return
        if mav.integer(msg, "target_component") not in (0, self.own_compid):
            return
        if self.on_ack is not None:
            self.on_ack(i, mav.integer(msg, "command"), mav.integer(msg, "result"))

    def _text(self, i: int, msg: mav.Message, now: float) -> None:
        del now
        if self.on_text is not None:
            self.on_text(i, mav.integer(msg, "severity"), mav.text(msg, "text"))

    def _adsb(self, i: int, msg: mav.Message, now: float) -> None:
        if self.signing:
            if mav.signed(msg):
                self.signs_traffic[i] = True
            elif self.signs_traffic[i]:
                self.counts.unsigned += 1
                return
        self.contacts.report(
            mav.integer(msg, "ICAO_address"),
            mav.integer(msg, "flags"),
            mav.integer(msg, "lat"),
            mav.integer(msg, "lon"),
            mav.integer(msg, "heading"),
            mav.integer(msg, "hor_velocity"),
            now - mav.integer(msg, "tslc"),
            vehicle=i,
        )

    def _ignore(self, i: int, msg: mav.Message, now: float) -> None:
        del i, msg, now

    # Reading the fleet -------------------------------------------------------------------

    def fresh(self, now: float, link_timeout: float, pose_timeout: float) -> BoolArray:
        """Vehicles linked (see `linked`) whose pose is recent enough to fly in the network."""
        return (
            self.linked(now, link_timeout)
            & (now - self.position_t <= pose_timeout)
            & (now - self.attitude_t <= pose_timeout)
        )

    def addresses(self) -> list[tuple[Key, Addr]]:
        """Where each vehicle is heard from: the fleet's, or every candidate's before it is
        assigned."""
        if self.keys:
            return list(zip(self.keys, self.addr, strict=True))
        return [(k, c.addr) for k, c in self.candidates.items()]

    def address_of(self, network: int, sysid: int) -> Addr | None:
        """Where a vehicle is heard from, in the fleet or only a candidate; None if never."""
        i = self.index.get((network, sysid))
        if i is not None:
            return self.addr[i]
        c = self.candidates.get((network, sysid))
        return None if c is None else c.addr

    def linked(self, now: float, link_timeout: float) -> BoolArray:
        """Vehicles heard within `link_timeout` (any frame of their autopilot's, from their own
        address: the 20 Hz telemetry, not only the 1 Hz heartbeat, one of which a lossy link
        drops now and then) whose heartbeat is no older than HEARTBEAT_LOSS (or the timeout,
        if longer): an autopilot that stops its heartbeat while its telemetry flows is faulted
        (MAVLink's heartbeat service)."""
        beat = max(link_timeout, HEARTBEAT_LOSS)
        out: BoolArray = (now - self.heard_t <= link_timeout) & (now - self.heartbeat_t <= beat)
        return out

    def has_pose(self) -> BoolArray:
        known: BoolArray = np.isfinite(self.position_t) & np.isfinite(self.attitude_t)
        return known

    def poses(self) -> FloatArray:
        """(N, 3) world x, y, heading from the newest position and attitude of each vehicle
        (zeros for one never heard)."""
        out = np.zeros((self.size, 3))
        known = self.has_pose()
        if known.any():
            out[known, :2] = self.geodesy.world(self.lat[known], self.lon[known])
            out[known, 2] = heading_of_yaw(self.yaw[known])
        return out


_STATE = (
    "heartbeat_t",
    "heard_t",
    "custom_mode",
    "armed",
    "terminated",
    "signs_traffic",
    "landed",
    "lat",
    "lon",
    "amsl",
    "rel_alt",
    "vel",
    "position_t",
    "position_ms",
    "yaw",
    "attitude_t",
    "attitude_ms",
)


def label_of(key: Key) -> str:
    """How a vehicle, in the fleet or not, is named in messages: 'sysid 4' (and its network
    when not 0)."""
    network, sysid = key
    return f"sysid {sysid}" if network == 0 else f"sysid {sysid} (network {network})"


def _is_vehicle(msg: mav.Message) -> bool:
    """A HEARTBEAT from a flight controller: the autopilot component, not a GCS."""
    return (
        msg.get_srcComponent() == protocol.AUTOPILOT
        and mav.integer(msg, "type") != protocol.GCS_TYPE
        and mav.integer(msg, "autopilot") != protocol.NO_AUTOPILOT
    )


_Handler = Callable[[Roster, int, mav.Message, float], None]
_HANDLERS: Mapping[str, _Handler] = MappingProxyType(
    {
        "HEARTBEAT": Roster._heartbeat,
        "GLOBAL_POSITION_INT": Roster._position,
        "ATTITUDE": Roster._attitude,
        "EXTENDED_SYS_STATE": Roster._extended,
        "COMMAND_ACK": Roster._ack,
        "STATUSTEXT": Roster._text,
        "ADSB_VEHICLE": Roster._adsb,
        **dict.fromkeys(IGNORED, Roster._ignore),
    }
)
