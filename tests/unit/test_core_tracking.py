"""The robust tracking controller of Theorems 1-2 (eqs. 33-37, 47) on the unicycle plant.

Behavioural: from many initial poses (off the line by up to 5 m, headings all around the circle)
the closed loop plant.unicycle_step + tracking.track / follow settles on a straight reference
moving at constant velocity, under a bounded disturbance |Delta| < eta, constant or random.
Tolerances were set after measuring (worst cross-track error about 0.10 m with a constant
0.14 m/s push, 0.04 m with a random one, against a boundary layer of 0.3 m).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core import tracking
from swarmd.core.params import ControlParams, one
from swarmd.core.plant import disc_disturbance, unicycle_step
from swarmd.core.tracking import Tracker, leash
from swarmd.mission import mission_from_data
from swarmd.mission.convert import control_params

DT = 0.1
SPEED_MAX = 2.5
YAW_MAX = math.pi / 2
# The controller a mission gets by default (swarmd.mission fills it).
CTL = control_params(
    mission_from_data(
        {"name": "t", "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 0]]}}}
    )
)
finite = {"allow_nan": False, "allow_infinity": False}


def limits(n: int, speed_max: float | np.ndarray) -> np.ndarray:
    """The controller takes one speed limit per vehicle."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(speed_max, dtype=np.float64), (n,)))


