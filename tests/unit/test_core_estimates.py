"""Section V-B: each UAV's own estimate of the contacts by adapt-then-combine diffusion (eqs.
2-5), and the velocities differenced from them (eqs. 22-23)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.diffusion import metropolis_weights
from swarmd.core.estimates import (
    NONE,
    PRIOR,
    Estimates,
    Measurements,
    diffuse,
    sense,
    usable,
    velocities,
)
from swarmd.core.fleet import NO_NOISE
from swarmd.core.neighbours import radius_graph


def chain(n: int, spacing: float = 1.0) -> np.ndarray:
    """n UAVs on a line, each linked to the next only (comm range 1.5 spacing)."""
    return np.column_stack((np.arange(n) * spacing, np.zeros(n), np.zeros(n)))


def tick(
    pose: np.ndarray, est: Estimates, meas: Measurements, mu: float = 1.0, memory: int = 0
) -> Estimates:
    idx = np.arange(pose.shape[0])
    graph = radius_graph(np.ascontiguousarray(pose[:, :2]), 1.5)
    edge_w, self_w = metropolis_weights(graph)
    return diffuse(graph, edge_w, self_w, idx, est, meas, mu, memory)


def only(n: int, q: int, who: list[int], where: np.ndarray) -> Measurements:
    """Measurements of contact row 0 of q rows by the UAVs `who`, at `where`."""
    pos = np.zeros((n, q, 2))
    seen = np.zeros((n, q), dtype=bool)
    pos[who, 0] = where
    seen[who, 0] = True
    return Measurements(pos, seen)


def test_a_measurement_travels_one_hop_per_tick_and_ages_on_the_way() -> None:
    """The combine step reaches the neighbours of the UAV that measured in the same tick (age
    0), theirs the tick after (age 1): a chain of five learns of the predator in four ticks."""
    n = 5
    pose = chain(n)
    est = Estimates.initial(n, 1, np.zeros(2))
    where = np.array([40.0, 7.0])
    est = tick(pose, est, only(n, 2, [0], where))
    np.testing.assert_array_equal(est.age[:, 0], [0, 0, NONE, NONE, NONE])
    nothing = only(n, 2, [], where)
    for _ in range(3):
        est = tick(pose, est, nothing)
    np.testing.assert_array_equal(est.age[:, 0], [3, 3, 3, 3, 3])
    np.testing.assert_array_equal(est.pos[:, 0], np.tile(where, (n, 1)))  # exactly


def test_with_exact_sensors_every_fresh_estimate_is_the_truth_bit_for_bit() -> None:
    """Zero noise, mu = 1: every UAV that measured (or whose neighbour did) holds the contact's
    exact position, whatever it believed before: the laws act on the truth, as without the
    estimator (the oracle tests compare whole ticks)."""
    rng = np.random.default_rng(3)
    n = 30
    pose = np.column_stack((rng.uniform(0, 6, (n, 2)), np.zeros(n)))
    truth = np.array([[3.1234567891, -2.987654321], [80.0, 80.0]])
    old = Estimates(rng.normal(0.0, 5.0, (n, 2, 2)), rng.integers(0, 3, (n, 2)).astype(np.int64))
    meas = sense(pose, np.ones(n, bool), truth, np.ones(2, bool), 4.0, 0.0, 0.0, NO_NOISE)
    assert meas.seen[:, 0].any()
    assert not meas.seen[:, 0].all()
    assert meas.seen[:, 1].all()  # the target is measured by all (Section II)
    est = tick(pose, old, meas)
    fresh = est.age == 0
    assert fresh[:, 0].sum() > meas.seen[:, 0].sum()  # relayed to the neighbours too
    for q in range(2):
        assert (est.pos[fresh[:, q], q] == truth[q]).all()


def test_an_old_estimate_never_dilutes_a_new_one() -> None:
    """The combine takes only the freshest estimates around a UAV: a neighbour's stale belief
    does not pull a measurement away from the truth."""
    pose = chain(2)
    stale = Estimates(np.array([[[0.0, 0.0]], [[100.0, 100.0]]]), np.array([[NONE], [5]]))
    est = tick(pose, stale, only(2, 1, [0], np.array([1.0, 2.0])), memory=10)
    np.testing.assert_array_equal(est.pos[:, 0], [[1.0, 2.0], [1.0, 2.0]])
    np.testing.assert_array_equal(est.age[:, 0], [0, 0])


def test_alone_and_unmeasured_a_uav_keeps_its_last_estimate_and_says_how_old() -> None:
    pose = chain(2, spacing=10.0)  # out of range of each other
    est = Estimates(np.array([[[5.0, 5.0]], [[7.0, 7.0]]]), np.array([[0], [NONE]]))
    for k in range(1, 4):
        est = tick(pose, est, only(2, 1, [], np.zeros(2)))
        np.testing.assert_array_equal(est.age[:, 0], [k, NONE])
        np.testing.assert_array_equal(est.pos[0, 0], [5.0, 5.0])


def test_the_target_known_a_priori_is_kept_and_never_differenced() -> None:
    """Section II: the fleet knows where the target is before it flies; that prior is an
    estimate the laws use, never a sample of eq. (23)."""
    est = Estimates.initial(3, 2, np.array([9.0, 9.0]))
    np.testing.assert_array_equal(est.age[:, 2], PRIOR)
    assert usable(est, np.arange(3), 0)[:, 2].all()
    assert not usable(est, np.arange(3), 10**6)[:, :2].any()
    after = tick(chain(3), est, only(3, 3, [], np.zeros(2)))
    np.testing.assert_array_equal(after.age[:, 2], PRIOR)
    moved = Estimates(after.pos + 1.0, np.zeros_like(after.age))
    np.testing.assert_array_equal(velocities(after, moved, np.arange(3), 0.1)[:, 2], 0.0)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40))
def test_the_combine_is_a_weighted_mean_of_the_freshest(seed: int, n: int) -> None:
    """Eq. (3): weights that sum to one over N_k: each combined estimate lies within the
    bounding box of the freshest inputs around the UAV, and equals them all when they agree."""
    rng = np.random.default_rng(seed)
    pose = np.column_stack((rng.uniform(0, 5, (n, 2)), np.zeros(n)))
    old = Estimates(rng.normal(0.0, 3.0, (n, 1, 2)), rng.integers(-1, 4, (n, 1)).astype(np.int64))
    seen = rng.random(n) < 0.3
    meas = Measurements(rng.normal(0.0, 3.0, (n, 1, 2)), seen[:, None].copy())
    graph = radius_graph(np.ascontiguousarray(pose[:, :2]), 1.5)
    edge_w, self_w = metropolis_weights(graph)
    est = diffuse(graph, edge_w, self_w, np.arange(n), old, meas, 1.0, 10)
    psi = np.where(seen[:, None], meas.pos[:, 0], old.pos[:, 0])
    psi_age = np.where(seen, 0, np.where(old.age[:, 0] == NONE, NONE, old.age[:, 0] + 1))
    nbrs: list[set[int]] = [{k} for k in range(n)]
    for i, j in zip(graph.i.tolist(), graph.j.tolist(), strict=True):
        nbrs[i].add(j)
        nbrs[j].add(i)
    for k in range(n):
        held = [m for m in nbrs[k] if psi_age[m] != NONE]
        if not held:
            assert est.age[k, 0] == old.age[k, 0] == NONE
            continue
        best = min(psi_age[m] for m in held)
        inputs = psi[[m for m in held if psi_age[m] == best]]
        assert est.age[k, 0] == best
        assert (est.pos[k, 0] >= inputs.min(axis=0) - 1e-9).all()
        assert (est.pos[k, 0] <= inputs.max(axis=0) + 1e-9).all()


def test_diffusion_averages_the_noise_of_neighbours() -> None:
    """Eq. (4)'s combine: a UAV among neighbours that all measure holds a smaller error than
    one measurement has, and a smaller LMS step mu averages over ticks too."""
    rng = np.random.default_rng(7)
    n, ticks = 25, 300
    side = int(np.sqrt(n))
    grid = np.array([(i, j) for i in range(side) for j in range(side)], dtype=float)
    pose = np.column_stack((grid, np.zeros(n)))
    truth = np.array([[30.0, 10.0], [2.0, 2.0]])
    visible = np.ones(2, bool)
    errors: dict[str, list[float]] = {"alone": [], "combined": [], "combined, mu 0.3": []}
    for key, mu, comm in (
        ("alone", 1.0, 0.5),
        ("combined", 1.0, 1.5),
        ("combined, mu 0.3", 0.3, 1.5),
    ):
        est = Estimates.initial(n, 1, truth[1])
        graph = radius_graph(np.ascontiguousarray(pose[:, :2]), comm)
        edge_w, self_w = metropolis_weights(graph)
        for _ in range(ticks):
            noise = rng.standard_normal((n, 2, 2))
            meas = sense(pose, np.ones(n, bool), truth, visible, 100.0, 0.5, 0.02, noise)
            est = diffuse(graph, edge_w, self_w, np.arange(n), est, meas, mu, 0)
            errors[key].append(float(np.hypot(*(est.pos[:, 0] - truth[0]).T).mean()))
    alone, combined, smoothed = (np.mean(errors[k][50:]) for k in errors)
    assert combined < 0.7 * alone
    assert smoothed < 0.7 * combined


def test_sensors_measure_within_range_with_the_noise_they_are_given() -> None:
    """Range and bearing errors of the given standard deviations; the predators only within
    sensing range, the target always; inactive UAVs measure nothing."""
    rng = np.random.default_rng(1)
    m = 4000
    pose = np.zeros((m, 3))
    active = np.ones(m, bool)
    active[0] = False
    truth = np.array([[50.0, 0.0], [0.0, 500.0]])
    meas = sense(
        pose, active, truth, np.ones(2, bool), 60.0, 0.5, 0.01, rng.standard_normal((m, 2, 2))
    )
    assert not meas.seen[0].any()
    assert meas.seen[1:].all()
    rng_err = np.hypot(*meas.pos[1:, 0].T) - 50.0
    bearing = np.arctan2(meas.pos[1:, 0, 1], meas.pos[1:, 0, 0])
    assert abs(rng_err.std() - 0.5) < 0.05
    assert abs(bearing.std() - 0.01) < 0.001
    far = sense(pose, active, truth, np.ones(2, bool), 40.0, 0.0, 0.0, NO_NOISE)
    assert not far.seen[:, 0].any()
    assert far.seen[1:, 1].all()


def test_velocities_difference_two_estimates_over_the_time_between_their_measurements() -> None:
    """Eq. (22): dt apart for measurements on consecutive ticks; a relay one tick behind on
    both ticks is still one tick apart; nothing new (the same measurement) gives no velocity."""
    before = Estimates(
        np.array([[[0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]]]), np.array([[0], [1], [0]])
    )
    after = Estimates(
        np.array([[[1.0, 0.0]], [[1.0, 0.0]], [[0.0, 0.0]]]), np.array([[0], [1], [1]])
    )
    v = velocities(before, after, np.arange(3), 0.5)
    np.testing.assert_allclose(v[:, 0], [[2.0, 0.0], [2.0, 0.0], [0.0, 0.0]])
