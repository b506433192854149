"""Laws of the unicycle plant, eqs. (1), (6)-(7), and the bounded disturbance of eq. (38)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.plant import disc_disturbance, disc_disturbances, unicycle_step

finite = {"allow_nan": False, "allow_infinity": False}
poses = st.lists(
    st.tuples(
        st.floats(-100, 100, **finite), st.floats(-100, 100, **finite), st.floats(-10, 10, **finite)
    ),
    min_size=1,
    max_size=8,
).map(lambda rows: np.array(rows, dtype=np.float64))


def _lateral(pose: np.ndarray, new: np.ndarray) -> np.ndarray:
    """Displacement component across the initial heading: the Pfaffian D(q) dq of Section II."""
    d = new[:, :2] - pose[:, :2]
    th = pose[:, 2]
    return np.sin(th) * d[:, 0] - np.cos(th) * d[:, 1]


@settings(max_examples=100, deadline=None)
@given(poses, st.data(), st.floats(0.01, 1.0, **finite))
def test_without_disturbance_the_motion_is_along_the_heading(
    pose: np.ndarray, data: st.DataObject, dt: float
) -> None:
    n = pose.shape[0]
    u1 = np.array(data.draw(st.lists(st.floats(0, 5, **finite), min_size=n, max_size=n)))
    u2 = np.array(data.draw(st.lists(st.floats(-3, 3, **finite), min_size=n, max_size=n)))
    new = unicycle_step(pose, u1, u2, dt)
    np.testing.assert_allclose(_lateral(pose, new), 0.0, atol=1e-9)
    # Forward distance is dt * u1 (nonnegative speed moves along +heading).
    d = new[:, :2] - pose[:, :2]
    forward = np.cos(pose[:, 2]) * d[:, 0] + np.sin(pose[:, 2]) * d[:, 1]
    np.testing.assert_allclose(forward, dt * u1, atol=1e-9)
    # Heading advances by dt * u2 modulo 2 pi and is wrapped.
    assert np.all(new[:, 2] >= -math.pi)
    assert np.all(new[:, 2] <= math.pi)
    turn = new[:, 2] - (pose[:, 2] + dt * u2)
    np.testing.assert_allclose(np.sin(turn), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.cos(turn), 1.0, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(poses, st.floats(0.0, 2.0, **finite), st.integers(0, 2**32 - 1))
def test_bounded_disturbance_moves_sideways_at_most_dt_b(
    pose: np.ndarray, bound: float, seed: int
) -> None:
    n = pose.shape[0]
    dt = 0.1
    rng = np.random.default_rng(seed)
    delta = disc_disturbance(rng, n, bound)
    u1 = rng.uniform(0.0, 3.0, n)
    u2 = rng.uniform(-2.0, 2.0, n)
    new = unicycle_step(pose, u1, u2, dt, delta)
    assert np.all(np.abs(_lateral(pose, new)) <= dt * bound + 1e-9)
    # The disturbance is exactly the difference from the undisturbed step.
    clean = unicycle_step(pose, u1, u2, dt)
    np.testing.assert_allclose(new[:, :2] - clean[:, :2], dt * delta, atol=1e-9)
    np.testing.assert_array_equal(new[:, 2], clean[:, 2])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 500), st.floats(0.0, 10.0, **finite))
def test_disc_disturbance_is_bounded_and_reproducible(seed: int, n: int, bound: float) -> None:
    a = disc_disturbance(np.random.default_rng(seed), n, bound)
    b = disc_disturbance(np.random.default_rng(seed), n, bound)
    assert a.shape == (n, 2)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.hypot(a[:, 0], a[:, 1]) <= bound * (1.0 + 1e-12))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.integers(0, 50), st.floats(0.0, 2.0))
def test_a_block_of_draws_is_the_same_as_a_draw_per_tick(
    seed: int, ticks: int, n: int, bound: float
) -> None:
    """What the simulator draws in blocks is what it would draw tick by tick, bit for bit."""
    rng = np.random.default_rng(seed)
    one_by_one = [disc_disturbance(rng, n, bound) for _ in range(ticks)]
    block = disc_disturbances(np.random.default_rng(seed), ticks, n, bound)
    assert block.shape == (ticks, n, 2)
    np.testing.assert_array_equal(block, np.array(one_by_one).reshape(ticks, n, 2))


def test_disc_disturbance_fills_the_disc_uniformly() -> None:
    """Uniform in the disc: P(|D| <= b/2) = 1/4, mean zero, every direction represented."""
    b = 0.5
    d = disc_disturbance(np.random.default_rng(7), 20000, b)
    r = np.hypot(d[:, 0], d[:, 1])
    assert np.mean(r <= b / 2) == pytest.approx(0.25, abs=0.02)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=0.01)
    assert r.max() > 0.99 * b
    quadrant = (d[:, 0] > 0).astype(int) * 2 + (d[:, 1] > 0).astype(int)
    counts = np.bincount(quadrant, minlength=4) / d.shape[0]
    np.testing.assert_allclose(counts, 0.25, atol=0.02)


def test_disc_disturbance_differs_between_seeds_and_is_zero_without_bound() -> None:
    a = disc_disturbance(np.random.default_rng(1), 10, 1.0)
    b = disc_disturbance(np.random.default_rng(2), 10, 1.0)
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(disc_disturbance(np.random.default_rng(1), 5, 0.0), 0.0)


def test_zero_inputs_leave_the_pose_in_place() -> None:
    pose = np.array([[1.0, -2.0, 0.3], [5.0, 5.0, -3.0]])
    new = unicycle_step(pose, np.zeros(2), np.zeros(2), 0.1)
    np.testing.assert_allclose(new, pose)


def test_a_full_circle_returns_home() -> None:
    """Constant u1, u2: the Euler polygon closes after 2 pi / (u2 dt) steps (a regular polygon)."""
    dt, u1, u2 = 0.1, 1.0, 2.0 * math.pi / 100 / 0.1  # 100 steps per turn
    pose = np.array([[3.0, 4.0, 0.5]])
    for _ in range(100):
        pose = unicycle_step(pose, np.array([u1]), np.array([u2]), dt)
    np.testing.assert_allclose(pose[0, :2], [3.0, 4.0], atol=1e-9)
    assert math.cos(pose[0, 2] - 0.5) == pytest.approx(1.0)
