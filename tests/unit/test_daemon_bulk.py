"""The link's hot path (a fleet vehicle's HEARTBEAT, ATTITUDE, GLOBAL_POSITION_INT and
ADSB_VEHICLE frames decoded without pymavlink into HotMessages, link.attach_hot) against the
full path (pymavlink): fed one datagram at a time as UdpTransport feeds them, random traffic
from the fleet's vehicles, strangers and spoofers (other addresses, other components, wrong
keys, unsigned, replays, out-of-order and implausible values, terminated and GCS heartbeats,
other message types) leaves the two rosters equal in every array, count, candidate and
contact report, and the two links in every count: with every vehicle at its own address (PX4
SITL's layout), and with several behind one router's address (ROUTED), its datagrams holding
frames of several systems (one not in the fleet, one known at another address) and types; and
datagrams as the wire may bring them (a bit flipped, a tail cut, junk, a MAVLink 1 frame)."""

from __future__ import annotations

import asyncio
import math
from dataclasses import asdict
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd import mavlink as mav
from swarmd.clock import Clock
from swarmd.daemon import protocol
from swarmd.daemon.contacts import ICAO_PREDATOR, ICAO_TARGET, Contacts
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.roster import _STATE, Roster
from swarmd.daemon.transport import Addr, MemoryTransport
from swarmd.geodesy import Geodesy
from swarmd.mavlink_bulk import HotMessage

GEO = Geodesy(47.397742, 8.545594, 488.0)
KEY = mav.signing_key("fleet")
NOW = 1.8e9
TERMINATED = protocol.FLIGHT_TERMINATION
VEHICLES = (1, 2, 3, 4)  # 1..3 the fleet, 4 heard but left out
OWN: dict[int, Addr] = {s: ("127.0.0.1", 14580 + s) for s in VEHICLES}
ROUTER: Addr = ("127.0.0.1", 14550)
ROUTED: dict[int, Addr] = {1: ROUTER, 2: ROUTER, 3: OWN[3], 4: ROUTER}  # 4 left out of the fleet
STRANGER: Addr = ("127.0.0.9", 5000)
ADDRS = [*OWN.values(), STRANGER]


def _hb(t: int, a: int, status: int, mode: int, base: int) -> mav.Message:
    return mav.build("HEARTBEAT", type=t, autopilot=a, base_mode=base, custom_mode=mode,
                     system_status=status, mavlink_version=3)  # fmt: skip


messages = st.one_of(
    st.builds(_hb, st.sampled_from([2, 2, 6]), st.sampled_from([12, 12, 8]),
              st.sampled_from([4, 4, TERMINATED]), st.integers(0, 2**32 - 1), st.integers(0, 255)),
    st.builds(
        lambda ms, lat, lon: mav.build("GLOBAL_POSITION_INT", time_boot_ms=ms, lat=lat, lon=lon,
                                       alt=500_000, relative_alt=12_000, vx=120, vy=-40, vz=3,
                                       hdg=0),
        st.sampled_from([0, 100, 200, 300, 20_000, 2**32 - 1]),
        st.sampled_from([473977420, 0, 910000000, -473977421]),
        st.sampled_from([85455940, 0, 1810000000]),
    ),
    st.builds(
        lambda ms, yaw: mav.build("ATTITUDE", time_boot_ms=ms, roll=0.0, pitch=0.0, yaw=yaw,
                                  rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0),
        st.sampled_from([0, 100, 200, 300, 20_000]),
        st.sampled_from([0.5, -1.0, math.nan, math.inf]),
    ),
    st.builds(
        lambda icao, lat, tslc: mav.build(
            "ADSB_VEHICLE", ICAO_address=icao, lat=lat, lon=85455940, altitude_type=0,
            altitude=500_000, heading=9000, hor_velocity=300, ver_velocity=0, callsign="P",
            emitter_type=0, tslc=tslc, flags=0x1F, squawk=0,
        ),
        st.sampled_from([ICAO_PREDATOR, ICAO_PREDATOR + 1, ICAO_TARGET, 0x123456]),
        st.sampled_from([473977420, 473987420, 0]),
        st.integers(0, 3),
    ),
    st.just(mav.build("STATUSTEXT", severity=4, text="hello")),
    st.just(mav.build("COMMAND_ACK", command=400, result=0, target_system=255,
                      target_component=191)),
)  # fmt: skip


