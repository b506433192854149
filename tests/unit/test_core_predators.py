"""Predators, Algorithm 3 and eqs. (25)-(29) under Assumption 1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.modes import PredatorMode
from swarmd.core.params import PredatorParams, one
from swarmd.core.predators import (
    assign_prey,
    predator_modes,
    predator_velocity,
    prey_distances,
    separation,
    target_distances,
    zone_repulsion,
)

finite = {"allow_nan": False, "allow_infinity": False}


def params(p: int, **kw: float) -> PredatorParams:
    base = {
        "R_ps": 15.0,
        "r_pp": 6.0,
        "r_ft": 12.0,
        "guard": 1.5,
        "gamma3": 1.0,
        "gamma4": 1.0,
        "gamma5": 2.0,
    }
    base.update(kw)
    return PredatorParams(v_max=np.linspace(2.0, 2.4, p), yaw_rate_max=2.0, **base)


def nearest(dist: np.ndarray, hunting: np.ndarray, kept: np.ndarray, R_ps: float) -> np.ndarray:
    """Eq. (27) as the paper has it: `assign_prey` ranking free prey by the predator's distance."""
    return assign_prey(dist, hunting, kept, R_ps, np.zeros(dist.shape[1]), False)


def assign(pred: np.ndarray, hunting: np.ndarray, prey_pos: np.ndarray) -> np.ndarray:
    """Eq. (27) from the positions: `assign_prey` on this tick's distances, nobody pursued yet."""
    kept = np.full(pred.shape[0], -1, dtype=np.int64)
    return nearest(prey_distances(pred, prey_pos), np.asarray(hunting, bool), kept, np.inf)


def modes_of(
    pred: np.ndarray,
    prev: np.ndarray,
    home: np.ndarray,
    prey_pos: np.ndarray,
    R_ps: float,
    territory: float,
) -> np.ndarray:
    """`predator_modes` on this tick's distances."""
    prev = np.asarray(prev, dtype=np.int64)
    return predator_modes(pred, prev, home, prey_distances(pred, prey_pos), R_ps, territory)


def velocity(
    pred: np.ndarray,
    mode: np.ndarray,
    prey: np.ndarray,
    prey_pos: np.ndarray,
    target: np.ndarray,
    home: np.ndarray,
    p: PredatorParams,
) -> np.ndarray:
    """Eq. (29) with the predators' record and their speed limits."""
    mode, prey = np.asarray(mode, dtype=np.int64), np.asarray(prey, dtype=np.int64)
    return predator_velocity(pred, mode, prey, prey_pos, target, home, one(p), p.v_max)


scenes = st.tuples(st.integers(1, 5), st.integers(0, 30), st.integers(0, 2**32 - 1))


@settings(max_examples=150, deadline=None)
@given(scenes)
def test_assignment_laws(scene: tuple[int, int, int]) -> None:
    n_pred, n_prey, seed = scene
    rng = np.random.default_rng(seed)
    pred = rng.uniform(0.0, 50.0, (n_pred, 2))
    prey_pos = rng.uniform(0.0, 50.0, (n_prey, 2))
    hunting = rng.random(n_pred) < 0.8
    prey = assign(pred, hunting, prey_pos)
    assert prey.shape == (n_pred,)
    taken = prey[prey >= 0]
    assert taken.size == np.unique(taken).size  # Assumption 1: never two on one prey
    assert np.all(prey[~hunting] == -1)  # only hunting predators hunt
    assert np.all(prey < n_prey)
    # Everyone hunting gets a prey when there are enough; otherwise every prey is taken.
    assert taken.size == min(int(hunting.sum()), n_prey)
    if hunting.any() and n_prey:
        d = np.linalg.norm(pred[:, None, :] - prey_pos[None, :, :], axis=2)
        d_h = np.where(hunting[:, None], d, np.inf)
        p, q = np.unravel_index(np.argmin(d_h), d_h.shape)
        assert prey[p] == q  # the nearest predator-prey pair goes together
        # No blocking pair (greedy by distance is stable): a predator that prefers another prey
        # lost it to a predator at least as close to it.
        owner = {int(q_): int(p_) for p_, q_ in enumerate(prey) if q_ >= 0}
        for a in np.flatnonzero(hunting):
            mine = d[a, prey[a]] if prey[a] >= 0 else np.inf
            for b in range(n_prey):
                if d[a, b] < mine:
                    assert b in owner
                    assert d[owner[b], b] <= d[a, b]


