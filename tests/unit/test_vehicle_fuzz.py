"""Fuzzing the datagram path: random, truncated, bit-flipped and garbage datagrams through
Codec.parse and handle never raise, are counted, and the vehicle still answers a PING."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_autopilot.frames import Origin, Pose
from sim_autopilot.vehicle import count_parse_errors, handle, initial, tick
from swarmd import mavlink as mav
from swarmd.mavlink import Codec

ORIGIN = Origin(47.0, 8.0, 400.0)
POSE = Pose(0.0, 0.0, 0.0, 0.0)
_GCS = Codec(255, 190)


def _frame(name: str, **fields: mav.Field) -> bytes:
    return _GCS.encode(mav.build(name, **fields))


VALID = [
    _frame("COMMAND_LONG", target_system=1, target_component=1, command=400, confirmation=0,
           param1=1, param2=0, param3=0, param4=0, param5=0, param6=0, param7=0),
    _frame("COMMAND_LONG", target_system=0, target_component=0, command=512, confirmation=0,
           param1=148, param2=0, param3=0, param4=0, param5=0, param6=0, param7=0),
    _frame("SET_POSITION_TARGET_LOCAL_NED", time_boot_ms=0, target_system=1, target_component=1,
           coordinate_frame=8, type_mask=1479, x=0, y=0, z=0, vx=2, vy=0, vz=0, afx=0, afy=0,
           afz=0, yaw=0, yaw_rate=0.1),
    _frame("PARAM_SET", target_system=1, target_component=1, param_id="COM_OF_LOSS_T",
           param_value=2.0, param_type=9),
    _frame("PARAM_REQUEST_LIST", target_system=1, target_component=1),
    _frame("MISSION_REQUEST_LIST", target_system=1, target_component=1, mission_type=1),
    _frame("SET_MODE", target_system=1, base_mode=1, custom_mode=393216),
    _frame("HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=4,
           mavlink_version=3),
]  # fmt: skip
PING = _frame("PING", time_usec=99, seq=5, target_system=0, target_component=0)


@st.composite
def datagrams(draw: st.DrawFn) -> bytes:
    """Garbage, valid frames cut short, frames with flipped bytes, or several glued."""
    kind = draw(st.sampled_from(["random", "truncated", "flipped", "glued"]))
    if kind == "random":
        return draw(st.binary(max_size=300))
    frame = draw(st.sampled_from(VALID))
    if kind == "truncated":
        return frame[: draw(st.integers(0, len(frame) - 1))]
    if kind == "flipped":
        buf = bytearray(frame)
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(buf) - 1))
            buf[i] ^= draw(st.integers(1, 255))
        return bytes(buf)
    parts = draw(st.lists(st.sampled_from([*VALID, b"\x00garbage", b"\xfd\x09"]), max_size=5))
    return b"".join(parts)


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.lists(datagrams(), min_size=1, max_size=8))
def test_fuzzed_datagrams_never_crash_and_the_vehicle_keeps_answering(data: list[bytes]) -> None:
    rx = Codec(1)
    state = initial(1, ORIGIN, POSE, 0.0)
    now = 0.0
    bad_before = 0
    for datagram in data:
        now += 0.01
        parsed = rx.parse(datagram)
        bad_before += parsed.errors
        state = count_parse_errors(state, parsed.errors)
        for msg in parsed.messages:
            state, _ = handle(state, msg, now, POSE)
        state, _ = tick(state, now, POSE)
    assert state.counters.parse_errors == bad_before
    parsed = rx.parse(PING)
    assert parsed.errors == 0
    (msg,) = parsed.messages
    _, outs = handle(state, msg, now, POSE)
    (pong,) = outs
    assert mav.fields(pong.msg)["seq"] == 5
    assert mav.fields(pong.msg)["target_system"] == 255


@given(st.binary(min_size=1, max_size=200))
def test_garbage_is_counted(data: bytes) -> None:
    if data[0] in (0xFD, 0xFE):
        data = b"\x00" + data
    parsed = Codec(1).parse(data)
    assert parsed.errors >= 1 or parsed.messages