def datagrams(most: int) -> st.SearchStrategy[Any]:
    """A datagram of 1..`most` frames of any of VEHICLES, sent from the first one's address
    (mostly), a stranger's or another vehicle's."""
    return st.tuples(
        st.lists(
            st.tuples(
                st.sampled_from(VEHICLES),
                st.sampled_from([1] * 15 + [190]),  # the autopilot, mostly; a camera now and then
                messages,
                st.sampled_from(["signed"] * 12 + ["unsigned", "wrong_key", "replay"]),
            ),
            min_size=1,
            max_size=most,
        ),
        st.sampled_from(["own"] * 14 + ["stranger", "other_vehicle"]),
        st.sampled_from(["whole"] * 12 + ["flipped", "cut", "junk", "v1"]),
    )


# A MAVLink 1 HEARTBEAT of system 1's autopilot (pymavlink's v1.0 dialect packed it).
V1_HEARTBEAT = bytes.fromhex("fe090001010000000000020c0004032c7e")


def _mangled(data: bytes, how: str) -> bytes:
    """A datagram as the wire may bring it: whole, a bit flipped in it, its tail cut, junk
    between frames, a MAVLink 1 frame after them."""
    if how == "flipped":
        at = len(data) // 3
        return data[:at] + bytes([data[at] ^ 0x10]) + data[at + 1 :]
    if how == "cut":
        return data[:-3]
    if how == "junk":
        return b"\x00\x13junk" + data
    if how == "v1":
        return data + V1_HEARTBEAT
    return data


def bursts(least: int = 1, most: int = 2) -> st.SearchStrategy[Any]:
    """Bursts of datagrams arriving at one instant, each burst `dt` after the last (a rebind
    needs 1.5 s of silence)."""
    burst = st.lists(datagrams(most), min_size=least, max_size=2 * least + 8)
    return st.lists(
        st.tuples(burst, st.sampled_from([0.05, 0.4, 2.0])), min_size=least, max_size=least + 8
    )


class _Senders:
    """Each (system, component)'s codecs: its own (signed), a stranger's key's, unsigned."""

    def __init__(self) -> None:
        self.codecs: dict[tuple[int, int, str], mav.Codec] = {}
        self.last: dict[tuple[int, int], bytes] = {}

    def frame(self, sysid: int, compid: int, msg: mav.Message, how: str) -> bytes:
        if how == "replay" and (sysid, compid) in self.last:
            return self.last[(sysid, compid)]
        key = {"signed": KEY, "wrong_key": mav.signing_key("forged")}.get(how)
        codec = self.codecs.setdefault(
            (sysid, compid, how), mav.Codec(sysid, compid, key=key, now=NOW)
        )
        out = codec.encode(msg)
        self.last[(sysid, compid)] = out
        return out


def _side(
    signing: bool, hot: bool, clock: Clock, taken: list[int]
) -> tuple[Roster, MavlinkLink, MemoryTransport]:
    """A roster behind a link, with the hot path (`hot`) or without; `taken[0]` counts the
    messages that came as HotMessages."""
    transport = MemoryTransport()
    contacts = Contacts(2, np.zeros(2), GEO, speed=40.0)
    roster = Roster(GEO, contacts, signing=signing)
    link = MavlinkLink(transport, 1, clock, key=KEY if signing else None)
    link.codecs = [mav.Codec(255, 191, key=KEY if signing else None, now=NOW)]
    link.decoders[0].codec = link.codecs[0]

    def handle(net: int, addr: Addr, msg: mav.Message) -> None:
        taken[0] += isinstance(msg, HotMessage)
        roster.handle(net, addr, msg, clock.now())

    link.attach(handle)
    if hot:
        link.attach_hot(roster.owner)
    asyncio.run(link.__aenter__())
    return roster, link, transport


def _state(roster: Roster, link: MavlinkLink) -> dict[str, Any]:
    out: dict[str, Any] = {n: getattr(roster, n).tolist() for n in _STATE}
    out["addr"] = list(roster.addr)
    out["counts"] = asdict(roster.counts)
    out["candidates"] = {k: asdict(c) for k, c in roster.candidates.items()}
    c = roster.contacts
    out["contacts"] = (
        c.reports, c.unknown, c.invalid, c.implausible,
        c.newest.lat.tolist(), c.newest.t.tolist(), c.own.lat.tolist(), c.own.t.tolist(),
    )  # fmt: skip
    out["link"] = asdict(link.counts)
    return out


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def _deliver(tx: MemoryTransport, datagrams: list[tuple[bytes, Addr]]) -> None:
    for data, addr in datagrams:  # one at a time, as UdpTransport hands them over
        tx.inject(0, addr, data)


