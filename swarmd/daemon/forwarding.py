"""What of the fleet's traffic reaches the ground stations: which vehicles are shown (all, some
by network and system id, or none but swarmd's own component) and a rate cap per vehicle and
message type (per aircraft for ADSB_VEHICLE), decided frame by frame with the time handed in
(no clock, no socket: the link and the dispatch only ask). Forwarding all of 1,000 vehicles
(40,000 frames a second) is more than QGroundControl takes: its maintainers gave 7 vehicles as
its most (mavlink/qgroundcontrol#7225), users saw it crash at 13 (#6657) and parameters go
missing while telemetry floods the link (#10060, #6882). So by default a fleet of at most
SHOWN_BY_DEFAULT is forwarded whole, as a router does, and a larger one shows its first
SHOWN_BY_DEFAULT vehicles, thinned to DEFAULT_RATE_HZ per message type.

What a ground station needs to connect, read parameters and get its acks always passes the cap:
heartbeats, STATUSTEXT, COMMAND_ACK, PARAM_*, MISSION_*, the connect sequence's answers, any
frame addressed to a system, and the message a station asked a vehicle for (REQUEST_MESSAGE).
A vehicle that is not shown is not routed to either (dispatch.py): a station may command only
what it was shown."""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarmd import mavlink as mav

MAX_SYSID = 254  # a vehicle's system id: 1..254 (255 is the ground stations', swarmd's)
SWARMD_SYSID = 255
SHOWN_BY_DEFAULT = 7  # QGroundControl's own stated most (#7225); below the 13 that crashed it
DEFAULT_RATE_HZ = 5.0  # PX4's GLOBAL_POSITION_INT rate on a GCS link: positions stay whole
REPLY_WINDOW_S = 5.0  # wall seconds a REQUEST_MESSAGE keeps its answer's way open
ASKED_LIMIT = 4 * MAX_SYSID  # requests awaiting an answer, at most (a station's are few)

# Never thinned: a station connects (heartbeat), is told (STATUSTEXT), gets its acks, its
# parameters, missions and the connect sequence's answers (tests/integration/qgc.py; the
# dialect swarmd speaks has no PROTOCOL_VERSION nor COMPONENT_METADATA: asked for, they pass as
# answers).
ALWAYS = frozenset(
    mav.msg_id(name)
    for name in (
        "HEARTBEAT", "STATUSTEXT", "COMMAND_ACK", "COMMAND_LONG", "COMMAND_INT",
        "PARAM_VALUE", "PARAM_EXT_VALUE", "PARAM_EXT_ACK", "PARAM_SET", "PARAM_REQUEST_READ",
        "PARAM_REQUEST_LIST", "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT",
        "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_REQUEST_LIST", "MISSION_ACK",
        "MISSION_CURRENT", "MISSION_ITEM_REACHED", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT",
        "AUTOPILOT_VERSION", "AVAILABLE_MODES", "CURRENT_MODE", "HOME_POSITION",
        "FILE_TRANSFER_PROTOCOL", "LOG_ENTRY", "LOG_DATA",
    )
)  # fmt: skip


# Types whose frames of one vehicle describe several things, each its own stream under the cap:
# a vehicle reporting three predators and the target as ADSB_VEHICLE would otherwise pass
# the same first one every time.
INSTANCE_FIELDS = {mav.msg_id("ADSB_VEHICLE"): "ICAO_address", mav.msg_id("COLLISION"): "id"}
DUE_LIMIT = 1 << 16  # streams kept (a vehicle may name any ICAO address): stale ones go


def _number(text: str, what: str, item: str, low: int, high: int) -> int:
    if not text.isdigit() or not low <= int(text) <= high:
        raise ValueError(f"{item!r}: {what} {text!r} is not an integer in {low}..{high}")
    return int(text)


