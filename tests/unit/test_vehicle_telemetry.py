"""Telemetry builders (frames, units, PX4 encoding) and the stream schedule."""

from __future__ import annotations

import math
from dataclasses import replace

import pymap3d
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_autopilot import telemetry
from sim_autopilot.frames import Origin, Pose
from sim_autopilot.px4 import SENSORS, LandedState, Mode, Sensor
from sim_autopilot.state import Setpoint, initial
from swarmd import mavlink as mav
from swarmd.core.geometry import wrap_angle
from swarmd.geodesy import heading_of, wrap, yaw_of

ORIGIN = Origin(47.397742, 8.545594, 488.0)


def flying(mode: Mode = Mode.OFFBOARD, u1: float = 4.0, u2: float = 0.2):
    state = initial(9, ORIGIN, Pose(0, 0, 0, 0), 0.0)
    return replace(state, armed=True, mode=mode, landed=LandedState.IN_AIR,
                   setpoint=Setpoint(10.0, u1, u2, 0.0))  # fmt: skip


def f(msg: mav.Message) -> dict[str, object]:
    return mav.fields(msg)


@pytest.mark.parametrize(
    ("mode", "armed", "base", "status"),
    [(Mode.POSCTL, False, 1 | 64 | 16, 3), (Mode.OFFBOARD, True, 1 | 4 | 8 | 16 | 128, 4)],
)
def test_heartbeat_identity_and_mode(mode: Mode, armed: bool, base: int, status: int) -> None:
    state = replace(initial(9, ORIGIN, Pose(0, 0, 0, 0), 0.0), mode=mode, armed=armed)
    hb = f(telemetry.heartbeat(state, Pose(0, 0, 0, 0), 1.0))
    assert (hb["type"], hb["autopilot"], hb["mavlink_version"]) == (2, 12, 3)
    assert hb["base_mode"] == base
    assert hb["system_status"] == status
    assert hb["custom_mode"] == int(mode)


def test_global_position_int_is_the_world_pose_in_wgs84() -> None:
    state = flying()
    pose = Pose(100.0, 200.0, math.radians(30.0), 15.0)  # 100 m east, 200 m north
    g = f(telemetry.global_position_int(state, pose, 12.5))
    n, e, d = pymap3d.geodetic2ned(float(str(g["lat"])) / 1e7, float(str(g["lon"])) / 1e7,
                                   float(str(g["alt"])) / 1000, ORIGIN.lat, ORIGIN.lon,
                                   ORIGIN.alt)  # fmt: skip
    assert (n, e, d) == pytest.approx((200.0, 100.0, -15.0), abs=0.02)
    assert g["relative_alt"] == 15000
    assert g["time_boot_ms"] == 12500
    assert g["hdg"] == 6000  # heading 30 deg ccw from east = yaw 60 deg from north
    vn, ve = 4.0 * math.sin(pose.heading), 4.0 * math.cos(pose.heading)
    assert (g["vx"], g["vy"], g["vz"]) == (round(vn * 100), round(ve * 100), 0)


def test_local_position_ned_and_attitude() -> None:
    state = flying()
    pose = Pose(3.0, 4.0, math.pi, 10.0)  # facing west
    lp = f(telemetry.local_position_ned(state, pose, 1.0))
    assert (lp["x"], lp["y"], lp["z"]) == pytest.approx((4.0, 3.0, -10.0))
    assert (lp["vx"], lp["vy"]) == pytest.approx((0.0, -4.0), abs=1e-6)
    att = f(telemetry.attitude(state, pose, 1.0))
    assert att["yaw"] == pytest.approx(-math.pi / 2)  # west is yaw -90 deg
    assert att["yawspeed"] == pytest.approx(-0.2)  # ccw turn is a negative NED yaw rate


