"""SET_POSITION_TARGET_LOCAL_NED -> the unicycle's (u1, u2, climb): frames, masks, limits,
the LOCAL_NED inner loop, and the unicycle constraint."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_autopilot.control import VELOCITY_YAW_RATE, Limits, Target, decode
from swarmd.core.plant import unicycle_step
from swarmd.geodesy import wrap

LIM = Limits(speed=12.0, yaw_rate=math.radians(200.0), up=3.0, down=1.5)


def body(vx: float = 0.0, vy: float = 0.0, vz: float = 0.0, rate: float = 0.0, mask: int = 1479):
    return Target(8, mask, vx, vy, vz, 0.0, rate)


def test_velocity_and_yaw_rate_in_body_frame_is_u1_and_minus_yaw_rate() -> None:
    d = decode(body(vx=4.0, rate=0.5), heading=1.0, lim=LIM)
    assert d.command is not None
    assert (d.command.u1, d.command.u2, d.command.climb) == (4.0, -0.5, 0.0)
    assert not d.clamped
    assert not d.lateral


def test_body_frame_sideways_velocity_is_dropped_and_flagged() -> None:
    d = decode(body(vx=1.0, vy=2.0), heading=0.0, lim=LIM)
    assert d.command is not None
    assert d.command.u1 == 1.0
    assert d.lateral


@pytest.mark.parametrize("frame", [0, 2, 3, 5, 6, 7, 9, 12, 20, 21])
def test_frames_px4_rejects_are_rejected(frame: int) -> None:
    assert decode(Target(frame, 1479, 1.0, 0.0, 0.0, 0.0, 0.0), 0.0, LIM).command is None


@pytest.mark.parametrize(
    "mask",
    [
        0x05C7 | 0b001000,  # vx ignored: the whole velocity is ignored -> yaw rate only
        0x05C7 | 0b111000,  # yaw rate only
        0x0DF8,  # position only
        0x0C3F,  # acceleration only
        0b110111111111,  # nothing at all
    ],
)
def test_masks_without_a_full_velocity_are_rejected(mask: int) -> None:
    assert decode(body(vx=1.0, mask=mask), 0.0, LIM).command is None


def test_non_finite_values_are_rejected() -> None:
    assert decode(body(vx=math.nan), 0.0, LIM).command is None
    assert decode(body(vx=1.0, rate=math.inf), 0.0, LIM).command is None
    yaw_rate_ignored = VELOCITY_YAW_RATE | (1 << 11)  # rate NaN but ignored: fine
    assert decode(body(vx=1.0, rate=math.nan, mask=yaw_rate_ignored), 0.0, LIM).command


def test_limits_clamp_and_are_flagged() -> None:
    d = decode(body(vx=50.0, vz=-10.0, rate=-20.0), 0.0, LIM)
    assert d.command is not None
    assert d.clamped
    assert (d.command.u1, d.command.climb) == (12.0, 3.0)
    assert d.command.u2 == pytest.approx(LIM.yaw_rate)


def test_local_ned_velocity_along_the_heading_is_flown_straight() -> None:
    heading = math.radians(30.0)  # ccw from east
    vn, ve = 5.0 * math.sin(heading), 5.0 * math.cos(heading)
    d = decode(Target(1, 0x0DC7, vn, ve, 0.0, 0.0, 0.0), heading, LIM)
    assert d.command is not None
    assert d.command.u1 == pytest.approx(5.0)
    assert d.command.u2 == pytest.approx(0.0, abs=1e-9)


def test_local_ned_velocity_to_the_north_turns_an_east_facing_vehicle_left() -> None:
    d = decode(Target(1, 0x0DC7, 3.0, 0.0, 0.0, 0.0, 0.0), 0.0, LIM)  # 0x0DC7: yaw, rate ignored
    assert d.command is not None
    assert d.command.u1 == pytest.approx(0.0, abs=1e-9)
    assert d.command.u2 > 0.0


def test_local_ned_yaw_setpoint_steers_toward_that_yaw() -> None:
    mask = 0x05C7 | (1 << 11)  # velocity + yaw angle, rate ignored
    d = decode(Target(1, mask & ~(1 << 10), 0.0, 0.0, 0.0, 0.0, 0.0), 0.0, LIM)  # yaw 0: north
    assert d.command is not None
    assert d.command.u2 > 0.0


@given(
    vn=st.floats(-30, 30), ve=st.floats(-30, 30), heading=st.floats(-math.pi, math.pi),
)  # fmt: skip
def test_local_ned_inner_loop_obeys_the_limits_and_projects_on_the_heading(
    vn: float, ve: float, heading: float
) -> None:
    d = decode(Target(1, 0x0DC7, vn, ve, 0.0, 0.0, 0.0), heading, LIM)
    assert d.command is not None
    assert abs(d.command.u1) <= LIM.speed
    assert abs(d.command.u2) <= LIM.yaw_rate + 1e-12
    projection = ve * math.cos(heading) + vn * math.sin(heading)
    assert d.command.u1 == pytest.approx(max(-LIM.speed, min(LIM.speed, projection)))


@given(
    vx=st.floats(-30, 30), vy=st.floats(-30, 30), rate=st.floats(-10, 10),
    heading=st.floats(-math.pi, math.pi),
)  # fmt: skip
def test_the_unicycle_never_moves_sideways(vx: float, vy: float, rate: float, heading: float):
    d = decode(body(vx=vx, vy=vy, rate=rate), heading, LIM)
    assert d.command is not None
    pose = np.array([[0.0, 0.0, heading]])
    nxt = unicycle_step(pose, np.array([d.command.u1]), np.array([d.command.u2]), 0.05)
    dx, dy = nxt[0, 0], nxt[0, 1]
    lateral = -dx * math.sin(heading) + dy * math.cos(heading)
    assert abs(lateral) < 1e-9
    assert wrap(nxt[0, 2] - heading) == pytest.approx(0.05 * d.command.u2, abs=1e-9)
