"""Fuzzing the inbound paths of swarmd and of the vehicle with valid frames carrying hostile
values (issue 11): NaN, infinities and the extremes of every field type, wrong targets, foreign
system ids and components, from the vehicles' own addresses, from strangers and from a ground
station (random bytes are tests/unit/test_vehicle_fuzz.py's).

swarmd's roster on an explicit clock: whatever arrives, only a vehicle's own address changes
what is believed of it, and what is believed stays in range. The whole inbound path of a
Daemon (link, dispatch, roster, contacts, router) on the in-memory transport: no frame makes a
handler raise, and none from a stranger moves a vehicle's address or latches its termination.
The vehicle (sim_autopilot): no order addressed to another system changes it, and no value
makes it keep a non-finite or out-of-bounds parameter or setpoint. A short run of each is part
of the default suite; `-m fuzz` runs each for minutes."""

from __future__ import annotations

import asyncio
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_autopilot.frames import Origin, Pose
from sim_autopilot.params import SPECS
from sim_autopilot.vehicle import handle, initial, tick
from swarmd import mavlink as mav
from swarmd.daemon import protocol
from swarmd.daemon.contacts import Contacts, speed_bound
from swarmd.daemon.daemon import Daemon
from swarmd.daemon.roster import Roster
from swarmd.daemon.settings import Settings
from swarmd.daemon.transport import Addr, MemoryTransport
from swarmd.geodesy import Geodesy
from tests.integration.small import small_mission

GEO = Geodesy(47.397742, 8.545594, 488.0)
SYSIDS = (1, 2, 3)
OWN: dict[int, Addr] = {s: ("10.0.0.1", 14600 + s) for s in SYSIDS}
STRANGER: Addr = ("10.6.6.6", 14550)
GCS: Addr = ("127.0.0.9", 14550)
SHORT = 60  # examples in the default run
LONG = 20_000  # under -m fuzz

FLOATS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 0.0, -0.0, 1e-45]),
    st.floats(width=32, allow_nan=True, allow_infinity=True),
)


def ints(bits: int, signed: bool = False) -> st.SearchStrategy[int]:
    lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    return st.one_of(st.sampled_from([lo, hi, 0, 1, -1 if signed else 2]), st.integers(lo, hi))


U8, U16, U32 = ints(8), ints(16), ints(32)
I16, I32 = ints(16, True), ints(32, True)
ICAO = st.one_of(st.sampled_from([0xFA0000, 0xFA0001, 0xFA0002, 0xFB0000]), ints(24))


_MODES = st.sampled_from([protocol.OFFBOARD, protocol.POSCTL, protocol.HOLD, 0, 2**32 - 1])
_PARAMS = {f"param{k}": FLOATS for k in range(1, 8)}
FIELDS: dict[str, dict[str, st.SearchStrategy[Any]]] = {
    "HEARTBEAT": {
        "type": U8, "autopilot": st.sampled_from([12, 8, 0, 255]), "base_mode": U8,
        "custom_mode": _MODES,
        "system_status": st.sampled_from([4, protocol.FLIGHT_TERMINATION, 255]),
        "mavlink_version": st.just(3),
    },
    "GLOBAL_POSITION_INT": {
        "time_boot_ms": U32, "lat": I32, "lon": I32, "alt": I32, "relative_alt": I32,
        "vx": I16, "vy": I16, "vz": I16, "hdg": U16,
    },
    "ATTITUDE": {
        "time_boot_ms": U32, "roll": FLOATS, "pitch": FLOATS, "yaw": FLOATS,
        "rollspeed": FLOATS, "pitchspeed": FLOATS, "yawspeed": FLOATS,
    },
    "EXTENDED_SYS_STATE": {"vtol_state": U8, "landed_state": U8},
    "COMMAND_ACK": {
        "command": U16, "result": U8, "progress": U8, "result_param2": I32,
        "target_system": U8, "target_component": U8,
    },
    "STATUSTEXT": {"severity": U8, "text": st.text(max_size=50), "id": U16, "chunk_seq": U8},
    "ADSB_VEHICLE": {
        "ICAO_address": ICAO, "lat": I32, "lon": I32, "altitude_type": U8, "altitude": I32,
        "heading": U16, "hor_velocity": U16, "ver_velocity": I16, "callsign": st.just("TARGET"),
        "emitter_type": U8, "tslc": U8, "flags": U16, "squawk": U16,
    },
    "COMMAND_LONG": {
        "target_system": U8, "target_component": U8, "command": U16, "confirmation": U8,
        **_PARAMS,
    },
    "SET_MODE": {"target_system": U8, "base_mode": U8, "custom_mode": U32},
    "PARAM_VALUE": {
        "param_id": st.just("X"), "param_value": FLOATS, "param_type": U8,
        "param_count": U16, "param_index": U16,
    },
    "VFR_HUD": {
        "airspeed": FLOATS, "groundspeed": FLOATS, "heading": I16, "throttle": U16,
        "alt": FLOATS, "climb": FLOATS,
    },
}  # fmt: skip
"""Per message type swarmd reads or routes, a strategy for each field: extremes and NaN."""