@given(st.floats(-10.0, 10.0))
def test_yaw_and_heading_are_inverse_and_wrapped(heading: float) -> None:
    yaw = yaw_of(heading)
    assert -math.pi < yaw <= math.pi
    assert wrap(heading_of(yaw) - heading) == pytest.approx(0.0, abs=1e-9)
    assert wrap(heading) == pytest.approx(float(wrap_angle(heading)), abs=1e-12)


def test_sys_status_reports_gps_and_prearm_healthy() -> None:
    s = f(telemetry.sys_status(flying(), Pose(0, 0, 0, 0), 1.0))
    for key in ("present", "enabled", "health"):
        bits = int(str(s[f"onboard_control_sensors_{key}"]))
        assert bits == SENSORS
        assert bits & Sensor.GPS
        assert bits & Sensor.PREARM_CHECK


def test_gps_battery_landed_home_vfr() -> None:
    state = flying()
    pose = Pose(0, 0, 0.0, 5.0)
    gps = f(telemetry.gps_raw_int(state, pose, 1.0))
    assert gps["fix_type"] == 3
    assert int(str(gps["satellites_visible"])) >= 6
    bat = f(telemetry.battery_status(state, pose, 1.0))
    assert list(bat["voltages"])[:4] == [4000] * 4
    assert bat["battery_remaining"] == 90
    assert f(telemetry.extended_sys_state(state, pose, 1.0))["landed_state"] == 2
    home = f(telemetry.home_position(state, pose, 1.0))
    assert home["altitude"] == 488000
    assert home["latitude"] == round(ORIGIN.lat * 1e7)
    hud = f(telemetry.vfr_hud(state, pose, 1.0))
    assert hud["heading"] == 90
    assert hud["groundspeed"] == pytest.approx(4.0)


def test_statustext_fits_one_chunk() -> None:
    t = f(telemetry.statustext(2, "x" * 80))  # type: ignore[arg-type]
    assert len(str(t["text"])) == 50
    assert t["id"] == 0


def _count(state, seconds: float, dt: float = 0.01) -> dict[int, int]:
    counts: dict[int, int] = {}
    t = 0.0
    while t < seconds - 1e-9:
        state, ids = telemetry.due(state, t)
        for i in ids:
            counts[i] = counts.get(i, 0) + 1
        t += dt
    return counts


def test_default_rates_are_px4_normal_link_rates() -> None:
    counts = _count(initial(1, ORIGIN, Pose(0, 0, 0, 0), 0.0), 10.0)
    assert counts[telemetry.HEARTBEAT] == 10
    assert counts[telemetry.GLOBAL_POSITION_INT] == pytest.approx(50, abs=1)
    assert counts[telemetry.ATTITUDE] == pytest.approx(150, abs=2)
    assert counts[telemetry.HOME_POSITION] == 5
    assert counts[telemetry.BATTERY_STATUS] == 5
    assert telemetry.AUTOPILOT_VERSION not in counts
    for msgid, interval in telemetry.DEFAULT_INTERVALS.items():
        assert interval <= 2.0, msgid  # every stream QGC shows at >= 0.5 Hz


def test_rescheduled_streams_follow_the_new_interval_and_can_be_switched_off() -> None:
    state = initial(1, ORIGIN, Pose(0, 0, 0, 0), 0.0)
    state = telemetry.reschedule(state, telemetry.GLOBAL_POSITION_INT, 0.1, 0.0)
    state = telemetry.reschedule(state, telemetry.ATTITUDE, -1.0, 0.0)
    counts = _count(state, 10.0)
    assert counts[telemetry.GLOBAL_POSITION_INT] == pytest.approx(100, abs=1)
    assert telemetry.ATTITUDE not in counts


def test_a_late_tick_does_not_burst() -> None:
    state = initial(1, ORIGIN, Pose(0, 0, 0, 0), 0.0)
    state, first = telemetry.due(state, 0.0)
    state, late = telemetry.due(state, 5.0)
    assert sorted(first) == sorted(late)  # each stream once, not 5 s worth
