"""The target, Algorithm 4 and eq. (30): idle until a UAV is within r_tp, then flee it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.modes import TargetMode
from swarmd.core.params import TargetParams, one
from swarmd.core.target import target_velocity

MOBILE = TargetParams(mobile=True, r_tp=12.0, gain=0.5, v_max=1.0, yaw_rate_max=1.5)
STATIONARY = TargetParams(mobile=False, r_tp=12.0, gain=0.5, v_max=1.0, yaw_rate_max=1.5)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 20), st.integers(0, 2**32 - 1))
def test_stationary_target_never_moves(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    target = np.array([60.0, 60.0])
    uavs = target + rng.uniform(-20.0, 20.0, (n, 2))
    v, mode = target_velocity(target, uavs, one(STATIONARY))
    np.testing.assert_array_equal(v, 0.0)
    assert mode == TargetMode.IDLE


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 20), st.integers(0, 2**32 - 1), st.floats(0.1, 10.0, allow_nan=False))
def test_mobile_target_flees_the_nearest_uav_within_r_tp(n: int, seed: int, gain: float) -> None:
    rng = np.random.default_rng(seed)
    p = TargetParams(mobile=True, r_tp=12.0, gain=gain, v_max=1.0, yaw_rate_max=1.5)
    target = np.array([10.0, -5.0])
    uavs = target + rng.uniform(-25.0, 25.0, (n, 2))
    v, mode = target_velocity(target, uavs, one(p))
    d = np.linalg.norm(uavs - target, axis=1)
    j = int(np.argmin(d))
    assert np.linalg.norm(v) <= p.v_max * (1 + 1e-12)
    if d[j] >= p.r_tp:
        assert mode == TargetMode.IDLE
        np.testing.assert_array_equal(v, 0.0)
    else:
        assert mode == TargetMode.FLEEING
        away = (target - uavs[j]) / d[j]
        # Directly away from the nearest UAV, with speed gain (r_tp - d) capped at v_max.
        speed = min(p.v_max, gain * (p.r_tp - d[j]))
        np.testing.assert_allclose(v, speed * away, atol=1e-9)


def test_flight_speed_grows_as_the_uav_closes_in() -> None:
    target = np.zeros(2)
    speeds = []
    for d in (11.5, 11.0, 10.5, 10.0):
        v, _ = target_velocity(
            target, np.array([[d * math.cos(1.0), d * math.sin(1.0)]]), one(MOBILE)
        )
        speeds.append(float(np.linalg.norm(v)))
    assert speeds == sorted(speeds)
    assert speeds[0] == pytest.approx(0.25)
    assert speeds[-1] == pytest.approx(1.0)  # 0.5 * 2 = 1.0, at the cap


def test_no_uavs_left_means_idle() -> None:
    v, mode = target_velocity(np.zeros(2), np.zeros((0, 2)), one(MOBILE))
    np.testing.assert_array_equal(v, 0.0)
    assert mode == TargetMode.IDLE
