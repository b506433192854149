"""Algorithm 1 (fish behaviour) by zone of Fig. 6, eqs. (8)-(10)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.fish import ZONE_I, ZONE_II_III, ZONE_IV, fish_velocity, nearest_threat, zones

R_P = 6.0
finite = {"allow_nan": False, "allow_infinity": False}


def polar(d: float, a: float) -> np.ndarray:
    return np.array([d * math.cos(a), d * math.sin(a)])


def one(
    uav: np.ndarray,
    pred: np.ndarray,
    pred_vel: np.ndarray,
    target: np.ndarray,
    sensing: float = 100.0,
) -> tuple[int, np.ndarray]:
    pos = uav[None, :]
    threat = nearest_threat(pos, pred[None, None, :], np.ones((1, 1), dtype=bool), sensing)
    va = fish_velocity(pos, target[None, :], threat, pred_vel[None, :], R_P)
    return int(zones(threat, R_P)[0]), va[0]


@pytest.mark.parametrize(
    ("d", "zone"),
    [
        (0.0, ZONE_IV),
        (3.0, ZONE_IV),
        (6.0, ZONE_IV),
        (6.01, ZONE_II_III),
        (9.0, ZONE_II_III),
        (12.0, ZONE_II_III),
        (12.01, ZONE_I),
        (50.0, ZONE_I),
    ],
)
def test_zone_is_set_by_distance_to_nearest_predator(d: float, zone: int) -> None:
    pred = np.array([5.0, -3.0])
    z, _ = one(pred + polar(d, 1.1), pred, np.zeros(2), np.array([100.0, 100.0]))
    assert z == zone


def each(preds: np.ndarray, n: int = 2) -> np.ndarray:
    """Every UAV's estimates the same (n, P, 2)."""
    return np.ascontiguousarray(np.broadcast_to(preds, (n, *preds.shape)))


def test_nearest_of_several_predators_decides_and_unseen_ones_are_ignored() -> None:
    pos = np.array([[0.0, 0.0], [30.0, 0.0]])
    preds = each(np.array([[0.0, 5.0], [0.0, 9.0], [30.0, 2.0]]))
    seen = each(np.array([True, True, False]))
    t = nearest_threat(pos, preds, seen, 100.0)
    np.testing.assert_array_equal(t.index, [0, 0])  # UAV 1's nearest (index 2) is not seen
    np.testing.assert_allclose(t.dist, [5.0, math.hypot(30.0, 5.0)])
    np.testing.assert_allclose(t.offset, [[0.0, -5.0], [30.0, -5.0]])
    # Once seen, the close predator is the threat.
    t2 = nearest_threat(pos, preds, np.ones((2, 3), dtype=bool), 100.0)
    np.testing.assert_array_equal(t2.index, [0, 2])
    # Each UAV acts on its own estimates: UAV 1 placing predator 2 far away is not threatened.
    own = preds.copy()
    own[1, 2] = [300.0, 0.0]
    t4 = nearest_threat(pos, own, np.ones((2, 3), dtype=bool), 100.0)
    np.testing.assert_array_equal(t4.index, [0, 0])
    # With a short sensing range nobody is sensed: index -1, distance inf, zone I.
    t3 = nearest_threat(pos, preds, np.ones((2, 3), dtype=bool), 1.0)
    np.testing.assert_array_equal(t3.index, [-1, -1])
    assert np.all(np.isinf(t3.dist))


