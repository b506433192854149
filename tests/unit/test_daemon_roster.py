"""The daemon's Roster: discovery by autopilot HEARTBEAT, fleet order, what odd input is counted
and dropped, flight termination, and the world poses it reads off WGS-84 telemetry (checked
against sim_autopilot's frames, an independent implementation). Every message goes through the
wire format, so its source system and component are the ones a real frame carries."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_autopilot import telemetry
from sim_autopilot.frames import Origin, Pose
from sim_autopilot.state import initial
from swarmd import mavlink as mav
from swarmd.daemon.contacts import Contacts
from swarmd.daemon.roster import HEARTBEAT_LOSS, REBOOT_JUMP_MS, Roster
from swarmd.geodesy import Geodesy, wrap

ORIGIN = Origin(47.397742, 8.545594, 488.0)
GEO = Geodesy(ORIGIN.lat, ORIGIN.lon, ORIGIN.alt)
ADDR = ("127.0.0.1", 14580)
QUAD, PX4 = 2, 12  # MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4
ACTIVE = mav.const("MAV_STATE_ACTIVE")
_RX = mav.Codec(255, 190)  # the daemon end: parses only
_TX: dict[tuple[int, int], mav.Codec] = {}


def wire(msg: mav.Message, sysid: int, compid: int = 1) -> mav.Message:
    """`msg` framed by system `sysid`, component `compid`, and parsed back: as it arrives."""
    codec = _TX.setdefault((sysid, compid), mav.Codec(sysid, compid))
    parsed = _RX.parse(codec.encode(msg))
    assert parsed.errors == 0
    (out,) = parsed.messages
    return out


def heartbeat(
    type_: int = QUAD,
    autopilot: int = PX4,
    status: int = ACTIVE,
    custom_mode: int = 0,
    base_mode: int = 0,
) -> mav.Message:
    return mav.build(
        "HEARTBEAT",
        type=type_,
        autopilot=autopilot,
        base_mode=base_mode,
        custom_mode=custom_mode,
        system_status=status,
        mavlink_version=3,
    )


def position(ms: int, lat_e7: int = 473977420, lon_e7: int = 85455940) -> mav.Message:
    return mav.build(
        "GLOBAL_POSITION_INT",
        time_boot_ms=ms,
        lat=lat_e7,
        lon=lon_e7,
        alt=500_000,
        relative_alt=12_000,
        vx=0,
        vy=0,
        vz=0,
        hdg=0,
    )


def attitude(ms: int, yaw: float = 0.5) -> mav.Message:
    return mav.build(
        "ATTITUDE",
        time_boot_ms=ms,
        roll=0.0,
        pitch=0.0,
        yaw=yaw,
        rollspeed=0.0,
        pitchspeed=0.0,
        yawspeed=0.0,
    )


def new_roster() -> Roster:
    return Roster(GEO, Contacts(2, np.zeros(2), GEO))


def fleet(*sysids: int, now: float = 0.0) -> Roster:
    """A roster that heard PX4 heartbeats from `sysids` (network 0) and assigned them all."""
    r = new_roster()
    for s in sysids:
        r.handle(0, ADDR, wire(heartbeat(), s), now)
    assert r.assign(len(sysids)) == []
    return r


ARRAYS = ("heartbeat_t", "custom_mode", "armed", "terminated", "landed", "lat", "lon", "amsl",
          "rel_alt", "position_t", "position_ms", "yaw", "attitude_t", "attitude_ms")  # fmt: skip


def snapshot(r: Roster) -> dict[str, object]:
    out: dict[str, object] = {name: np.copy(getattr(r, name)) for name in ARRAYS}
    out["addr"] = list(r.addr)
    out["keys"] = list(r.keys)
    out["candidates"] = dict(r.candidates)
    return out


def assert_same(a: dict[str, object], b: dict[str, object]) -> None:
    assert a.keys() == b.keys()
    for name, value in a.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, np.asarray(b[name])), name
        else:
            assert value == b[name], name


# Discovery --------------------------------------------------------------------------------


def test_discovery_hears_a_px4_autopilot_heartbeat() -> None:
    r = new_roster()
    r.handle(0, ADDR, wire(heartbeat(), 7), 1.0)
    r.handle(0, ADDR, wire(heartbeat(), 7), 2.5)
    assert list(r.candidates) == [(0, 7)]
    c = r.candidates[(0, 7)]
    assert (c.first, c.last) == (1.0, 2.5)
    assert c.addr == ADDR


def test_a_vehicle_moves_only_after_silence_at_its_address_and_the_move_is_told() -> None:
    """Without signing, a vehicle's heartbeat from another address is refused while its own
    is live (a spoofer's), and taken once the old one has been silent for rebind_after (a
    vehicle that rebooted onto a new port); the move goes to on_moved."""
    r = new_roster()
    moves: list[object] = []
    r.on_moved = lambda key, old, new: moves.append((key, old, new))
    other = ("127.0.0.1", 14581)
    r.handle(0, ADDR, wire(heartbeat(), 7), 1.0)
    r.handle(0, other, wire(heartbeat(), 7), 1.0 + r.rebind_after)
    assert r.candidates[(0, 7)].addr == ADDR
    assert r.counts.wrong_address == 1
    assert moves == []
    r.handle(0, other, wire(heartbeat(), 7), 1.1 + r.rebind_after)
    assert r.candidates[(0, 7)].addr == other
    assert moves == [((0, 7), ADDR, other)]


@pytest.mark.parametrize(
    ("msg", "compid"),
    [
        (heartbeat(), 190),  # a companion computer on the vehicle's system id
        (heartbeat(), 100),  # a camera
        (heartbeat(type_=mav.const("MAV_TYPE_GCS")), 1),  # a ground station
        (heartbeat(autopilot=mav.const("MAV_AUTOPILOT_INVALID")), 1),  # not a flight controller
        (position(1000), 1),  # telemetry is not a heartbeat
        (attitude(1000), 1),
    ],
    ids=["companion", "camera", "gcs", "no-autopilot", "position", "attitude"],
)
def test_discovery_ignores_everything_but_autopilot_heartbeats(
    msg: mav.Message, compid: int
) -> None:
    r = new_roster()
    r.handle(0, ADDR, wire(msg, 5, compid), 1.0)
    assert r.candidates == {}
    assert r.assign(4) == []
    assert r.size == 0


def test_assign_orders_by_network_then_sysid_and_returns_the_extras() -> None:
    r = new_roster()
    heard = [(1, 2), (0, 9), (0, 3), (1, 1), (0, 200)]
    for t, (network, sysid) in enumerate(heard):
        r.handle(network, ("10.0.0.1", 14500 + t), wire(heartbeat(), sysid), float(t))
    extras = r.assign(3)
    assert r.keys == [(0, 3), (0, 9), (0, 200)]
    assert extras == [(1, 1), (1, 2)]
    assert r.size == 3
    assert r.index == {(0, 3): 0, (0, 9): 1, (0, 200): 2}
    assert r.addr == [("10.0.0.1", 14502), ("10.0.0.1", 14501), ("10.0.0.1", 14504)]
    assert list(r.heartbeat_t) == [2.0, 1.0, 4.0]  # when each was last heard
    assert r.label(0) == "sysid 3"


@settings(max_examples=60, deadline=None)
@given(
    st.sets(st.tuples(st.integers(0, 3), st.integers(1, 254)), min_size=1, max_size=12),
    st.integers(0, 14),
    st.randoms(use_true_random=False),
)
def test_assign_keeps_the_first_count_by_key_whatever_the_order_heard(
    keys: set[tuple[int, int]], count: int, rnd: random.Random
) -> None:
    order = sorted(keys)
    heard = list(order)
    rnd.shuffle(heard)
    r = new_roster()
    for network, sysid in heard:
        r.handle(network, ADDR, wire(heartbeat(), sysid), 0.0)
    extras = r.assign(count)
    assert r.keys == order[:count]
    assert extras == order[count:]
    assert r.size == min(count, len(order))
    assert all(r.index[k] == i for i, k in enumerate(r.keys))


def test_the_next_fleet_is_chosen_from_the_vehicles_that_can_fly() -> None:
    terminated = mav.const("MAV_STATE_FLIGHT_TERMINATION")
    r = fleet(1, 2, 3)  # in the fleet (1, 2) or not (4, 5): each is judged alike
    r.handle(0, ADDR, wire(heartbeat(status=terminated), 1), 5.0)
    r.handle(0, ADDR, wire(heartbeat(), 1), 9.0)  # a later heartbeat does not undo it
    r.handle(0, ADDR, wire(heartbeat(status=terminated), 4), 9.0)  # heard, never in the fleet
    for sysid in (3, 5):
        r.handle(0, ADDR, wire(heartbeat(), sysid), 9.5)
    # sysid 2 last heard at 0.0: silent for 10 s
    spoof = wire(heartbeat(status=terminated), 3)
    r.handle(0, ("127.0.0.1", 9), spoof, 9.6)  # not sysid 3's address: no belief changes
    unfit = r.unfit(10.0, 1.5)
    assert unfit == {(0, 1): "terminated", (0, 2): "not heard for 10.0 s", (0, 4): "terminated"}
    assert r.assign(4, unfit) == []
    assert r.keys == [(0, 3), (0, 5)]
    assert r.assign(1, unfit) == [(0, 5)]


def test_a_later_assign_keeps_what_is_known_of_the_vehicles_it_keeps() -> None:
    r = fleet(2, 5)
    for sysid, ms in ((2, 1_000), (5, 2_000)):
        r.handle(0, ADDR, wire(heartbeat(custom_mode=393216, base_mode=128), sysid), 1.0)
        r.handle(0, ADDR, wire(position(ms), sysid), 1.0)
        r.handle(0, ADDR, wire(attitude(ms), sysid), 1.0)
    r.handle(0, ("127.0.0.1", 9), wire(heartbeat(), 1), 3.0)  # heard after discovery
    kept = {name: getattr(r, name)[1] for name in ARRAYS}  # sysid 5
    assert r.assign(3) == []
    assert r.keys == [(0, 1), (0, 2), (0, 5)]
    assert r.addr[0] == ("127.0.0.1", 9)
    assert r.heartbeat_t[0] == 3.0
    assert not r.has_pose()[0]  # nothing but a heartbeat heard from it yet
    assert {name: getattr(r, name)[2] for name in ARRAYS} == kept
    assert r.armed[1]
    assert r.position_ms[1] == 1_000
    assert r.assign(1) == [(0, 2), (0, 5)]  # a smaller mission: the first by key
    assert r.keys == [(0, 1)]
    assert r.index == {(0, 1): 0}


# After assignment: input that is not used ------------------------------------------------


def _noise() -> list[mav.Message]:
    return [
        heartbeat(custom_mode=393216, base_mode=128),
        position(9_000, 473980000, 85460000),
        attitude(9_000, 1.0),
        mav.build("COMMAND_ACK", command=400, result=0),
        mav.build("EXTENDED_SYS_STATE", vtol_state=0, landed_state=2),
    ]


def _heard_once(r: Roster) -> None:
    r.handle(0, ADDR, wire(position(1_000), 1), 1.0)
    r.handle(0, ADDR, wire(attitude(1_000), 1), 1.0)


def test_messages_from_unknown_systems_are_counted_and_change_nothing() -> None:
    r = fleet(1, 2)
    _heard_once(r)
    acks: list[tuple[int, int, int]] = []
    r.on_ack = lambda i, c, res: acks.append((i, c, res))
    before = snapshot(r)
    noise = _noise()
    for msg in noise:  # system 3 appeared after discovery; 255 is another ground station
        r.handle(0, ("127.0.0.1", 9), wire(msg, 3), 5.0)
        r.handle(0, ("127.0.0.1", 9), wire(msg, 255, 190), 5.0)
        r.handle(1, ("127.0.0.1", 9), wire(msg, 1), 5.0)  # sysid 1 of another network
    assert r.counts.unknown_system == 3 * len(noise)
    assert r.counts.other_component == 0
    assert acks == []
    after = snapshot(r)
    candidates = after.pop("candidates")
    assert isinstance(candidates, dict)
    # Only the vehicles' heartbeats are remembered, as candidates for a later mission.
    assert candidates.keys() - {(0, 1), (0, 2)} == {(0, 3), (1, 1)}
    del before["candidates"]
    assert_same(before, after)


def test_messages_from_other_components_are_counted_and_change_nothing() -> None:
    r = fleet(1, 2)
    _heard_once(r)
    acks: list[tuple[int, int, int]] = []
    r.on_ack = lambda i, c, res: acks.append((i, c, res))
    before = snapshot(r)
    noise = _noise()
    for msg in noise:  # a companion computer and a camera on fleet vehicle 1
        r.handle(0, ("127.0.0.1", 9), wire(msg, 1, 191), 5.0)
        r.handle(0, ("127.0.0.1", 9), wire(msg, 1, 100), 5.0)
    assert r.counts.other_component == 2 * len(noise)
    assert r.counts.unknown_system == 0
    assert acks == []
    assert_same(before, snapshot(r))


def test_a_non_vehicle_heartbeat_on_the_autopilot_id_changes_no_state() -> None:
    r = fleet(1)
    before = snapshot(r)
    gcs = heartbeat(type_=mav.const("MAV_TYPE_GCS"), custom_mode=393216, base_mode=128)
    r.handle(0, ADDR, wire(gcs, 1), 5.0)
    assert r.counts.other_component == 1
    after = snapshot(r)
    assert_same(before, after)


def test_unused_message_types_are_counted_per_type() -> None:
    r = fleet(1)
    hud = mav.build("VFR_HUD", airspeed=0, groundspeed=0, heading=0, throttle=0, alt=0, climb=0)
    for _ in range(2):
        r.handle(0, ADDR, wire(mav.build("RADIO_STATUS", rssi=1, remrssi=1, txbuf=1, noise=1,
                                         remnoise=1, rxerrors=0, fixed=0), 1), 1.0)  # fmt: skip
    r.handle(0, ADDR, wire(hud, 1), 1.0)  # streamed by PX4, ignored without a count
    assert r.counts.unused_types == {"RADIO_STATUS": 2}


# Heartbeats -------------------------------------------------------------------------------


def test_heartbeat_sets_mode_armed_and_link_time() -> None:
    r = fleet(1)
    r.handle(0, ADDR, wire(heartbeat(custom_mode=393216, base_mode=128 | 1), 1), 3.0)
    assert (r.custom_mode[0], bool(r.armed[0]), r.heartbeat_t[0]) == (393216, True, 3.0)
    r.handle(0, ADDR, wire(heartbeat(custom_mode=196608, base_mode=1), 1), 4.0)
    assert (r.custom_mode[0], bool(r.armed[0]), r.heartbeat_t[0]) == (196608, False, 4.0)


def test_flight_termination_is_sticky() -> None:
    r = fleet(1, 2)
    terminated = mav.const("MAV_STATE_FLIGHT_TERMINATION")
    r.handle(0, ADDR, wire(heartbeat(), 2), 1.0)
    assert not r.terminated.any()
    r.handle(0, ADDR, wire(heartbeat(status=terminated), 2), 2.0)
    assert list(r.terminated) == [False, True]
    for t, status in enumerate([ACTIVE, mav.const("MAV_STATE_STANDBY"), ACTIVE]):
        r.handle(0, ADDR, wire(heartbeat(status=status, base_mode=128), 2), 3.0 + t)
    assert list(r.terminated) == [False, True]  # a terminated vehicle never flies again
    assert r.heartbeat_t[1] == 5.0  # still linked: it is heard, just never used again


def test_a_spoofed_termination_or_mode_from_another_address_changes_nothing() -> None:
    """Only a vehicle's own link: a heartbeat of its system id from elsewhere, while its own
    address is live, neither latches termination nor changes its mode, armed flag or link."""
    r = fleet(1, 2)
    r.handle(0, ADDR, wire(heartbeat(custom_mode=393216, base_mode=128), 2), 1.0)
    before = snapshot(r)
    terminated = mav.const("MAV_STATE_FLIGHT_TERMINATION")
    spoofer = ("10.6.6.6", 14550)
    r.handle(0, spoofer, wire(heartbeat(status=terminated), 2), 1.5)
    r.handle(0, spoofer, wire(heartbeat(custom_mode=196608), 2), 1.6)
    r.handle(0, spoofer, wire(attitude(5000, yaw=2.0), 2), 1.7)
    assert_same(snapshot(r), before)
    assert r.counts.wrong_address == 3


KEY = mav.signing_key("roster")


def signed_wire(msg: mav.Message, sysid: int, key: bytes | None = KEY) -> mav.Message:
    """`msg` from system `sysid` (component 1), signed with `key` (None: unsigned), parsed
    by a signing daemon end: unsigned frames come through only if PX4 takes them unsigned."""
    rx = _SIGNED_RX
    parsed = rx.parse(mav.Codec(sysid, 1, key=key, now=_SIGNED_NOW[0]).encode(msg))
    _SIGNED_NOW[0] += 1.0  # each sender a newer timestamp than the last
    (out,) = parsed.messages
    return out


_SIGNED_RX = mav.Codec(255, 190, key=KEY)
_SIGNED_NOW = [2.0e9]


def adsb(lat_e7: int = 473977420) -> mav.Message:
    return mav.build(
        "ADSB_VEHICLE", ICAO_address=0xFB0000, lat=lat_e7, lon=85455940, altitude_type=1,
        altitude=500_000, heading=0, hor_velocity=0, ver_velocity=0, callsign="TARGET",
        emitter_type=14, tslc=0, flags=1 | 2 | 4 | 8 | 16, squawk=0,
    )  # fmt: skip


def test_with_signing_only_a_signed_frame_moves_a_vehicle() -> None:
    """With signing on, unsigned traffic (ADSB_VEHICLE passes unsigned) with a fleet system id
    from another address is discarded, however long the vehicle has been silent; a signed
    frame from there moves it once its address has been silent for rebind_after."""
    r = Roster(GEO, Contacts(2, np.zeros(2), GEO), signing=True)
    r.handle(0, ADDR, signed_wire(heartbeat(), 1), 0.0)
    r.assign(1)
    other = ("10.6.6.6", 14550)
    unsigned = signed_wire(adsb(), 1, key=None)
    assert not mav.signed(unsigned)
    for t in (0.5, 10.0):
        r.handle(0, other, unsigned, t)
    assert r.addr == [ADDR]
    assert r.counts.wrong_address == 2
    assert r.contacts.reports == 0
    r.handle(0, ADDR, unsigned, 10.1)  # unsigned traffic counts from the known address
    assert r.contacts.reports == 1
    r.handle(0, other, signed_wire(heartbeat(), 1), 10.2)
    assert r.addr == [other]


def test_with_signing_an_unsigned_heartbeat_discovers_nothing() -> None:
    r = Roster(GEO, Contacts(2, np.zeros(2), GEO), signing=True)
    r.handle(0, ADDR, wire(heartbeat(), 3), 0.0)  # parsed by a codec without a key
    assert r.candidates == {}


# Position and attitude order --------------------------------------------------------------


def _timed(kind: str, ms: int, marker: int) -> mav.Message:
    """A position or attitude at `ms` whose value tells which message it was."""
    if kind == "position":
        return position(ms, 473977420 + marker, 85455940)
    return attitude(ms, 0.01 * marker)


def _marker(r: Roster, kind: str) -> int:
    if kind == "position":
        return round(float(r.lat[0]) * 1e7) - 473977420
    return round(float(r.yaw[0]) / 0.01)


def _ms(r: Roster, kind: str) -> int:
    return int(r.position_ms[0] if kind == "position" else r.attitude_ms[0])


@pytest.mark.parametrize("kind", ["position", "attitude"])
def test_stale_or_duplicated_telemetry_is_out_of_order(kind: str) -> None:
    r = fleet(1)
    r.handle(0, ADDR, wire(_timed(kind, 20_000, 1), 1), 1.0)
    assert (_marker(r, kind), _ms(r, kind)) == (1, 20_000)
    for i, ms in enumerate([20_000, 19_999, 15_000, 20_000 - REBOOT_JUMP_MS]):
        r.handle(0, ADDR, wire(_timed(kind, ms, 10 + i), 1), 2.0)
    assert r.counts.out_of_order == 4
    assert (_marker(r, kind), _ms(r, kind)) == (1, 20_000)
    t = r.position_t[0] if kind == "position" else r.attitude_t[0]
    assert t == 1.0  # the time it was last used, not last heard
    r.handle(0, ADDR, wire(_timed(kind, 20_001, 2), 1), 3.0)
    assert (_marker(r, kind), _ms(r, kind)) == (2, 20_001)
    assert r.counts.out_of_order == 4


@pytest.mark.parametrize("kind", ["position", "attitude"])
def test_a_jump_back_beyond_reboot_jump_is_a_reboot(kind: str) -> None:
    r = fleet(1)
    r.handle(0, ADDR, wire(_timed(kind, 600_000, 1), 1), 1.0)
    reboot_ms = 600_000 - REBOOT_JUMP_MS - 1
    r.handle(0, ADDR, wire(_timed(kind, reboot_ms, 2), 1), 2.0)
    assert (_marker(r, kind), _ms(r, kind)) == (2, reboot_ms)
    r.handle(0, ADDR, wire(_timed(kind, 150, 3), 1), 3.0)  # a fresh boot: far back again
    assert (_marker(r, kind), _ms(r, kind)) == (3, 150)
    r.handle(0, ADDR, wire(_timed(kind, 100, 4), 1), 4.0)  # the clock restarted at 150
    assert (_marker(r, kind), _ms(r, kind)) == (3, 150)
    assert r.counts.out_of_order == 1


def test_position_and_attitude_keep_their_own_order() -> None:
    r = fleet(1)
    r.handle(0, ADDR, wire(position(5_000), 1), 1.0)
    r.handle(0, ADDR, wire(attitude(4_000), 1), 1.0)  # older than the position: still new
    assert (r.position_ms[0], r.attitude_ms[0]) == (5_000, 4_000)
    assert r.counts.out_of_order == 0


def test_each_vehicle_keeps_its_own_order() -> None:
    r = fleet(1, 2)
    r.handle(0, ADDR, wire(position(5_000), 1), 1.0)
    r.handle(0, ADDR, wire(position(1_000), 2), 1.0)
    assert list(r.position_ms) == [5_000, 1_000]
    assert r.counts.out_of_order == 0


# Bad values -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("lat_e7", "lon_e7"),
    [(0, 0), (900_000_001, 85455940), (-900_000_001, 85455940), (473977420, 1_800_000_001),
     (473977420, -1_800_000_001), (2_000_000_000, 2_000_000_000)],
    ids=["no-fix", "north-of-pole", "south-of-pole", "east-of-180", "west-of-180", "far-out"],
)  # fmt: skip
def test_positions_without_a_fix_or_out_of_range_are_bad_values(lat_e7: int, lon_e7: int) -> None:
    r = fleet(1)
    r.handle(0, ADDR, wire(position(1_000), 1), 1.0)
    before = snapshot(r)
    r.handle(0, ADDR, wire(position(2_000, lat_e7, lon_e7), 1), 2.0)
    assert r.counts.bad_values == 1
    assert_same(before, snapshot(r))
    # A bad message does not use up its time_boot_ms: a good one of the same instant is taken.
    r.handle(0, ADDR, wire(position(2_000, 473980000, 85460000), 1), 3.0)
    assert (r.position_ms[0], r.position_t[0]) == (2_000, 3.0)
    assert r.counts.out_of_order == 0


def test_extreme_but_valid_coordinates_are_used() -> None:
    r = fleet(1)
    r.handle(0, ADDR, wire(position(1_000, 900_000_000, -1_800_000_000), 1), 1.0)
    assert r.counts.bad_values == 0
    assert (r.lat[0], r.lon[0]) == pytest.approx((90.0, -180.0))


@pytest.mark.parametrize("yaw", [math.nan, math.inf, -math.inf])
def test_non_finite_yaw_is_a_bad_value(yaw: float) -> None:
    r = fleet(1)
    r.handle(0, ADDR, wire(attitude(1_000, 0.25), 1), 1.0)
    before = snapshot(r)
    r.handle(0, ADDR, wire(attitude(2_000, yaw), 1), 2.0)
    assert r.counts.bad_values == 1
    assert_same(before, snapshot(r))
    assert r.yaw[0] == pytest.approx(0.25)


# Poses ------------------------------------------------------------------------------------

poses_st = st.lists(
    st.builds(
        Pose,
        st.floats(-4000.0, 4000.0),
        st.floats(-4000.0, 4000.0),
        st.floats(-math.pi, math.pi),
        st.floats(0.5, 150.0),
    ),
    min_size=1,
    max_size=5,
)


@settings(max_examples=60, deadline=None)
@given(poses_st)
def test_poses_are_the_world_poses_sim_autopilot_reported(poses: list[Pose]) -> None:
    """World x east, y north and heading ccw from east, back from the WGS-84 position and NED
    yaw that sim_autopilot's telemetry builders put on the wire."""
    sysids = [10 + i for i in range(len(poses))]
    r = fleet(*sysids)
    for sysid, pose in zip(sysids, poses, strict=True):
        state = initial(sysid, ORIGIN, pose, 0.0)
        r.handle(0, ADDR, wire(telemetry.global_position_int(state, pose, 2.0), sysid), 2.0)
        r.handle(0, ADDR, wire(telemetry.attitude(state, pose, 2.0), sysid), 2.0)
    out = r.poses()
    assert out.shape == (len(poses), 3)
    assert r.has_pose().all()
    for (x, y, heading), pose in zip(out, poses, strict=True):
        assert math.hypot(x - pose.x, y - pose.y) <= 0.02
        assert abs(wrap(heading - pose.heading)) <= 1e-6
        assert -math.pi < heading <= math.pi


