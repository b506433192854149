"""The separation/cohesion potential delta of eq. (16) and the spacing band of eq. (15)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.coherence import body_separation, in_spacing_band, spacing_potential
from swarmd.core.neighbours import radius_graph


def delta(
    pos: np.ndarray, r: float, social: float, comm: float | None = None, cohesion: float = 1.0
) -> np.ndarray:
    g = radius_graph(pos, social if comm is None else comm)
    return spacing_potential(g, r, social, cohesion)


@pytest.mark.parametrize("angle", [0.0, 0.7, 2.0, -2.5])
def test_two_uavs_exactly_r_apart_feel_nothing(angle: float) -> None:
    r = 4.0
    pos = np.array([[1.0, 2.0], [1.0 + r * math.cos(angle), 2.0 + r * math.sin(angle)]])
    np.testing.assert_allclose(delta(pos, r, 10.0), 0.0, atol=1e-12)


@pytest.mark.parametrize("d", [0.5, 2.0, 3.9, 4.1, 6.0, 9.0])
def test_pair_is_pulled_together_when_far_and_pushed_apart_when_close(d: float) -> None:
    r = 4.0
    pos = np.array([[0.0, 0.0], [d * 0.6, d * 0.8]])
    out = delta(pos, r, 10.0)
    to_other = pos[1] - pos[0]
    along = out[0] @ to_other / d
    # Toward the neighbour (positive) when farther than r, away (negative) when closer.
    assert math.copysign(1.0, along) == math.copysign(1.0, d - r)
    # Magnitude is |d - r| (a unit spring with one neighbour), directed along the pair.
    assert abs(along) == pytest.approx(abs(d - r))
    np.testing.assert_allclose(np.linalg.norm(out[0]), abs(d - r))
    # Newton's third law for a pair.
    np.testing.assert_allclose(out[0], -out[1])


def test_hand_computed_three_uav_configuration() -> None:
    # (0,0), (3,0), (0,5) with r = 4, everybody a social neighbour of everybody.
    pos = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 5.0]])
    out = delta(pos, 4.0, 10.0)
    # UAV 0: 1/2 [ (1 - 4/3)(3, 0) + (1 - 4/5)(0, 5) ] = 1/2 [(-1, 0) + (0, 1)].
    np.testing.assert_allclose(out[0], [-0.5, 0.5])
    # UAV 1: neighbours at (-3, 0) (d = 3) and (-3, 5) (d = sqrt 34).
    s34 = math.sqrt(34.0)
    np.testing.assert_allclose(
        out[1], 0.5 * (np.array([1.0, 0.0]) + (1.0 - 4.0 / s34) * np.array([-3.0, 5.0]))
    )
    # UAV 2: neighbours at (0, -5) (d = 5) and (3, -5) (d = sqrt 34).
    np.testing.assert_allclose(
        out[2], 0.5 * (np.array([0.0, -1.0]) + (1.0 - 4.0 / s34) * np.array([3.0, -5.0]))
    )


def test_cohesion_scales_only_the_attractive_half() -> None:
    pos = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 5.0]])
    full = delta(pos, 4.0, 10.0, cohesion=1.0)
    half = delta(pos, 4.0, 10.0, cohesion=0.5)
    # UAV 0: repelled by 1 (d = 3 < r), attracted by 2 (d = 5 > r) at half weight.
    np.testing.assert_allclose(full[0], [-0.5, 0.5])
    np.testing.assert_allclose(half[0], [-0.5, 0.25])
    # A purely repulsive pair is unchanged by the cohesion weight.
    close = np.array([[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_allclose(delta(close, 4.0, 10.0, cohesion=0.3), delta(close, 4.0, 10.0))
    # A purely attractive pair is scaled exactly.
    far = np.array([[0.0, 0.0], [7.0, 0.0]])
    np.testing.assert_allclose(
        delta(far, 4.0, 10.0, cohesion=0.3), 0.3 * delta(far, 4.0, 10.0), atol=1e-12
    )


def test_social_range_limits_the_neighbourhood() -> None:
    # The third UAV is within the comm range but outside the social range of UAV 0.
    pos = np.array([[0.0, 0.0], [3.0, 0.0], [8.0, 0.0]])
    out = delta(pos, 4.0, social=5.5, comm=20.0)
    np.testing.assert_allclose(out[0], [-1.0, 0.0])  # only UAV 1 counts, divisor 1
    # UAV 1: (1 - 4/3)(-3,0) = (1,0) and (1 - 4/5)(5,0) = (1,0): average (1, 0).
    np.testing.assert_allclose(out[1], [1.0, 0.0])


@pytest.mark.parametrize(("k", "radius"), [(3, 2.0), (4, 3.0), (6, 4.0), (7, 5.0), (8, 2.5)])
def test_regular_polygon_is_symmetric(k: int, radius: float) -> None:
    ang = 2.0 * math.pi * np.arange(k) / k + 0.3
    centre = np.array([10.0, -4.0])
    pos = centre + radius * np.stack((np.cos(ang), np.sin(ang)), axis=1)
    out = delta(pos, 4.0, 100.0)
    # Every delta is radial (parallel to its position from the centre), all of equal length,
    # and they cancel.
    rel = pos - centre
    np.testing.assert_allclose(rel[:, 0] * out[:, 1] - rel[:, 1] * out[:, 0], 0.0, atol=1e-9)
    norms = np.linalg.norm(out, axis=1)
    np.testing.assert_allclose(norms, norms[0], atol=1e-9)
    np.testing.assert_allclose(out.sum(axis=0), 0.0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 25), st.integers(0, 2**32 - 1), st.floats(0.2, 1.0, allow_nan=False))
def test_delta_is_bounded_and_finite(n: int, seed: int, c: float) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, 12.0, (n, 2))
    pos[rng.random(n) < 0.1] = pos[0]  # some coincident UAVs
    r, social = 4.0, 6.0
    out = delta(pos, r, social, comm=15.0, cohesion=c)
    assert np.all(np.isfinite(out))
    dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    for k in range(n):
        nb = [d for m, d in enumerate(dist[k]) if m != k and d <= social]
        far = [d for m, d in enumerate(dist[k]) if m != k and social < d <= 15.0]
        if not nb and not far:
            np.testing.assert_array_equal(out[k], 0.0)
        elif not nb:
            # Alone in its social range: the springs to its communication neighbours, each
            # attractive (d > social > r) and of length d - r.
            assert 0.0 < np.linalg.norm(out[k]) <= max(d - r for d in far) + 1e-9
        else:
            # An average of springs each of length at most |d - r|.
            assert np.linalg.norm(out[k]) <= max(abs(d - r) for d in nb) + 1e-9


def test_all_in_one_clique_sums_to_zero() -> None:
    """Equal degrees everywhere: the antisymmetric pair forces cancel in the sum."""
    rng = np.random.default_rng(3)
    pos = rng.uniform(0.0, 3.0, (7, 2))
    out = delta(pos, 4.0, 10.0)
    np.testing.assert_allclose(out.sum(axis=0), 0.0, atol=1e-12)


def test_isolated_and_coincident_uavs_get_finite_values() -> None:
    pos = np.array([[0.0, 0.0], [0.0, 0.0], [100.0, 100.0]])
    out = delta(pos, 4.0, 5.0)
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out[2], 0.0)


def test_spacing_band_of_eq_15() -> None:
    nearest = np.array([3.4, 3.5, 4.0, 4.5, 4.6, np.inf])
    np.testing.assert_array_equal(
        in_spacing_band(nearest, 4.0, 0.5), [False, True, True, True, False, False]
    )


@settings(max_examples=80, deadline=None)
@given(
    st.integers(1, 20),
    st.integers(0, 2**32 - 1),
    st.floats(0.5, 6.0, allow_nan=False),
)
def test_a_body_repels_within_r_by_the_neighbours_spring_and_never_attracts(
    n: int, seed: int, r: float
) -> None:
    """One body: within r each UAV gets eq. (16)'s spring to it whole, (d - r) u, pointing away
    from it; at r and beyond nothing (a body never pulls)."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-2.0 * r, 2.0 * r, (n, 2))
    body = rng.uniform(-r, r, (1, 2))
    out = body_separation(pos, body, r)
    offset = body[0] - pos
    d = np.linalg.norm(offset, axis=1)
    for k in range(n):
        if d[k] >= r or d[k] <= 1e-9:
            np.testing.assert_array_equal(out[k], 0.0)
        else:
            np.testing.assert_allclose(out[k], (d[k] - r) * offset[k] / d[k], atol=1e-12)
            assert out[k] @ offset[k] < 0.0
    # Two UAVs alone, one flown and one a body: the same push as between neighbours.
    pair = np.array([[0.0, 0.0], [0.3 * r, 0.4 * r]])
    np.testing.assert_allclose(
        body_separation(pair[:1], pair[1:], r)[0], delta(pair, r, 2.0 * r)[0], atol=1e-12
    )


def test_bodies_add_up_and_no_body_adds_nothing() -> None:
    pos = np.array([[0.0, 0.0], [10.0, 0.0]])
    bodies = np.array([[1.0, 0.0], [0.0, -2.0]])
    np.testing.assert_allclose(body_separation(pos, bodies, 4.0)[0], [-3.0, 2.0])
    np.testing.assert_array_equal(body_separation(pos, bodies, 4.0)[1], 0.0)
    np.testing.assert_array_equal(body_separation(pos, np.zeros((0, 2)), 4.0), 0.0)