def _ids(text: str, item: str) -> range:
    """'7' or '3-5' -> the system ids."""
    first, dash, last = text.partition("-")
    low = _number(first, "system id", item, 1, MAX_SYSID)
    high = _number(last, "system id", item, 1, MAX_SYSID) if dash else low
    if high < low:
        raise ValueError(f"{item!r}: the range {low}-{high} is empty (write {high}-{low})")
    return range(low, high + 1)


@dataclass(frozen=True, slots=True)
class Vehicles:
    """Which vehicles the ground stations are shown: every one, or the system ids named on
    every network (`sysids`) and on one network (`pairs`, (network, sysid))."""

    every: bool = False
    sysids: frozenset[int] = frozenset()
    pairs: frozenset[tuple[int, int]] = frozenset()

    def __contains__(self, key: tuple[int, int]) -> bool:
        return self.every or key[1] in self.sysids or key in self.pairs

    @classmethod
    def parse(cls, text: str) -> Vehicles:
        """'all', 'none', or a comma list of SYSIDS (on every network) and NETWORK:SYSIDS,
        SYSIDS being one id or a range: '1-10,0:17,1:3-5'. A ValueError names the bad item."""
        words = text.strip().lower()
        if words == "all":
            return ALL
        if words == "none":
            return NONE
        sysids: set[int] = set()
        pairs: set[tuple[int, int]] = set()
        for raw in text.split(","):
            item = raw.strip()
            if not item:
                raise ValueError(f"{text!r}: an empty item (two commas, or one at an end)")
            network, colon, ids = item.rpartition(":")
            if not colon:
                sysids.update(_ids(item, item))
                continue
            k = _number(network, "network", item, 0, MAX_SYSID)
            pairs.update((k, i) for i in _ids(ids, item))
        return cls(False, frozenset(sysids), frozenset(pairs))

    @classmethod
    def first(cls, count: int, ids_per_network: int) -> Vehicles:
        """The fleet's first `count` vehicles (fleet index i flies on network
        i // ids_per_network with system id i % ids_per_network + 1)."""
        return cls(
            pairs=frozenset((i // ids_per_network, i % ids_per_network + 1) for i in range(count))
        )

    def describe(self) -> str:
        """The list as --gcs-vehicles takes it, runs of ids as ranges: parse(describe()) is
        the same selection."""
        if self.every:
            return "all"
        named = _runs(self.sysids, "")
        for k in sorted({k for k, _ in self.pairs}):
            named += _runs({i for n, i in self.pairs if n == k}, f"{k}:")
        return ",".join(named) or "none"


def _runs(ids: set[int] | frozenset[int], prefix: str) -> list[str]:
    """{1, 2, 3, 7} -> ['1-3', '7'], each item prefixed."""
    out: list[str] = []
    run: list[int] = []
    for i in sorted(ids):
        if run and i != run[-1] + 1:
            out.append(prefix + (f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0])))
            run = []
        run.append(i)
    if run:
        out.append(prefix + (f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0])))
    return out


ALL = Vehicles(every=True)
NONE = Vehicles()
NO_CAP = math.inf


def defaults(fleet: int, ids_per_network: int) -> tuple[Vehicles, float]:
    """What a fleet of `fleet` shows by default and at what rate: all of a small one, whole;
    the first SHOWN_BY_DEFAULT of a larger one at DEFAULT_RATE_HZ (see the module's text)."""
    if fleet <= SHOWN_BY_DEFAULT:
        return ALL, NO_CAP
    return Vehicles.first(SHOWN_BY_DEFAULT, ids_per_network), DEFAULT_RATE_HZ


def parse_rate(text: str) -> float:
    """'off' (no cap) or a rate in Hz > 0 and finite."""
    if text.strip().lower() == "off":
        return NO_CAP
    try:
        hz = float(text)
    except ValueError:
        hz = math.nan
    if not (math.isfinite(hz) and hz > 0):
        raise ValueError(f"{text!r} is not a rate in Hz > 0 (or 'off')")
    return hz