@settings(max_examples=150, deadline=None)
@given(scenes, st.floats(3.0, 60.0))
def test_prey_priority_takes_the_free_prey_closest_to_the_target(
    scene: tuple[int, int, int], R_ps: float
) -> None:
    """Section VIII's prey priority: a predator that is not keeping its prey takes, among the
    free prey within R_ps, one closest to the target; a prey two predators want goes to the
    closer; a predator with no free prey within R_ps takes none. Keepers keep as before."""
    n_pred, n_prey, seed = scene
    rng = np.random.default_rng(seed)
    pred = rng.uniform(0.0, 50.0, (n_pred, 2))
    prey_pos = rng.uniform(0.0, 50.0, (n_prey, 2))
    target = rng.uniform(0.0, 50.0, 2)
    hunting = rng.random(n_pred) < 0.8
    kept = rng.integers(-1, max(n_prey, 1), n_pred).astype(np.int64)
    dist = prey_distances(pred, prey_pos)
    to_target = target_distances(prey_pos, target)
    np.testing.assert_allclose(to_target, np.linalg.norm(prey_pos - target, axis=1))
    prey = assign_prey(dist, hunting, kept, R_ps, to_target, True)
    taken = prey[prey >= 0]
    assert taken.size == np.unique(taken).size  # Assumption 1: never two on one prey
    assert np.all(prey[~hunting] == -1)
    # The keepers: hunting, their prey still within R_ps, the closest of those claiming it.
    claim = np.array(
        [hunting[a] and 0 <= kept[a] < n_prey and dist[a, kept[a]] <= R_ps for a in range(n_pred)],
        dtype=bool,
    )
    keeper = np.zeros(n_pred, bool)
    for q in set(kept[claim].tolist()):
        rivals = [a for a in np.flatnonzero(claim) if kept[a] == q]
        keeper[min(rivals, key=lambda a: dist[a, q])] = True
    np.testing.assert_array_equal(prey[keeper], kept[keeper])
    owner = {int(q): int(p) for p, q in enumerate(prey) if q >= 0}
    for a in np.flatnonzero(hunting & ~keeper):
        if prey[a] >= 0:
            assert dist[a, prey[a]] <= R_ps  # only a prey it senses
        mine = to_target[prey[a]] if prey[a] >= 0 else np.inf
        for b in np.flatnonzero(dist[a] <= R_ps):
            if to_target[b] < mine:  # a better prey in range was not free, or went to a closer one
                assert b in owner
                c = owner[b]
                assert keeper[c] or dist[c, b] <= dist[a, b]


def test_prey_priority_prefers_the_prey_nearer_the_target_to_the_nearer_prey() -> None:
    pred = np.array([[0.0, 0.0], [20.0, 0.0]])
    prey_pos = np.array([[2.0, 0.0], [8.0, 0.0], [30.0, 0.0]])
    target = np.array([12.0, 0.0])
    dist, to_target = prey_distances(pred, prey_pos), target_distances(prey_pos, target)
    both, free = np.array([True, True]), np.array([-1, -1])
    np.testing.assert_array_equal(nearest(dist, both, free, 15.0), [0, 2])
    # Both want prey 1 (4 m from the target); predator 0 is the closer (8 m vs 12 m). Predator
    # 1 then takes the next in its range by distance to the target: prey 2 (18 m).
    np.testing.assert_array_equal(assign_prey(dist, both, free, 15.0, to_target, True), [1, 2])
    # With R_ps = 9 predator 1 senses no prey (12 m and 10 m away): it takes none.
    np.testing.assert_array_equal(assign_prey(dist, both, free, 9.0, to_target, True), [1, -1])
    # A keeper keeps its prey under either ranking.
    np.testing.assert_array_equal(
        assign_prey(dist, both, np.array([0, -1]), 15.0, to_target, True), [0, 1]
    )


