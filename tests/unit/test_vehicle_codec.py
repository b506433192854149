"""PX4 encodings, the parameter set and the Codec, checked against pymavlink itself."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_autopilot import params, px4
from swarmd import mavlink as mav
from swarmd.mavlink import Codec
from swarmd.mavlink import mavutil as mu

M = mu.mavlink


@pytest.mark.parametrize(
    ("mode", "value"),
    [(px4.Mode.POSCTL, 196608), (px4.Mode.OFFBOARD, 393216), (px4.Mode.AUTO_TAKEOFF, 33816576),
     (px4.Mode.AUTO_LOITER, 50593792), (px4.Mode.AUTO_RTL, 84148224),
     (px4.Mode.AUTO_LAND, 100925440)],
)  # fmt: skip
def test_px4_custom_modes(mode: px4.Mode, value: int) -> None:
    assert int(mode) == value
    assert px4.mode_of(*px4.decode(value)) is mode


def test_enums_agree_with_pymavlink() -> None:
    assert M.MAV_AUTOPILOT_PX4 == px4.MAV_AUTOPILOT_PX4
    assert M.MAV_TYPE_QUADROTOR == px4.MAV_TYPE_QUADROTOR
    for flag in px4.ModeFlag:
        assert getattr(M, f"MAV_MODE_FLAG_{flag.name}") == flag
    for enum, prefix in [(px4.MavState, "MAV_STATE_"), (px4.LandedState, "MAV_LANDED_STATE_"),
                         (px4.Result, "MAV_RESULT_"), (px4.Cmd, "MAV_CMD_"),
                         (px4.Frame, "MAV_FRAME_"), (px4.Severity, "MAV_SEVERITY_")]:  # fmt: skip
        for member in enum:
            assert getattr(M, prefix + member.name) == member, member
    for cap in px4.Capability:
        name = "MAV_PROTOCOL_CAPABILITY_" + cap.name
        assert getattr(M, name) == cap, name
    for sensor, name in [(px4.Sensor.GPS, "SENSOR_GPS"), (px4.Sensor.PREARM_CHECK, "PREARM_CHECK"),
                         (px4.Sensor.BATTERY, "SENSOR_BATTERY"), (px4.Sensor.AHRS, "AHRS"),
                         (px4.Sensor.GYRO, "SENSOR_3D_GYRO"),
                         (px4.Sensor.MOTOR_OUTPUTS, "SENSOR_MOTOR_OUTPUTS")]:  # fmt: skip
        assert getattr(M, f"MAV_SYS_STATUS_{name}") == sensor
    for p in params.ParamType:
        assert getattr(M, f"MAV_PARAM_TYPE_{p.name}") == p


def test_parameter_set_is_small_px4_named_and_consistent() -> None:
    names = [s.name for s in params.SPECS]
    assert 10 <= len(names) <= 20
    assert len(set(names)) == len(names)
    assert all(len(n) <= 16 and n == n.upper() for n in names)
    required = ("MAV_SYS_ID", "COM_RC_IN_MODE", "COM_OF_LOSS_T", "COM_OBL_RC_ACT",
                "MPC_XY_VEL_MAX", "MC_YAWRATE_MAX", "MIS_TAKEOFF_ALT", "NAV_DLL_ACT")  # fmt: skip
    assert set(required) <= set(params.INDEX)
    for s in params.SPECS:
        assert params.accepts(s, s.default), s
    assert params.get(params.defaults(), "COM_OF_LOSS_T") == 1.0
    with pytest.raises(KeyError, match="NOPE"):
        params.defaults(NOPE=1.0)


@given(st.integers(0, 9_999_999))
def test_int32_params_travel_bytewise(value: int) -> None:
    spec = params.SPECS[params.INDEX["SYS_AUTOSTART"]]
    wire = params.to_wire(spec, value)
    codec = Codec(1)
    msg = mav.build("PARAM_VALUE", param_id=spec.name, param_value=wire, param_type=6,
                    param_count=1, param_index=0)  # fmt: skip
    (back,) = Codec(2).parse(codec.encode(msg)).messages
    assert params.from_wire(spec, mav.flt(back, "param_value")) == value


def test_accepts_rejects_fractions_for_int_and_nan() -> None:
    spec = params.SPECS[params.INDEX["COM_OBL_RC_ACT"]]
    assert not params.accepts(spec, 1.5)
    assert not params.accepts(spec, math.nan)


def test_codec_frames_are_mavlink2_from_its_ids_with_increasing_sequence() -> None:
    codec = Codec(42)
    hb = mav.build("HEARTBEAT", type=2, autopilot=12, base_mode=1, custom_mode=0,
                   system_status=3, mavlink_version=3)  # fmt: skip
    a, b = codec.encode(hb), codec.encode(hb)
    assert a[0] == 0xFD
    assert a[5] == 42
    assert a[6] == 1
    assert b[4] == (a[4] + 1) % 256
    parsed = Codec(1).parse(a + b)
    assert parsed.errors == 0
    assert [m.get_srcSystem() for m in parsed.messages] == [42, 42]


def test_parse_counts_garbage_truncation_and_bad_crc_and_recovers() -> None:
    rx = Codec(1)
    ping = Codec(9).encode(mav.build("PING", time_usec=1, seq=2, target_system=0,
                                     target_component=0))  # fmt: skip
    assert rx.parse(b"\x00\x01garbage").errors >= 1
    assert rx.parse(ping[:-3]).errors == 1  # truncated: not glued to the next datagram
    bad = bytearray(ping)
    bad[-1] ^= 0xFF
    assert rx.parse(bytes(bad)).errors == 1
    ok = rx.parse(ping)
    assert ok.errors == 0
    assert [m.get_type() for m in ok.messages] == ["PING"]


def test_frames_of_unknown_message_ids_come_through_as_unknown() -> None:
    frame = bytearray(Codec(9).encode(mav.build("PING", time_usec=1, seq=2, target_system=0,
                                                 target_component=0)))  # fmt: skip
    frame[7:10] = (59999).to_bytes(3, "little")  # an id no dialect defines
    (msg,) = Codec(1).parse(bytes(frame)).messages
    assert msg.get_type().startswith("UNKNOWN")