class Forwarding:
    """Whether a vehicle's frame goes to the ground stations now. State: per vehicle and
    message type when the next frame is due (at most `rate` a second, one frame of credit),
    and the answers stations asked for (REQUEST_MESSAGE), each good once within
    REPLY_WINDOW_S. Frames of hidden vehicles and frames thinned are counted."""

    def __init__(self, vehicles: Vehicles = ALL, rate: float = NO_CAP) -> None:
        if not rate > 0:  # inf is no cap; nan fails too
            raise ValueError(f"The 'rate' of a Forwarding must be > 0 Hz. Got {rate!r} instead.")
        self.vehicles = vehicles
        self.rate = rate
        self.period = 0.0 if rate == NO_CAP else 1.0 / rate
        self.everything = vehicles.every and rate == NO_CAP  # today's router: ask nothing
        self._shown: dict[int, frozenset[int]] = {}  # network -> the system ids shown
        # (network, sysid, msgid, instance) -> when the stream's next frame may pass
        self._due: dict[tuple[int, int, int, int], float] = {}
        self._asked: dict[tuple[int, int, int], float] = {}  # (network, sysid, msgid) -> until
        self.hidden = 0  # frames of vehicles not shown
        self.thinned = 0  # frames over the rate cap

    def describe(self) -> str:
        """What the stations are shown, in a line."""
        cap = "whole" if self.rate == NO_CAP else f"at most {self.rate:g} Hz per type"
        return f"vehicles {self.vehicles.describe()}, {cap}"

    def shown(self, network: int, sysid: int) -> bool:
        """Whether the stations see `sysid` of `network` (swarmd's own 255 always)."""
        ids = self._shown.get(network)
        if ids is None:  # once per network: asked for every frame
            named = {i for i in range(1, MAX_SYSID + 1) if (network, i) in self.vehicles}
            ids = self._shown[network] = frozenset({*named, SWARMD_SYSID})
        return sysid in ids

    def asked(self, network: int, sysid: int, msgid: int, t: float) -> None:
        """A station asked `sysid` (0: every vehicle of `network`) for message `msgid`."""
        if len(self._asked) >= ASKED_LIMIT:  # a flood of requests is bounded: old ones go
            self._asked = {k: u for k, u in self._asked.items() if u >= t}
            if len(self._asked) >= ASKED_LIMIT:
                return  # its answer is thinned like any other frame
        self._asked[network, sysid, msgid] = t + REPLY_WINDOW_S

    def admit(
        self, network: int, sysid: int, msgid: int, addressed: bool, t: float, instance: int = 0
    ) -> bool:
        """Whether a frame of type `msgid` from `sysid` of `network` goes to the stations at
        wall time `t`; `addressed`: it names a target system (a reply, a conversation);
        `instance`: what it describes, for the INSTANCE_FIELDS types (its own stream)."""
        if not self.shown(network, sysid):
            self.hidden += 1
            return False
        if self.period == 0.0 or msgid in ALWAYS or addressed:
            return True
        if self._asked and self._answer(network, sysid, msgid, t):
            return True
        key = (network, sysid, msgid, instance)
        due = self._due.get(key)
        if due is not None and t < due:
            self.thinned += 1
            return False
        if due is None and len(self._due) >= DUE_LIMIT:
            self._due = {k: d for k, d in self._due.items() if d >= t - self.period}
            if len(self._due) >= DUE_LIMIT:
                self._due.clear()  # a flood of streams: start over rather than grow
        start = t if due is None else max(due, t - self.period)  # one frame of credit
        self._due[key] = start + self.period
        return True

    def _answer(self, network: int, sysid: int, msgid: int, t: float) -> bool:
        """Whether this frame answers a request, which it then uses up."""
        until = self._asked.pop((network, sysid, msgid), None)
        if until is not None and t <= until:
            return True
        until = self._asked.get((network, 0, msgid))  # a broadcast: each vehicle answers
        return until is not None and t <= until
