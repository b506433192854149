"""What the daemon says to PX4, read back by sim_autopilot (an independent implementation of the
vehicle side): PX4 custom modes, DO_SET_MODE, and the body-frame velocity setpoint the guidance
flies, which the vehicle must decode to the same unicycle command (u1, u2 ccw, no climb)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_autopilot import control, px4
from sim_autopilot.frames import Origin, Pose
from sim_autopilot.state import initial
from swarmd import mavlink as mav
from swarmd.daemon import protocol

ORIGIN = Origin(47.397742, 8.545594, 488.0)
SYSID = 7
_DAEMON = mav.Codec(255, 190)
_VEHICLE = mav.Codec(SYSID)
DEFAULT_LIMITS = control.limits(initial(SYSID, ORIGIN, Pose(0.0, 0.0, 0.0, 10.0), 0.0))
HAND_LIMITS = control.Limits(speed=5.0, yaw_rate=0.8, up=2.0, down=1.0)


def on_wire(msg: mav.Message) -> mav.Message:
    """`msg` as the vehicle receives it from the daemon."""
    parsed = _VEHICLE.parse(_DAEMON.encode(msg))
    assert parsed.errors == 0
    (out,) = parsed.messages
    return out


def target_of(msg: mav.Message) -> control.Target:
    """The SET_POSITION_TARGET_LOCAL_NED fields sim_autopilot's vehicle decodes."""
    return control.Target(
        mav.integer(msg, "coordinate_frame"),
        mav.integer(msg, "type_mask"),
        *(mav.flt(msg, f) for f in ("vx", "vy", "vz", "yaw", "yaw_rate")),
    )


@pytest.mark.parametrize(
    ("ours", "px4_mode"),
    [(protocol.OFFBOARD, px4.Mode.OFFBOARD), (protocol.HOLD, px4.Mode.AUTO_LOITER),
     (protocol.LAND, px4.Mode.AUTO_LAND), (protocol.POSCTL, px4.Mode.POSCTL)],
)  # fmt: skip
def test_mode_constants_are_px4_custom_modes(ours: int, px4_mode: px4.Mode) -> None:
    assert ours == int(px4_mode)


@given(st.integers(0, 255), st.integers(0, 255))
def test_px4_mode_is_px4s_encoding(main: int, sub: int) -> None:
    assert protocol.px4_mode(main, sub) == px4.encode(main, sub)
    assert px4.decode(protocol.px4_mode(main, sub)) == (main, sub)


@pytest.mark.parametrize("mode", list(px4.Mode), ids=lambda m: m.name)
def test_set_mode_decodes_to_the_same_mode_on_the_vehicle(mode: px4.Mode) -> None:
    cmd = protocol.set_mode(int(mode))
    assert cmd.command == px4.Cmd.DO_SET_MODE
    msg = on_wire(protocol.command_long(cmd, SYSID, 0))  # params travel as float32
    assert (mav.integer(msg, "target_system"), mav.integer(msg, "target_component")) == (SYSID, 1)
    assert mav.integer(msg, "command") == px4.Cmd.DO_SET_MODE
    p1, p2, p3 = (mav.flt(msg, f"param{i}") for i in (1, 2, 3))
    assert int(p1) & px4.ModeFlag.CUSTOM_MODE_ENABLED
    assert px4.mode_of(int(p2), int(p3)) is mode


@pytest.mark.parametrize(
    ("mode", "name"),
    [(px4.Mode.OFFBOARD, "OFFBOARD"), (px4.Mode.AUTO_LOITER, "HOLD"),
     (px4.Mode.AUTO_LAND, "LAND"), (px4.Mode.POSCTL, "POSCTL"),
     (px4.Mode.AUTO_TAKEOFF, "TAKEOFF"), (px4.Mode.AUTO_RTL, "RTL")],
)  # fmt: skip
def test_mode_names_are_the_ones_qgc_shows(mode: px4.Mode, name: str) -> None:
    assert protocol.mode_name(int(mode)) == name
    assert protocol.set_mode(int(mode)).label == f"set mode {name}"


def test_unknown_mode_names_are_hex() -> None:
    assert protocol.mode_name(0x12345678) == "0x12345678"


def test_command_long_carries_its_confirmation_and_params() -> None:
    cmd = protocol.message_interval(mav.msg_id("ATTITUDE"), 50.0)
    msg = on_wire(protocol.command_long(cmd, SYSID, 2))
    assert mav.integer(msg, "confirmation") == 2
    assert mav.integer(msg, "command") == px4.Cmd.SET_MESSAGE_INTERVAL
    assert mav.flt(msg, "param1") == mav.msg_id("ATTITUDE")
    assert mav.flt(msg, "param2") == pytest.approx(20_000.0)  # us between frames