@settings(max_examples=100, deadline=None)
@given(
    st.floats(12.001, 200.0, **finite),
    st.floats(-math.pi, math.pi, **finite),
    st.tuples(st.floats(-100, 100, **finite), st.floats(-100, 100, **finite)),
)
def test_zone_i_goes_straight_to_the_target(
    d: float, a: float, target: tuple[float, float]
) -> None:
    uav = np.array([1.0, 2.0])
    tgt = np.array(target)
    z, va = one(uav, uav - polar(d, a), np.array([1.0, 0.0]), tgt)
    assert z == ZONE_I
    to = tgt - uav
    if np.linalg.norm(to) > 1e-6:
        np.testing.assert_allclose(va, to / np.linalg.norm(to), atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    # Up to just inside r_p = 6: a distance of exactly r_p, rebuilt from polar coordinates,
    # lands a rounding error either side of the zone boundary.
    st.floats(0.01, 6.0 - 1e-9, **finite),
    st.floats(-math.pi, math.pi, **finite),
    st.floats(-math.pi, math.pi, **finite),
)
def test_zone_iv_flees_radially_harder_when_closer(d: float, a: float, course: float) -> None:
    pred = np.array([-4.0, 7.0])
    uav = pred + polar(d, a)
    z, va = one(uav, pred, polar(2.0, course), np.array([100.0, 0.0]))
    assert z == ZONE_IV
    away = (uav - pred) / d
    # Directly away from the predator, with magnitude r_p - d (eq. 10).
    np.testing.assert_allclose(va, away * (R_P - d), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(6.001, 11.999, **finite),
    st.floats(-math.pi, math.pi, **finite),
    st.floats(-math.pi, math.pi, **finite),
)
def test_zones_ii_iii_sidestep_perpendicular_and_against_the_predators_course(
    d: float, a: float, course: float
) -> None:
    pred = np.array([3.0, 3.0])
    uav = pred + polar(d, a)
    c = polar(1.0, course)  # predator's course (finite difference direction)
    z, va = one(uav, pred, 1.7 * c, np.array([100.0, 0.0]))
    assert z == ZONE_II_III
    offset = uav - pred
    assert np.linalg.norm(va) == pytest.approx(1.0)
    assert float(va @ offset) == pytest.approx(0.0, abs=1e-9)  # perpendicular to the line
    lateral = c[0] * offset[1] - c[1] * offset[0]  # > 0: UAV left of the predator's course
    if abs(lateral) > 1e-6:
        # c1 = sign(offset . c-perp) picks the rotation that swims toward the predator's tail:
        # never along its course (the fish "fountain").
        assert float(va @ c) <= 1e-9
        va_lat = c[0] * va[1] - c[1] * va[0]
        if float(offset @ c) > 1e-6:
            # Ahead of the predator: the sidestep opens the gap to its line of approach.
            assert math.copysign(1.0, va_lat) == math.copysign(1.0, lateral)
        elif float(offset @ c) < -1e-6:
            # Behind it: the UAV closes on the wake the predator leaves (fish.py's reading).
            assert math.copysign(1.0, va_lat) == -math.copysign(1.0, lateral)


def test_zones_ii_iii_hand_cases() -> None:
    east = np.array([1.0, 0.0])
    # Predator at the origin heading east, UAV ahead-left at (5, 5): c1 = +1, perp(5,5) = (-5,5).
    _, va = one(np.array([5.0, 5.0]), np.zeros(2), east, np.array([100.0, 0.0]))
    np.testing.assert_allclose(va, [-math.sqrt(0.5), math.sqrt(0.5)])
    # Mirror image: ahead-right (5, -5) goes to (-1, -1)/sqrt 2.
    _, va = one(np.array([5.0, -5.0]), np.zeros(2), east, np.array([100.0, 0.0]))
    np.testing.assert_allclose(va, [-math.sqrt(0.5), -math.sqrt(0.5)])
    # A predator that has not moved: c1 = +1, the counter-clockwise perpendicular.
    _, va = one(np.array([8.0, 0.0]), np.zeros(2), np.zeros(2), np.array([100.0, 0.0]))
    np.testing.assert_allclose(va, [0.0, 1.0])


@pytest.mark.parametrize("d", [3.0, 9.0])
def test_predator_beyond_sensing_range_is_ignored(d: float) -> None:
    uav = np.array([0.0, 0.0])
    target = np.array([10.0, 0.0])
    z, va = one(uav, np.array([d, 0.0]), np.zeros(2), target, sensing=d - 0.5)
    assert z == ZONE_I
    np.testing.assert_allclose(va, [1.0, 0.0])
    # The same predator within range changes the behaviour.
    z2, va2 = one(uav, np.array([d, 0.0]), np.zeros(2), target, sensing=d + 0.5)
    assert z2 != ZONE_I
    assert not np.allclose(va2, [1.0, 0.0])


def test_no_predators_at_all_means_forage() -> None:
    pos = np.array([[0.0, 0.0], [5.0, 5.0]])
    t = nearest_threat(pos, np.zeros((2, 0, 2)), np.zeros((2, 0), dtype=bool), 50.0)
    np.testing.assert_array_equal(zones(t, R_P), ZONE_I)
    va = fish_velocity(pos, each(np.array([10.0, 0.0])), t, np.zeros((2, 2)), R_P)
    np.testing.assert_allclose(va, [[1.0, 0.0], [math.sqrt(0.5), -math.sqrt(0.5)]])