def test_the_velocity_comes_with_the_position_in_the_world_frame() -> None:
    """GLOBAL_POSITION_INT's vx (north) and vy (east), cm/s, as world (east, north) m/s: where a
    vehicle out of the network is reckoned to be (swarmd.daemon.tick.reckoned)."""
    r = fleet(1)
    msg = position(1_000)
    msg.vx, msg.vy = 150, -50
    r.handle(0, ADDR, wire(msg, 1), 1.0)
    np.testing.assert_allclose(r.vel[0], [-0.5, 1.5])


def test_poses_are_zero_for_a_vehicle_not_fully_heard() -> None:
    r = fleet(1, 2, 3)
    pose = Pose(120.0, -80.0, 1.0, 20.0)
    state = initial(1, ORIGIN, pose, 0.0)
    r.handle(0, ADDR, wire(telemetry.global_position_int(state, pose, 1.0), 1), 1.0)
    r.handle(0, ADDR, wire(telemetry.attitude(state, pose, 1.0), 1), 1.0)
    r.handle(0, ADDR, wire(telemetry.global_position_int(state, pose, 1.0), 2), 1.0)  # no yaw
    assert list(r.has_pose()) == [True, False, False]
    out = r.poses()
    assert out[0] == pytest.approx([120.0, -80.0, 1.0], abs=0.02)
    assert np.array_equal(out[1:], np.zeros((2, 3)))