@st.composite
def hostile(draw: st.DrawFn) -> mav.Message:
    """A valid frame of a type swarmd reads or routes, every field hostile."""
    kind = draw(st.sampled_from(sorted(FIELDS)))
    return mav.build(kind, **{name: draw(value) for name, value in FIELDS[kind].items()})


SOURCES = st.tuples(
    st.sampled_from([*SYSIDS, 0, 77, 255]),  # fleet ids, and foreign ones
    st.sampled_from([1, 1, 1, 190, 0]),  # mostly the autopilot
    st.sampled_from([*OWN.values(), STRANGER, GCS]),
)
TRAFFIC = st.lists(st.tuples(SOURCES, hostile()), min_size=1, max_size=30)

_CODECS: dict[tuple[int, int], mav.Codec] = {}
_RX = mav.Codec(255, 191)


def frame(msg: mav.Message, sysid: int, compid: int) -> bytes:
    codec = _CODECS.setdefault((sysid, compid), mav.Codec(sysid, compid))
    return codec.encode(msg)


def vehicle_heartbeat() -> mav.Message:
    return mav.build(
        "HEARTBEAT", type=2, autopilot=12, base_mode=protocol.ARMED_FLAG,
        custom_mode=protocol.OFFBOARD, system_status=4, mavlink_version=3,
    )  # fmt: skip


# The roster, on an explicit clock ------------------------------------------------------------


def roster_invariants(traffic: list[tuple[tuple[int, int, Addr], mav.Message]]) -> None:
    contacts = Contacts(2, np.zeros(2), GEO, speed=speed_bound(2.2))
    r = Roster(GEO, contacts)
    for s in SYSIDS:
        r.handle(0, OWN[s], _RX.parse(frame(vehicle_heartbeat(), s, 1)).messages[0], 0.0)
    r.assign(len(SYSIDS))
    terminated = np.zeros(len(SYSIDS), dtype=bool)
    for k, ((sysid, compid, addr), msg) in enumerate(traffic):
        now = 0.01 * (k + 1)  # all well within rebind_after of the heartbeats above
        (parsed,) = _RX.parse(frame(msg, sysid, compid)).messages
        before = (np.copy(r.custom_mode), np.copy(r.armed), np.copy(r.heartbeat_t))
        r.handle(0, addr, parsed, now)
        own = sysid in OWN and addr == OWN[sysid] and compid == 1
        if own and msg.get_type() == "HEARTBEAT" and r.heartbeat_t[sysid - 1] == now:
            status = mav.integer(msg, "system_status")
            terminated[sysid - 1] |= status == protocol.FLIGHT_TERMINATION
        if not own:  # only a vehicle's own link changes what is believed of it
            for was, now_ in zip(before, (r.custom_mode, r.armed, r.heartbeat_t), strict=True):
                assert np.array_equal(was, now_)
        assert r.addr == [OWN[s] for s in SYSIDS]
        assert np.array_equal(r.terminated, terminated)
        assert np.all(np.abs(r.lat) <= 90.0)
        assert np.all(np.abs(r.lon) <= 180.0)
        assert np.all(np.isfinite(r.yaw))
        picture = contacts.picture(now, r.size)
        assert np.all(np.isfinite(picture.target))
        assert np.all(np.isfinite(picture.meas_pos))