def track(
    pose: np.ndarray,
    ref: np.ndarray,
    v_d: np.ndarray,
    theta_prev: np.ndarray,
    primed: np.ndarray,
    dt: float,
    ctl: ControlParams,
    speed_max: float | np.ndarray,
    yaw_max: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`tracking.track` with the control record and the per-vehicle limits."""
    n = pose.shape[0]
    return tracking.track(
        pose, ref, v_d, theta_prev, primed, dt, one(ctl), limits(n, speed_max), yaw_max
    )


def follow(
    pose: np.ndarray,
    tracker: Tracker,
    v_d: np.ndarray,
    dt: float,
    ctl: ControlParams,
    speed_max: float | np.ndarray,
    yaw_max: float,
) -> tuple[np.ndarray, np.ndarray, Tracker]:
    """`tracking.follow` with the control record and the per-vehicle limits."""
    n = pose.shape[0]
    return tracking.follow(pose, tracker, v_d, dt, one(ctl), limits(n, speed_max), yaw_max)


def line_poses(
    direction: float, offsets: np.ndarray, along: np.ndarray, headings: np.ndarray
) -> np.ndarray:
    d = np.array([math.cos(direction), math.sin(direction)])
    nrm = np.array([-d[1], d[0]])
    pose = np.empty((offsets.size, 3))
    pose[:, :2] = along[:, None] * d + offsets[:, None] * nrm
    pose[:, 2] = headings
    return pose


def run_track(
    pose: np.ndarray,
    direction: float,
    speed: float,
    steps: int,
    disturbance: str,
    seed: int = 0,
    bound: float = 0.14,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Track the line X_d(t) = t speed d: final pose, final reference, max u1, max |u2|."""
    rng = np.random.default_rng(seed)
    n = pose.shape[0]
    d = np.array([math.cos(direction), math.sin(direction)])
    const = np.tile(bound * np.array([math.cos(seed), math.sin(seed)]), (n, 1))
    theta_d = pose[:, 2].copy()
    primed = np.zeros(n, dtype=bool)
    max_u1 = 0.0
    max_u2 = 0.0
    for k in range(steps):
        ref = np.tile(k * DT * speed * d, (n, 1))
        u1, u2, theta_d = track(
            pose, ref, np.tile(speed * d, (n, 1)), theta_d, primed, DT, CTL, SPEED_MAX, YAW_MAX
        )
        primed[:] = True
        assert np.all(np.isfinite(u1))
        assert np.all(np.isfinite(u2))
        assert np.all(u1 >= 0.0)
        max_u1 = max(max_u1, float(u1.max()))
        max_u2 = max(max_u2, float(np.abs(u2).max()))
        delta = None
        if disturbance == "constant":
            delta = const
        elif disturbance == "random":
            delta = disc_disturbance(rng, n, bound)
        pose = unicycle_step(pose, u1, u2, DT, delta)
    return pose, np.tile(steps * DT * speed * d, (n, 1)), max_u1, max_u2


def errors(
    pose: np.ndarray, ref: np.ndarray, direction: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = np.array([math.cos(direction), math.sin(direction)])
    e = pose[:, :2] - ref
    cross = e[:, 0] * -d[1] + e[:, 1] * d[0]
    along = e @ d
    heading = np.abs(np.angle(np.exp(1j * (pose[:, 2] - direction))))
    return np.abs(cross), np.abs(along), heading


@pytest.mark.parametrize("disturbance", ["none", "constant", "random"])
@pytest.mark.parametrize("direction", [0.0, 0.6, 2.5, -1.9])
def test_reaches_the_line_from_many_poses(disturbance: str, direction: float) -> None:
    # A grid of offsets (-5..5 m across, -4..4 m along) times 12 headings around the circle.
    off, along, head = np.meshgrid(
        np.linspace(-5.0, 5.0, 5),
        np.linspace(-4.0, 4.0, 3),
        np.linspace(-math.pi, math.pi, 12, endpoint=False),
    )
    pose = line_poses(direction, off.ravel(), along.ravel(), head.ravel())
    final, ref, max_u1, max_u2 = run_track(pose, direction, 1.0, 400, disturbance, seed=3)
    cross, al, heading = errors(final, ref, direction)
    tol = 1e-6 if disturbance == "none" else 0.15
    assert cross.max() < tol
    assert al.max() < tol
    assert heading.max() < (1e-6 if disturbance == "none" else 0.2)
    assert max_u1 <= SPEED_MAX
    assert max_u2 <= YAW_MAX


@settings(max_examples=25, deadline=None)
@given(
    st.floats(-5.0, 5.0, **finite),
    st.floats(-5.0, 5.0, **finite),
    st.floats(-math.pi, math.pi, **finite),
    st.floats(-math.pi, math.pi, **finite),
    st.floats(0.3, 1.5, **finite),
    st.floats(0.0, 0.149, **finite),
    st.integers(0, 1000),
)
def test_property_any_pose_any_disturbance_below_eta(
    off: float,
    along: float,
    heading: float,
    direction: float,
    speed: float,
    bound: float,
    seed: int,
) -> None:
    pose = line_poses(direction, np.array([off]), np.array([along]), np.array([heading]))
    for kind in ("constant", "random"):
        final, ref, _, _ = run_track(pose, direction, speed, 400, kind, seed=seed, bound=bound)
        cross, al, _ = errors(final, ref, direction)
        # Steady error of the boundary-layer law: |X~| <= bound / (0.8 + eta / phi) < phi / 2.
        assert cross[0] < CTL.boundary_layer / 2
        assert al[0] < CTL.boundary_layer / 2


def _follow_line(
    pose: np.ndarray, direction: float, speed: float
) -> tuple[np.ndarray, Tracker, np.ndarray]:
    n = pose.shape[0]
    d = np.array([math.cos(direction), math.sin(direction)])
    tracker = Tracker(np.zeros((n, 2)), pose[:, 2].copy(), np.zeros(n, dtype=bool))
    v_d = np.tile(speed * d, (n, 1))
    rng = np.random.default_rng(11)
    u1 = np.zeros(n)
    for _ in range(400):
        u1, u2, tracker = follow(pose, tracker, v_d, DT, CTL, SPEED_MAX, YAW_MAX)
        assert np.all((u1 >= 0.0) & (u1 <= SPEED_MAX))
        assert np.all(np.abs(u2) <= YAW_MAX)
        pose = unicycle_step(pose, u1, u2, DT, disc_disturbance(rng, n, 0.1))
    return pose, tracker, u1


def test_follow_settles_on_its_reference_from_any_pose() -> None:
    """follow() integrates the reference from v_d (leashed while the vehicle turns): whatever
    the start, the vehicle ends on its reference, flying along v_d at its speed."""
    direction, speed = 0.9, 1.2
    off, head = np.meshgrid(
        np.linspace(-5.0, 5.0, 7), np.linspace(-math.pi, math.pi, 12, endpoint=False)
    )
    pose = line_poses(direction, off.ravel(), np.zeros(off.size), head.ravel())
    pose, tracker, u1 = _follow_line(pose, direction, speed)
    assert np.linalg.norm(pose[:, :2] - tracker.ref, axis=1).max() < 0.1
    assert np.abs(np.angle(np.exp(1j * (pose[:, 2] - direction)))).max() < 0.1
    np.testing.assert_allclose(u1, speed, atol=0.1)


def test_follow_tracks_the_line_itself_when_started_near_it_and_roughly_aligned() -> None:
    direction, speed = -2.2, 1.0
    d = np.array([math.cos(direction), math.sin(direction)])
    off, head = np.meshgrid(np.linspace(-1.0, 1.0, 5), direction + np.linspace(-0.8, 0.8, 5))
    pose = line_poses(direction, off.ravel(), np.zeros(off.size), head.ravel())
    pose, tracker, _ = _follow_line(pose, direction, speed)
    # The reference never hit the leash, so it is still the line through the origin ...
    np.testing.assert_allclose(tracker.ref[:, 0] * d[1] - tracker.ref[:, 1] * d[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(tracker.ref, np.tile(40.0 * speed * d, (off.size, 1)), atol=1e-9)
    # ... and the vehicles fly on it.
    assert np.abs(pose[:, 0] * d[1] - pose[:, 1] * d[0]).max() < 0.15
    assert np.linalg.norm(pose[:, :2] - tracker.ref, axis=1).max() < 0.15


def test_a_reference_too_fast_to_follow_stays_on_the_leash() -> None:
    pose = np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 2.0]])
    tracker = Tracker.at(pose)
    v_d = np.array([[6.0, 0.0], [0.0, -6.0]])  # faster than speed_max
    for _ in range(200):
        u1, u2, tracker = follow(pose, tracker, v_d, DT, CTL, SPEED_MAX, YAW_MAX)
        pose = unicycle_step(pose, u1, u2, DT)
        assert np.all(
            np.linalg.norm(tracker.ref - pose[:, :2], axis=1)
            <= CTL.leash + DT * 6.0 + DT * SPEED_MAX
        )
    # Flying flat out in the reference's direction.
    np.testing.assert_allclose(u1, SPEED_MAX)
    np.testing.assert_allclose(np.cos(pose[:, 2] - np.array([0.0, -math.pi / 2])), 1.0, atol=1e-3)


@settings(max_examples=150, deadline=None)
@given(
    st.tuples(
        st.floats(-50, 50, **finite),
        st.floats(-50, 50, **finite),
        st.floats(-math.pi, math.pi, **finite),
    ),
    st.tuples(st.floats(-50, 50, **finite), st.floats(-50, 50, **finite)),
    st.tuples(st.floats(-10, 10, **finite), st.floats(-10, 10, **finite)),
    st.floats(-4, 4, **finite),
    st.booleans(),
    st.floats(0.1, 5.0, **finite),
    st.floats(0.1, 3.0, **finite),
)
def test_inputs_always_within_vehicle_limits(
    pose: tuple[float, float, float],
    ref: tuple[float, float],
    v_d: tuple[float, float],
    theta_prev: float,
    primed: bool,
    speed_max: float,
    yaw_max: float,
) -> None:
    u1, u2, theta_d = track(
        np.array([pose]),
        np.array([ref]),
        np.array([v_d]),
        np.array([theta_prev]),
        np.array([primed]),
        DT,
        CTL,
        speed_max,
        yaw_max,
    )
    assert 0.0 <= u1[0] <= speed_max
    assert abs(u2[0]) <= yaw_max
    assert -math.pi <= theta_d[0] <= math.pi


@pytest.mark.parametrize("delta_deg", [90.0, -90.0, 89.9999, 90.0001, 180.0, 8.0, 8.5, 120.0])
def test_heading_error_near_90_degrees_is_guarded(delta_deg: float) -> None:
    """det G = cos^2 th~ = 0 at 90 degrees: no NaN or inf, and u1 tapers to zero past the guard."""
    v_d = np.array([[1.0, 0.0]])  # th_d = 0 with the reference on the vehicle
    pose = np.array([[0.0, 0.0, math.radians(delta_deg)]])
    u1, u2, theta_d = track(
        pose, pose[:, :2].copy(), v_d, np.zeros(1), np.zeros(1, bool), DT, CTL, SPEED_MAX, YAW_MAX
    )
    assert np.isfinite(u1[0])
    assert np.isfinite(u2[0])
    assert theta_d[0] == pytest.approx(0.0)
    c = math.cos(math.radians(delta_deg))
    if abs(delta_deg) <= 8.0:
        assert u1[0] == pytest.approx(1.0)  # inside the guard: u1 = ||G^-1 v|| cos th~ = ||v||
    else:
        # Past the guard, u1 = ||v|| cos th~ / cos(guard), zero when facing away.
        assert u1[0] == pytest.approx(max(0.0, c) / CTL.cos_min, abs=1e-9)
        assert u1[0] < 1.0
    # Heading error positive (left of desired) -> turn right, and vice versa: u2 = -k1 th~.
    th_err = math.remainder(math.radians(delta_deg), 2 * math.pi)
    assert u2[0] == pytest.approx(float(np.clip(-CTL.k1 * th_err, -YAW_MAX, YAW_MAX)))


def test_on_the_reference_and_aligned_the_controller_just_flies_v_d() -> None:
    pose = np.array([[3.0, -2.0, math.atan2(0.5, 1.2)]])
    v_d = np.array([[1.2, 0.5]])
    u1, u2, theta_d = track(
        pose,
        pose[:, :2].copy(),
        v_d,
        pose[:, 2].copy(),
        np.ones(1, bool),
        DT,
        CTL,
        SPEED_MAX,
        YAW_MAX,
    )
    assert u1[0] == pytest.approx(1.3)
    assert u2[0] == pytest.approx(0.0, abs=1e-12)
    assert theta_d[0] == pytest.approx(pose[0, 2])


def test_a_stationary_reference_on_the_vehicle_keeps_it_still() -> None:
    pose = np.array([[1.0, 1.0, 0.4]])
    tracker = Tracker.at(pose)
    for _ in range(20):
        u1, u2, tracker = follow(pose, tracker, np.zeros((1, 2)), DT, CTL, SPEED_MAX, YAW_MAX)
        pose = unicycle_step(pose, u1, u2, DT)
    np.testing.assert_allclose(pose, [[1.0, 1.0, 0.4]], atol=1e-12)


def test_leash_pulls_far_references_in_and_leaves_near_ones() -> None:
    pos = np.array([[0.0, 0.0], [0.0, 0.0]])
    ref = np.array([[10.0, 0.0], [1.0, 1.0]])
    out = leash(ref, pos, 2.0)
    np.testing.assert_allclose(out, [[2.0, 0.0], [1.0, 1.0]])


def test_per_agent_speed_limits() -> None:
    pose = np.zeros((2, 3))
    ref = np.array([[50.0, 0.0], [50.0, 0.0]])  # far ahead: w points along +x, large
    u1, _, _ = track(
        pose,
        ref,
        np.zeros((2, 2)),
        np.zeros(2),
        np.zeros(2, bool),
        DT,
        CTL,
        np.array([1.0, 2.0]),
        YAW_MAX,
    )
    np.testing.assert_allclose(u1, [1.0, 2.0])