# Freshness --------------------------------------------------------------------------------


def _feed(r: Roster, sysid: int, hb: float, pos: float, att: float, ms: int) -> None:
    r.handle(0, ADDR, wire(heartbeat(), sysid), hb)
    r.handle(0, ADDR, wire(position(ms), sysid), pos)
    r.handle(0, ADDR, wire(attitude(ms), sysid), att)


def test_fresh_needs_a_recent_heartbeat_position_and_attitude() -> None:
    r = fleet(1, 2, 3, 4, now=10.0)
    assert not r.fresh(10.0, 3.0, 1.0).any()  # linked, but no pose yet
    assert r.linked(10.0, 3.0).all()
    _feed(r, 1, hb=20.0, pos=20.0, att=20.0, ms=1_000)  # all recent
    _feed(r, 2, hb=16.0, pos=20.0, att=20.0, ms=1_000)  # heartbeat 4 s old
    _feed(r, 3, hb=20.0, pos=18.5, att=20.0, ms=1_000)  # position 1.5 s old
    _feed(r, 4, hb=20.0, pos=20.0, att=18.5, ms=1_000)  # attitude 1.5 s old
    assert list(r.fresh(20.0, 3.0, 1.0)) == [True, False, False, False]
    assert list(r.linked(20.0, 3.0)) == [True, False, True, True]
    # Longer timeouts take them all; a timeout exactly equal to the age still counts.
    assert r.fresh(20.0, 4.0, 1.5).all()
    # Stale vehicles come back once heard again.
    _feed(r, 2, hb=20.5, pos=20.5, att=20.5, ms=2_000)
    _feed(r, 3, hb=20.5, pos=20.5, att=20.5, ms=2_000)
    assert list(r.fresh(21.0, 3.0, 1.0)) == [True, True, True, False]