def _sweep(lim: control.Limits) -> st.SearchStrategy[tuple[control.Limits, float, float]]:
    return st.tuples(
        st.just(lim), st.floats(0.0, lim.speed), st.floats(-lim.yaw_rate, lim.yaw_rate)
    )


limited = st.one_of(_sweep(DEFAULT_LIMITS), _sweep(HAND_LIMITS))


@settings(max_examples=200, deadline=None)
@given(limited, st.floats(-math.pi, math.pi))
def test_velocity_setpoint_is_the_unicycle_command(
    case: tuple[control.Limits, float, float], heading: float
) -> None:
    """A forward speed u1 and a ccw turn rate u2, sent as velocity_setpoint(.., u1, -u2, 0)
    (MAVLink's yaw rate is clockwise), fly Command(u1, u2, 0) whatever the vehicle's heading."""
    lim, u1, u2 = case
    msg = protocol.velocity_setpoint(SYSID, 1234, u1, -u2, 0.0)
    decoded = control.decode(target_of(msg), heading, lim)
    assert decoded.command == control.Command(u1, u2, 0.0)
    assert not decoded.clamped
    assert not decoded.lateral


@settings(max_examples=200, deadline=None)
@given(limited, st.floats(-math.pi, math.pi))
def test_velocity_setpoint_survives_the_wire(
    case: tuple[control.Limits, float, float], heading: float
) -> None:
    lim, u1, u2 = case
    msg = on_wire(protocol.velocity_setpoint(SYSID, 1234, u1, -u2, 0.0))
    assert mav.integer(msg, "coordinate_frame") == px4.Frame.BODY_NED
    assert mav.integer(msg, "type_mask") == control.VELOCITY_YAW_RATE
    assert (mav.integer(msg, "target_system"), mav.integer(msg, "target_component")) == (SYSID, 1)
    assert mav.integer(msg, "time_boot_ms") == 1234
    cmd = control.decode(target_of(msg), heading, lim).command
    assert cmd is not None
    assert (cmd.u1, cmd.u2, cmd.climb) == pytest.approx((u1, u2, 0.0), rel=1e-6, abs=1e-9)


def test_velocity_setpoint_down_is_a_descent() -> None:
    msg = on_wire(protocol.velocity_setpoint(SYSID, 0, 2.0, 0.0, 0.5))
    cmd = control.decode(target_of(msg), 0.0, DEFAULT_LIMITS).command
    assert cmd == control.Command(2.0, 0.0, -0.5)


finite = st.floats(-1e6, 1e6, allow_nan=False, width=32)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(st.integers(1, 254), finite, finite, finite), min_size=0, max_size=40),
    st.integers(0, 2**32 - 1),
    st.integers(0, 255),
)
def test_batch_setpoints_are_pymavlinks_frames_byte_for_byte(
    rows: list[tuple[int, float, float, float]], boot_ms: int, seq: int
) -> None:
    """The fleet-at-once encoder gives exactly the frames pymavlink packs one by one, with the
    sequence numbers running on across calls."""
    batch, single = mav.Codec(255, 191), mav.Codec(255, 191)
    for _ in range(seq):  # start both at the same, arbitrary sequence number
        batch.encode(protocol.heartbeat())
        single.encode(protocol.heartbeat())
    ids = [r[0] for r in rows]
    fwd, turn, down = (np.array([r[k] for r in rows]) for k in (1, 2, 3))
    for _ in range(2):
        frames = batch.encode_velocity_setpoints(ids, boot_ms, fwd, turn, down)
        expected = [
            single.encode(protocol.velocity_setpoint(i, boot_ms, float(f), float(t), float(d)))
            for i, f, t, d in zip(ids, fwd, turn, down, strict=True)
        ]
        assert frames == expected


def test_batch_setpoints_on_a_signed_link_verify_on_the_vehicle() -> None:
    key = mav.signing_key("batch")
    daemon, vehicle = mav.Codec(255, 191, key=key), mav.Codec(SYSID, key=key)
    frames = daemon.encode_velocity_setpoints(
        [SYSID] * 3, 7, np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), np.zeros(3)
    )
    got = [vehicle.parse(f) for f in frames]
    assert [p.bad_signatures for p in got] == [0, 0, 0]
    assert [mav.flt(p.messages[0], "vx") for p in got] == [1.0, 2.0, 3.0]