@settings(max_examples=100, deadline=None)
@given(scenes)
def test_nearest_ignores_the_target(scene: tuple[int, int, int]) -> None:
    """The paper's law (the default) does not depend on where the target is."""
    n_pred, n_prey, seed = scene
    rng = np.random.default_rng(seed)
    dist = prey_distances(rng.uniform(0, 50, (n_pred, 2)), rng.uniform(0, 50, (n_prey, 2)))
    hunting = rng.random(n_pred) < 0.8
    kept = rng.integers(-1, max(n_prey, 1), n_pred).astype(np.int64)
    got = assign_prey(dist, hunting, kept, 20.0, rng.uniform(0, 50, n_prey), False)
    np.testing.assert_array_equal(got, nearest(dist, hunting, kept, 20.0))


def test_assignment_resolves_a_conflict_by_distance() -> None:
    pred = np.array([[0.0, 0.0], [3.0, 0.0]])
    prey_pos = np.array([[4.0, 0.0], [-10.0, 0.0]])
    # Both predators' nearest prey is 0; predator 1 is closer to it, predator 0 takes prey 1.
    np.testing.assert_array_equal(assign(pred, np.array([True, True]), prey_pos), [1, 0])
    np.testing.assert_array_equal(assign(pred, np.array([True, False]), prey_pos), [0, -1])
    np.testing.assert_array_equal(assign(pred, np.array([True, True]), prey_pos[:1]), [-1, 0])
    np.testing.assert_array_equal(assign(pred, np.array([True, True]), np.zeros((0, 2))), [-1, -1])


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_velocity_never_points_into_the_no_go_zone_near_it(n_pred: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = params(n_pred)
    target = np.array([30.0, 30.0])
    # Predators around the target, many inside r_ft + guard, prey on all sides (some across).
    ang = rng.uniform(-math.pi, math.pi, n_pred)
    rad = rng.uniform(0.5, 20.0, n_pred)
    pred = target + rad[:, None] * np.stack((np.cos(ang), np.sin(ang)), axis=1)
    prey_pos = target + rng.uniform(-30.0, 30.0, (rng.integers(0, 10), 2))
    home = pred + rng.normal(0.0, 10.0, pred.shape)
    mode = rng.choice(
        [PredatorMode.IDLE, PredatorMode.HUNTING, PredatorMode.RETURNING], n_pred
    ).astype(np.int64)
    prey = assign(pred, mode == PredatorMode.HUNTING, prey_pos)
    v = velocity(pred, mode, prey, prey_pos, target, home, p)
    assert np.all(np.isfinite(v))
    assert np.all(np.linalg.norm(v, axis=1) <= p.v_max * (1 + 1e-12))
    out = pred - target
    dist = np.linalg.norm(out, axis=1)
    near = dist < p.r_ft + p.guard
    radial = np.einsum("pi,pi->p", v, out) / dist
    assert np.all(radial[near] >= -1e-9)


def test_a_prey_across_the_zone_is_approached_around_its_edge() -> None:
    p = params(1)
    target = np.zeros(2)
    pred = np.array([[-13.0, 0.0]])  # inside the guard band, west of the target
    prey_pos = np.array([[30.0, 0.5]])  # east, across the zone
    v = velocity(
        pred, np.array([PredatorMode.HUNTING]), np.array([0]), prey_pos, target, pred.copy(), p
    )
    assert v[0, 0] <= 1e-12  # no motion toward the target (east)
    # Far from the zone, the same predator heads straight for its prey at full speed.
    far = np.array([[-100.0, 0.0]])
    v_far = velocity(
        far, np.array([PredatorMode.HUNTING]), np.array([0]), prey_pos, target, far.copy(), p
    )
    direction = (prey_pos[0] - far[0]) / np.linalg.norm(prey_pos[0] - far[0])
    np.testing.assert_allclose(v_far[0], p.v_max[0] * direction)


def test_the_zone_pushes_a_predator_inside_it_out() -> None:
    p = params(1)
    target = np.array([60.0, 60.0])
    pred = np.array([[60.0, 65.0]])  # Fig. 10: 5 m from the target, inside r_ft = 12
    v = velocity(
        pred,
        np.array([PredatorMode.IDLE]),
        np.array([-1]),
        np.zeros((0, 2)),
        target,
        pred.copy(),
        p,
    )
    assert v[0, 1] > 0.0
    assert abs(v[0, 0]) < 1e-12
    rep = zone_repulsion(pred, target, 12.0)
    np.testing.assert_allclose(rep, [[0.0, 7.0]])
    np.testing.assert_array_equal(zone_repulsion(np.array([[60.0, 80.0]]), target, 12.0), 0.0)


@settings(max_examples=100, deadline=None)
@given(st.integers(2, 5), st.integers(0, 2**32 - 1))
def test_separation_pushes_predators_apart(n_pred: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    pred = rng.uniform(0.0, 10.0, (n_pred, 2))
    r_pp = 6.0
    sep = separation(pred, r_pp)
    dist = np.linalg.norm(pred[:, None, :] - pred[None, :, :], axis=2)
    # Newton's third law: the pair forces cancel.
    np.testing.assert_allclose(sep.sum(axis=0), 0.0, atol=1e-9)
    # Brute force sum of (r_pp - d) u(w_l - w_j) over j closer than r_pp.
    for a in range(n_pred):
        expected = np.zeros(2)
        for b in range(n_pred):
            if a != b and dist[a, b] < r_pp:
                expected += (r_pp - dist[a, b]) * (pred[a] - pred[b]) / dist[a, b]
        np.testing.assert_allclose(sep[a], expected, atol=1e-9)
    # The separation does not decrease the spread (sum of squared pair distances) to first order.
    rel = pred[:, None, :] - pred[None, :, :]
    dv = sep[:, None, :] - sep[None, :, :]
    assert np.einsum("abi,abi->", rel, dv) >= -1e-9


def test_separation_of_a_close_pair_and_a_far_pair() -> None:
    pred = np.array([[0.0, 0.0], [2.0, 0.0], [20.0, 0.0]])
    sep = separation(pred, 6.0)
    np.testing.assert_allclose(sep, [[-4.0, 0.0], [4.0, 0.0], [0.0, 0.0]])
    # Through eq. (29): two idle predators far from the target move apart.
    p = params(3)
    v = velocity(
        pred,
        np.full(3, PredatorMode.IDLE),
        np.full(3, -1),
        np.zeros((0, 2)),
        np.array([200.0, 200.0]),
        pred.copy(),
        p,
    )
    assert v[0, 0] < 0.0 < v[1, 0]
    np.testing.assert_allclose(v[2], 0.0)


def test_modes_idle_hunting_by_sensing_range() -> None:
    pred = np.array([[0.0, 0.0], [100.0, 0.0]])
    prey_pos = np.array([[10.0, 0.0], [100.0, 15.5]])
    modes = modes_of(pred, np.full(2, PredatorMode.IDLE), pred.copy(), prey_pos, 15.0, math.inf)
    np.testing.assert_array_equal(modes, [PredatorMode.HUNTING, PredatorMode.IDLE])
    none = modes_of(
        pred, np.full(2, PredatorMode.HUNTING), pred.copy(), np.zeros((0, 2)), 15.0, math.inf
    )
    np.testing.assert_array_equal(none, [PredatorMode.IDLE, PredatorMode.IDLE])


def test_returning_beyond_territory_with_hysteresis() -> None:
    home = np.array([[0.0, 0.0]])
    prey_pos = np.array([[0.0, 1.0]])  # always within sensing: it would hunt if allowed
    territory = 40.0

    def mode_at(x: float, prev: int) -> int:
        pred = np.array([[x, 0.0]])
        prey = prey_pos + np.array([x, 0.0])
        return int(modes_of(pred, np.array([prev]), home, prey, 15.0, territory)[0])

    assert mode_at(39.0, PredatorMode.HUNTING) == PredatorMode.HUNTING
    assert mode_at(41.0, PredatorMode.HUNTING) == PredatorMode.RETURNING
    # On the way back: stays returning until within territory / 4 = 10 m of home.
    for x in (39.0, 25.0, 10.5):
        assert mode_at(x, PredatorMode.RETURNING) == PredatorMode.RETURNING
    assert mode_at(9.5, PredatorMode.RETURNING) == PredatorMode.HUNTING
    # A returning predator flies home, ignoring its prey.
    p = params(1)
    pred = np.array([[30.0, 0.0]])
    v = velocity(
        pred,
        np.array([PredatorMode.RETURNING]),
        np.array([0]),
        np.array([[40.0, 0.0]]),
        np.array([500.0, 500.0]),
        home,
        p,
    )
    np.testing.assert_allclose(v[0], [-p.v_max[0], 0.0])


def test_infinite_territory_never_returns() -> None:
    pred = np.array([[1e6, 0.0]])
    modes = modes_of(
        pred, np.array([PredatorMode.RETURNING]), np.zeros((1, 2)), pred + 1.0, 15.0, math.inf
    )
    np.testing.assert_array_equal(modes, [PredatorMode.HUNTING])


@pytest.mark.parametrize("n_pred", [1, 3])
def test_speed_is_saturated_per_predator(n_pred: int) -> None:
    p = params(n_pred, gamma3=5.0)
    pred = np.column_stack((np.arange(n_pred) * 50.0, np.zeros(n_pred)))
    prey_pos = pred + np.array([0.0, 10.0])
    v = velocity(
        pred,
        np.full(n_pred, PredatorMode.HUNTING),
        np.arange(n_pred),
        prey_pos,
        np.array([1e4, 1e4]),
        pred.copy(),
        p,
    )
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), p.v_max)