def test_fresh_goes_stale_with_time_alone() -> None:
    r = fleet(1, now=0.0)
    _feed(r, 1, hb=4.0, pos=4.0, att=4.0, ms=1_000)
    assert r.fresh(5.0, 3.0, 1.0)[0]
    assert not r.fresh(5.5, 3.0, 1.0)[0]  # pose older than 1 s
    assert r.fresh(5.5, 3.0, 2.0)[0]
    assert not r.fresh(7.5, 3.0, 10.0)[0]  # no heartbeat for 3.5 s
    assert not r.linked(7.5, 3.0)[0]
    # A stale out-of-order pose does not refresh it.
    r.handle(0, ADDR, wire(heartbeat(), 1), 7.5)
    r.handle(0, ADDR, wire(position(1_000), 1), 7.5)
    r.handle(0, ADDR, wire(attitude(900), 1), 7.5)
    assert not r.fresh(7.5, 3.0, 1.0)[0]


@pytest.mark.parametrize(
    ("target", "component", "taken"),
    [(0, 0, True), (255, 0, True), (255, 191, True), (200, 0, False), (255, 190, False)],
    ids=["broadcast", "swarmd-any", "swarmd", "another-station", "qgc-on-255"],
)
def test_an_ack_is_taken_only_if_addressed_to_swarmd(
    target: int, component: int, taken: bool
) -> None:
    r = fleet(1)
    acks: list[tuple[int, int, int]] = []
    r.on_ack = lambda i, c, res: acks.append((i, c, res))
    ack = mav.build(
        "COMMAND_ACK", command=400, result=0, target_system=target, target_component=component
    )
    r.handle(0, ADDR, wire(ack, 1), 1.0)
    assert acks == ([(0, 400, 0)] if taken else [])