@settings(max_examples=SHORT, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(TRAFFIC)
def test_hostile_frames_change_only_what_a_vehicles_own_link_may(traffic: Any) -> None:
    roster_invariants(traffic)


@pytest.mark.fuzz
@settings(max_examples=LONG, deadline=None, suppress_health_check=list(HealthCheck))
@given(TRAFFIC)
def test_hostile_frames_change_only_what_a_vehicles_own_link_may_long(traffic: Any) -> None:
    roster_invariants(traffic)


# The whole inbound path of a Daemon --------------------------------------------------------


def daemon_invariants(traffic: list[tuple[tuple[int, int, Addr], mav.Message]]) -> None:
    settings_ = Settings(small_mission("fuzz", 60.0, count=len(SYSIDS)), gcs=(GCS,))
    transport = MemoryTransport()
    d = Daemon(settings_, transport=transport)

    async def feed() -> None:
        def own_link_live() -> None:  # the vehicles' own heartbeats, between hostile frames
            for s in SYSIDS:
                transport.inject(0, OWN[s], frame(vehicle_heartbeat(), s, 1))

        async with d.link:
            own_link_live()
            d.roster.assign(len(SYSIDS))
            for (sysid, compid, addr), msg in traffic:
                own_link_live()
                data = frame(msg, sysid, compid)
                if addr in (STRANGER, GCS):
                    transport.inject(0, addr, data)
                else:  # from a stranger, two frames to a datagram
                    transport.inject(0, STRANGER, data + frame(msg, sysid, compid))

    asyncio.run(feed())
    assert d.link.counts.handler_errors == 0
    assert d.roster.addr == [OWN[s] for s in SYSIDS]
    assert not d.roster.terminated.any()
    assert not any(d.router.learned)  # learning is off


@settings(max_examples=SHORT // 2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(TRAFFIC)
def test_no_hostile_frame_from_a_stranger_makes_the_daemon_raise_or_believe(traffic: Any) -> None:
    daemon_invariants(traffic)


@pytest.mark.fuzz
@settings(max_examples=LONG // 4, deadline=None, suppress_health_check=list(HealthCheck))
@given(TRAFFIC)
def test_no_hostile_frame_from_a_stranger_makes_the_daemon_raise_or_believe_long(
    traffic: Any,
) -> None:
    daemon_invariants(traffic)


# The vehicle's inbound path ----------------------------------------------------------------

VEHICLE_FIELDS: dict[str, dict[str, st.SearchStrategy[Any]]] = {
    "COMMAND_LONG": FIELDS["COMMAND_LONG"],
    "COMMAND_INT": {
        "target_system": U8, "target_component": U8, "frame": U8, "command": U16,
        "current": U8, "autocontinue": U8, "param1": FLOATS, "param2": FLOATS,
        "param3": FLOATS, "param4": FLOATS, "x": I32, "y": I32, "z": FLOATS,
    },
    "SET_MODE": FIELDS["SET_MODE"],
    "SET_POSITION_TARGET_LOCAL_NED": {
        "time_boot_ms": U32, "target_system": U8, "target_component": U8,
        "coordinate_frame": st.sampled_from([1, 8, 0, 255]),
        "type_mask": st.sampled_from([0x05C7, 0, 0xFFFF]), "x": FLOATS, "y": FLOATS,
        "z": FLOATS, "vx": FLOATS, "vy": FLOATS, "vz": FLOATS, "afx": FLOATS, "afy": FLOATS,
        "afz": FLOATS, "yaw": FLOATS, "yaw_rate": FLOATS,
    },
    "PARAM_SET": {
        "target_system": U8, "target_component": U8,
        "param_id": st.sampled_from(["COM_OF_LOSS_T", "MPC_XY_VEL_MAX", "MC_YAWRATE_MAX", "X"]),
        "param_value": FLOATS, "param_type": st.sampled_from([6, 9, 0]),
    },
    "PING": {"time_usec": ints(64), "seq": U32, "target_system": U8, "target_component": U8},
    "TIMESYNC": {"tc1": ints(64, True), "ts1": ints(64, True)},
}  # fmt: skip


@st.composite
def hostile_to_vehicle(draw: st.DrawFn) -> mav.Message:
    kind = draw(st.sampled_from(sorted(VEHICLE_FIELDS)))
    return mav.build(kind, **{name: draw(value) for name, value in VEHICLE_FIELDS[kind].items()})


def vehicle_invariants(msgs: list[mav.Message]) -> None:
    rx = mav.Codec(1)
    gcs = mav.Codec(255, 190)
    pose = Pose(0.0, 0.0, 0.0, 10.0)  # in the air, where a bad setpoint would hurt
    state = initial(1, Origin(47.0, 8.0, 400.0), pose, 0.0)
    now = 0.0
    for msg in msgs:
        now += 0.01
        (parsed,) = rx.parse(gcs.encode(msg)).messages
        before = state
        state, _ = handle(state, parsed, now, pose)
        state, _ = tick(state, now, pose)
        if mav.has(msg, "target_system") and mav.integer(msg, "target_system") not in (0, 1):
            assert (state.armed, state.mode, state.setpoint, state.params) == (
                before.armed, before.mode, before.setpoint, before.params,
            )  # fmt: skip
        assert all(math.isfinite(v) for v in state.params)
        assert all(spec.lo <= v <= spec.hi for spec, v in zip(SPECS, state.params, strict=True))
        if state.setpoint is not None:
            sp = state.setpoint
            assert all(math.isfinite(v) for v in (sp.u1, sp.u2, sp.climb))


MESSAGES = st.lists(hostile_to_vehicle(), min_size=1, max_size=30)


@settings(max_examples=SHORT, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(MESSAGES)
def test_hostile_values_never_make_the_vehicle_fly_nan_or_obey_another_systems_orders(
    msgs: Any,
) -> None:
    vehicle_invariants(msgs)


@pytest.mark.fuzz
@settings(max_examples=LONG, deadline=None, suppress_health_check=list(HealthCheck))
@given(MESSAGES)
def test_hostile_values_never_make_the_vehicle_fly_nan_or_obey_another_systems_orders_long(
    msgs: Any,
) -> None:
    vehicle_invariants(msgs)