def test_a_pursued_prey_is_kept_and_never_taken_by_a_closer_predator() -> None:
    """Assumption 1: predator 0 chases prey 0; predator 1, now closer to it, may not take it."""
    pred = np.array([[0.0, 0.0], [9.0, 0.0]])
    prey_pos = np.array([[10.0, 0.0], [30.0, 0.0]])
    dist = prey_distances(pred, prey_pos)
    both = np.array([True, True])
    greedy = nearest(dist, both, np.array([-1, -1]), 50.0)
    np.testing.assert_array_equal(greedy, [1, 0])  # re-deciding: predator 1 takes prey 0
    np.testing.assert_array_equal(nearest(dist, both, np.array([0, -1]), 50.0), [0, 1])


def test_a_prey_is_released_when_lost_caught_or_the_chase_abandoned() -> None:
    pred = np.array([[0.0, 0.0], [9.0, 0.0]])
    prey_pos = np.array([[10.0, 0.0], [30.0, 0.0]])
    dist = prey_distances(pred, prey_pos)
    both = np.array([True, True])
    # Lost: beyond R_ps = 8 of its pursuer, the prey is free again for the nearest predator.
    np.testing.assert_array_equal(nearest(dist, both, np.array([0, -1]), 8.0), [1, 0])
    # Abandoned: predator 0 no longer hunts; its prey is free.
    np.testing.assert_array_equal(
        nearest(dist, np.array([False, True]), np.array([0, -1]), 50.0), [-1, 0]
    )
    # Caught: predator 0's prey is gone (-1 in `kept`); predator 1 keeps its own, and no prey
    # is left for predator 0.
    only = dist[:, 1:]
    np.testing.assert_array_equal(nearest(only, both, np.array([-1, 0]), 50.0), [-1, 0])


def test_a_prey_claimed_by_two_keepers_stays_with_the_closer() -> None:
    pred = np.array([[0.0, 0.0], [7.0, 0.0]])
    prey_pos = np.array([[10.0, 0.0], [40.0, 0.0]])
    dist = prey_distances(pred, prey_pos)
    got = nearest(dist, np.array([True, True]), np.array([0, 0]), 50.0)
    np.testing.assert_array_equal(got, [1, 0])