def test_with_signing_a_vehicle_that_signs_its_traffic_is_not_spoofed_unsigned() -> None:
    """Once a vehicle's ADSB_VEHICLE came signed (sim_autopilot and PX4 with signing on sign
    every frame), an unsigned one with its system id, even from its own address (a forged
    source address), is not its own and is discarded."""
    r = Roster(GEO, Contacts(2, np.zeros(2), GEO), signing=True)
    r.handle(0, ADDR, signed_wire(heartbeat(), 1), 0.0)
    r.assign(1)
    r.handle(0, ADDR, signed_wire(adsb(), 1, key=None), 0.1)  # unsigned: counted until ...
    r.handle(0, ADDR, signed_wire(adsb(), 1), 0.2)  # ... it is heard signing
    r.handle(0, ADDR, signed_wire(adsb(), 1, key=None), 0.3)
    assert r.contacts.reports == 2
    assert r.counts.unsigned == 1


def test_a_refused_address_is_told_once_per_vehicle() -> None:
    """A spoofer is visible: the first frame of a vehicle's id from an address not its own
    goes to on_refused (the daemon logs it), later ones are only counted."""
    r = fleet(1, 2)
    told: list[object] = []
    r.on_refused = lambda key, known, addr: told.append((key, known, addr))
    spoofer = ("10.6.6.6", 14550)
    for t in range(3):
        r.handle(0, spoofer, wire(heartbeat(), 2), 0.1 * t)
        r.handle(0, ("10.6.6.7", 1), wire(heartbeat(), 2), 0.1 * t)
    assert told == [((0, 2), ADDR, spoofer)]
    assert r.counts.wrong_address == 6


