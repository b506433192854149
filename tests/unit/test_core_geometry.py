"""Laws of the vector helpers (Section II-A): wrap_angle, unit, perp, cross2, saturate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.geometry import norm, saturate, unit, wrap_angle
from tests.oracle.geometry import (  # the oracle's, no longer the product's
    cross2,
    heading_vector,
    perp,
)

angles = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
coords = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
vectors = st.tuples(coords, coords).map(lambda t: np.array(t, dtype=np.float64))


@settings(max_examples=200, deadline=None)
@given(angles)
def test_wrap_angle_lands_in_closed_interval_and_keeps_the_angle(a: float) -> None:
    w = float(wrap_angle(a))
    assert -math.pi <= w <= math.pi
    # Same angle modulo 2 pi: compare on the circle, independent of how the wrap is computed.
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)
    # (w - a) / 2 pi is an integer.
    turns = (w - a) / (2.0 * math.pi)
    assert turns == pytest.approx(round(turns), abs=1e-9)


def test_wrap_angle_known_values_and_half_open_end() -> None:
    a = np.array([0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 1.5 * math.pi, 7.0])
    expected = np.array(
        [0.0, math.pi, math.pi, math.pi, math.pi, -0.5 * math.pi, 7.0 - 2 * math.pi]
    )
    np.testing.assert_allclose(wrap_angle(a), expected, atol=1e-12)
    # Inside the interval the value is returned unchanged (up to rounding).
    inside = np.linspace(-math.pi + 1e-6, math.pi, 101)
    np.testing.assert_allclose(wrap_angle(inside), inside, atol=1e-12)


def test_wrap_angle_never_returns_minus_pi() -> None:
    a = np.nextafter(math.pi, 4.0)  # 3.1415926535897936, one ulp above pi
    assert float(wrap_angle(a)) > -math.pi


@settings(max_examples=200, deadline=None)
@given(vectors)
def test_unit_has_norm_one_or_zero_and_keeps_direction(v: np.ndarray) -> None:
    u = unit(v[None, :])[0]
    n = math.hypot(v[0], v[1])
    if n > 1e-9:
        assert math.hypot(u[0], u[1]) == pytest.approx(1.0, abs=1e-12)
        # Same direction: parallel (zero cross product) and positively aligned.
        assert float(cross2(u, v)) == pytest.approx(0.0, abs=1e-9 * max(1.0, n))
        assert float(u @ v) > 0.0
    else:
        np.testing.assert_array_equal(u, 0.0)


def test_unit_of_zero_is_zero_not_nan() -> None:
    out = unit(np.zeros((3, 2)))
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out, 0.0)


@settings(max_examples=200, deadline=None)
@given(vectors)
def test_perp_is_a_counter_clockwise_quarter_turn(v: np.ndarray) -> None:
    p = perp(v[None, :])[0]
    # A rotation by +90 degrees as a matrix product, computed independently.
    rot = np.array([[0.0, -1.0], [1.0, 0.0]])
    np.testing.assert_allclose(p, rot @ v, atol=0.0)
    assert float(p @ v) == pytest.approx(0.0, abs=1e-9)
    assert float(norm(p)) == pytest.approx(float(norm(v)))
    # Counter-clockwise: v x perp(v) = ||v||^2 >= 0.
    assert float(cross2(v, p)) == pytest.approx(float(v @ v))
    # Four quarter turns are the identity.
    np.testing.assert_allclose(perp(perp(perp(perp(v)))), v)


def test_perp_of_east_is_north() -> None:
    np.testing.assert_array_equal(perp(np.array([[1.0, 0.0]])), [[0.0, 1.0]])


@settings(max_examples=200, deadline=None)
@given(vectors, st.floats(0.0, 100.0, allow_nan=False))
def test_saturate_caps_the_norm_and_keeps_direction(v: np.ndarray, v_max: float) -> None:
    s = saturate(v[None, :], v_max)[0]
    n = math.hypot(v[0], v[1])
    assert math.hypot(s[0], s[1]) <= v_max * (1.0 + 1e-12) + 1e-9
    if n <= v_max:
        # Short vectors pass unchanged, up to the last bit where the core's norm and
        # math.hypot round a norm equal to v_max to different sides.
        np.testing.assert_allclose(s, v, rtol=1e-14, atol=0.0)
    elif n > 1e-6:
        assert math.hypot(s[0], s[1]) == pytest.approx(v_max, rel=1e-9, abs=1e-12)
        if v_max > 1e-6:
            # Same direction: s / ||s|| equals v / ||v||.
            np.testing.assert_allclose(s / math.hypot(*s), v / n, atol=1e-9)


def test_saturate_per_row_limits() -> None:
    v = np.array([[3.0, 4.0], [3.0, 4.0], [0.3, 0.4]])
    out = saturate(v, np.array([1.0, 10.0, 1.0]))
    np.testing.assert_allclose(out, [[0.6, 0.8], [3.0, 4.0], [0.3, 0.4]])


@settings(max_examples=100, deadline=None)
@given(angles)
def test_heading_vector_is_the_unit_vector_at_the_heading(a: float) -> None:
    h = heading_vector(np.array([a]))[0]
    assert float(norm(h)) == pytest.approx(1.0)
    # Its polar angle is a, modulo 2 pi.
    assert math.remainder(math.atan2(h[1], h[0]) - a, 2.0 * math.pi) == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(vectors, vectors)
def test_cross2_sign_says_left_or_right(a: np.ndarray, b: np.ndarray) -> None:
    # Independent: z of the 3-D cross product, numpy's own.
    z = np.cross(np.append(a, 0.0), np.append(b, 0.0))[2]
    assert float(cross2(a, b)) == pytest.approx(float(z), rel=1e-12, abs=1e-9)