def _fly(traffic: Any, signing: bool, own: dict[int, Addr] = OWN) -> int:
    """Both paths through `traffic`, the vehicles at addresses `own`; how many messages the
    hot path took without pymavlink (the full path: never one)."""
    t = [0.0]
    clock = Clock(wall=lambda: t[0])
    full_taken, taken = [0], [0]
    full, full_link, full_tx = _side(signing, False, clock, full_taken)
    hot, hot_link, hot_tx = _side(signing, True, clock, taken)
    senders = _Senders()
    beat = _hb(2, 12, 4, 0, 0)
    discovery = [(senders.frame(s, 1, beat, "signed"), own[s]) for s in VEHICLES]
    for tx in (full_tx, hot_tx):
        _deliver(tx, discovery)
    for roster in (full, hot):
        roster.assign(3)
    for burst, dt in traffic:
        t[0] += dt
        datagrams = []
        for frames, where, wire in burst:
            sysid = frames[0][0]
            data = b"".join(senders.frame(s, c, m, how) for s, c, m, how in frames)
            data = _mangled(data, wire)
            addr = {"own": own[sysid], "stranger": STRANGER}.get(where, own[sysid % 4 + 1])
            datagrams.append((data, addr))
        for tx in (full_tx, hot_tx):
            _deliver(tx, datagrams)
        a, b = _state(full, full_link), _state(hot, hot_link)
        assert _equal(a, b), {k: (a[k], b[k]) for k in a if not _equal(a[k], b[k])}
    assert full_taken[0] == 0
    return taken[0]


@settings(max_examples=150, deadline=None)
@given(bursts(), st.booleans())
def test_the_hot_path_leaves_the_roster_as_the_full_path_does(traffic: Any, signing: bool) -> None:
    _fly(traffic, signing)


@settings(max_examples=30, deadline=None)
@given(bursts(6), st.booleans())
def test_the_hot_path_leaves_the_roster_as_the_full_path_does_long(
    traffic: Any, signing: bool
) -> None:
    """Long traffic: a vehicle heard several times at one instant, its newest value winning."""
    _fly(traffic, signing)


@settings(max_examples=150, deadline=None)
@given(bursts(most=5), st.booleans())
def test_the_hot_path_leaves_the_roster_as_the_full_path_does_at_a_shared_address(
    traffic: Any, signing: bool
) -> None:
    _fly(traffic, signing, ROUTED)


@settings(max_examples=30, deadline=None)
@given(bursts(6, most=5), st.booleans())
def test_the_hot_path_leaves_the_roster_as_the_full_path_does_at_a_shared_address_long(
    traffic: Any, signing: bool
) -> None:
    _fly(traffic, signing, ROUTED)


def test_the_routers_datagrams_of_fleet_telemetry_take_the_hot_path() -> None:
    """Not vacuous either: the router's datagram of vehicles 1 and 2 skips pymavlink, and so
    do their frames beside a frame of 4 (not in the fleet), of 3 (at its own address), or
    of another type (a router packs whatever its vehicles send): those go to pymavlink, in
    order between the runs taken hot. A datagram with garbage goes to pymavlink whole."""
    pos = mav.build("GLOBAL_POSITION_INT", time_boot_ms=100, lat=473977420, lon=85455940,
                    alt=500_000, relative_alt=12_000, vx=0, vy=0, vz=0, hdg=0)  # fmt: skip
    text = mav.build("STATUSTEXT", severity=4, text="hello")
    fleet = [(1, 1, pos, "signed"), (2, 1, pos, "signed")]
    for signing in (True, False):
        assert _fly([([(fleet, "own", "whole")], 0.05)], signing, ROUTED) == 2
        for odd in [(4, 1, pos, "signed"), (3, 1, pos, "signed"), (1, 1, text, "signed")]:
            first = [[odd, *fleet]] if ROUTED[odd[0]] == ROUTER else []  # sent from the router
            for frames in [[*fleet, odd], [fleet[0], odd, fleet[1]], *first]:
                assert _fly([([(frames, "own", "whole")], 0.05)], signing, ROUTED) == 2


def test_the_fleets_own_telemetry_takes_the_hot_path() -> None:
    """Not a vacuous equality: the vehicles' own good frames skip pymavlink, a stranger's and
    a spoofer's do not."""
    pos = mav.build("GLOBAL_POSITION_INT", time_boot_ms=100, lat=473977420, lon=85455940,
                    alt=500_000, relative_alt=12_000, vx=0, vy=0, vz=0, hdg=0)  # fmt: skip
    traffic = [([([(s, 1, pos, "signed")], "own", "whole") for s in (1, 2, 3)], 0.05)]
    assert _fly(traffic, signing=True) == 3
    assert _fly(traffic, signing=False) == 3
    elsewhere = [
        ([([(1, 1, pos, "signed")], where, "whole")], 0.05)
        for where in ("stranger", "other_vehicle")
    ]
    assert _fly(elsewhere, signing=True) == 0