def test_one_lost_heartbeat_does_not_take_a_vehicle_out_while_its_telemetry_flows() -> None:
    """Under 20 % loss most of the network's leaves were one lost 1 Hz heartbeat (a 2 s gap
    against the 1.5 s link timeout) while positions flowed at 20 Hz. The link is any frame from
    the vehicle within the link timeout; the heartbeat may miss two in a row (HEARTBEAT_LOSS)."""
    r = fleet(1, now=0.0)
    _feed(r, 1, hb=10.0, pos=10.0, att=10.0, ms=1_000)
    for k, t in enumerate((10.5, 11.0, 11.5, 12.0, 12.5)):  # the 11 s and 12 s beats lost
        r.handle(0, ADDR, wire(position(2_000 + 100 * k), 1), t)
        r.handle(0, ADDR, wire(attitude(2_000 + 100 * k), 1), t)
    assert r.fresh(12.6, 1.5, 1.0)[0]
    assert r.linked(12.6, 1.5)[0]
    assert HEARTBEAT_LOSS >= 3.0
    # Telemetry flowing but no heartbeat past HEARTBEAT_LOSS: a faulted autopilot, out.
    late = 10.0 + HEARTBEAT_LOSS + 0.1
    r.handle(0, ADDR, wire(position(9_000), 1), late)
    r.handle(0, ADDR, wire(attitude(9_000), 1), late)
    assert not r.fresh(late, 1.5, 1.0)[0]
    assert not r.linked(late, 1.5)[0]
    # Nothing at all for the link timeout: out, whatever the heartbeat's age.
    _feed(r, 1, hb=20.0, pos=20.0, att=20.0, ms=10_000)
    assert not r.linked(21.6, 1.5)[0]


def test_an_address_is_owned_by_every_fleet_vehicle_there_and_each_heard_there_once() -> None:
    """Behind a router's address (several vehicles, `fleet` puts them at ADDR) the owner is
    their table, at a vehicle's own address it alone; one that moves takes its entry along.
    `places` is each address once, for what goes to no one in particular."""
    r = fleet(1, 2, 3, now=1.0)
    assert r.owner(0, ADDR) == {1: 0, 2: 1, 3: 2}
    assert r.places() == [(0, ADDR)]
    own = ("127.0.0.1", 14583)
    r.handle(0, own, wire(heartbeat(), 3), 1.0 + 2 * r.rebind_after)  # 3 rebooted onto a port
    assert r.addr[2] == own
    assert r.owner(0, ADDR) == {1: 0, 2: 1}
    assert r.owner(0, own) == {3: 2}
    assert r.owner(1, own) is None  # the same address on another network: no one's
    assert r.places() == [(0, ADDR), (0, own)]
