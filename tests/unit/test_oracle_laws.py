"""Each law of the product (swarmd.core, compiled) against its oracle (tests.oracle, the numpy
model with scipy and scikit-learn), one law at a time, on random states and random parameters
(oracle_cases.random_params draws every field): the radius graph against scipy's cKDTree and
brute force, the clusters against scikit-learn's DBSCAN, then every law of the paper. Floats
to rtol 1e-9; labels, indices and modes exactly (states are continuous random draws, so the
ties on which two correct implementations may choose differently do not occur)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from sklearn.cluster import DBSCAN

from swarmd.core import (
    clustering,
    coherence,
    diffusion,
    estimates,
    evasion,
    fish,
    geometry,
    neighbours,
    plant,
    predators,
    reunion,
    target,
    tracking,
)
from swarmd.core.params import one
from tests.oracle import clustering as o_clustering
from tests.oracle import coherence as o_coherence
from tests.oracle import diffusion as o_diffusion
from tests.oracle import estimates as o_estimates
from tests.oracle import evasion as o_evasion
from tests.oracle import fish as o_fish
from tests.oracle import geometry as o_geometry
from tests.oracle import neighbours as o_neighbours
from tests.oracle import plant as o_plant
from tests.oracle import predators as o_predators
from tests.oracle import reunion as o_reunion
from tests.oracle import target as o_target
from tests.oracle import tracking as o_tracking
from tests.unit.oracle_cases import (
    mismatches,
    oracle_memory,
    oracle_observation,
    random_fleet,
    random_params,
    random_positions,
)

ORACLE = Path(__file__).resolve().parents[1] / "oracle"
TOL = {"rtol": 1e-9, "atol": 1e-9}
seeds = st.integers(0, 2**32 - 1)
fleet_sizes = st.integers(0, 60)
predator_counts = st.integers(0, 4)


def edge_map(g: object) -> dict[tuple[int, int], int]:
    return {(a, b): e for e, (a, b) in enumerate(zip(g.i.tolist(), g.j.tolist(), strict=True))}  # type: ignore[attr-defined]


def brute_pairs(pos: np.ndarray, radius: float) -> set[tuple[int, int]]:
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    a, b = np.nonzero(np.triu(d <= radius, k=1))
    return set(zip(a.tolist(), b.tolist(), strict=True))


def sklearn_labels(pos: np.ndarray, eps: float, min_samples: int) -> tuple[np.ndarray, bool]:
    """scikit-learn's DBSCAN on the raw positions, noise as singleton clusters, canonical; and
    whether some border point could join either of two clusters (then the two correct
    implementations may pick differently: a tie)."""
    fit = DBSCAN(eps=eps, min_samples=min_samples).fit(pos)
    labels = fit.labels_.astype(np.int64)
    core = np.zeros(len(pos), dtype=bool)
    core[fit.core_sample_indices_] = True
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    ambiguous = any(
        len({int(labels[q]) for q in np.flatnonzero((d[k] <= eps) & core)}) > 1
        for k in np.flatnonzero(~core)
    )
    noise = labels < 0
    labels[noise] = labels.max(initial=-1) + 1 + np.arange(int(noise.sum()))
    return o_clustering.canonical_labels(labels), ambiguous


# --- the oracle is independent ----------------------------------------------------------------


def test_the_oracle_imports_nothing_of_the_product_but_params_and_modes() -> None:
    allowed = {"swarmd.core.params", "swarmd.core.modes"}
    for source in sorted(ORACLE.glob("*.py")):
        for node in ast.walk(ast.parse(source.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                if name.startswith("swarmd"):
                    assert name in allowed, f"{source.name} imports {name}"


# --- the network ------------------------------------------------------------------------------


@settings(max_examples=120, deadline=None)
@given(seeds, st.integers(0, 300), st.floats(0.3, 30.0), st.sampled_from([1.0, 40.0, 400.0]))
def test_radius_graph_equals_scipy_and_brute_force(
    seed: int, n: int, radius: float, side: float
) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-side, side, (n, 2))
    if n > 3:
        pos[1] = pos[0]  # coincident UAVs are neighbours at distance 0
    got = neighbours.radius_graph(pos, radius)
    ref = o_neighbours.radius_graph(pos, radius)
    pairs = list(zip(got.i.tolist(), got.j.tolist(), strict=True))
    assert len(pairs) == len(set(pairs))
    assert all(a < b for a, b in pairs)
    assert set(pairs) == set(edge_map(ref)) == brute_pairs(pos, radius)
    where = edge_map(ref)
    order = [where[e] for e in pairs]
    np.testing.assert_allclose(got.dist, ref.dist[order], **TOL)
    np.testing.assert_allclose(got.offset, ref.offset[order], **TOL)
    np.testing.assert_array_equal(got.degree(), ref.degree())
    short = got.dist <= radius / 2
    np.testing.assert_array_equal(got.degree(short), ref.degree(ref.dist <= radius / 2))
    np.testing.assert_allclose(got.nearest_distance(), ref.nearest_distance(), **TOL)
    np.testing.assert_allclose(
        got.restrict(short).nearest_distance(),
        ref.restrict(ref.dist <= radius / 2).nearest_distance(),
        **TOL,
    )


@pytest.mark.parametrize("radius", [0.0, -1.0])
def test_no_pairs_without_a_positive_radius(radius: float) -> None:
    assert neighbours.radius_graph(np.zeros((5, 2)), radius).i.size == 0


@settings(max_examples=120, deadline=None)
@given(seeds, st.integers(0, 120), st.integers(1, 6))
def test_clusters_equal_label_propagation_and_sklearn_dbscan(
    seed: int, n: int, min_samples: int
) -> None:
    rng = np.random.default_rng(seed)
    radius = rng.uniform(1.0, 10.0)
    pos = random_positions(rng, n, radius)
    g = neighbours.radius_graph(pos, radius)
    labels, count = clustering.components(g)
    np.testing.assert_array_equal(
        labels, o_clustering.component_labels(o_neighbours.radius_graph(pos, radius))
    )
    assert count == (int(labels.max()) + 1 if n else 0)
    got = clustering.dbscan_labels(g, min_samples)
    if n == 0:
        assert got.size == 0
        return
    expected, ambiguous = sklearn_labels(pos, radius, min_samples)
    assume(not ambiguous)
    np.testing.assert_array_equal(got, expected)
    if min_samples == 1:
        np.testing.assert_array_equal(got, labels)


@settings(max_examples=50, deadline=None)
@given(st.integers(2, 30), st.integers(0, 2**32 - 1))
def test_the_oracles_scatter_sum_of_antisymmetric_values_sums_to_zero(n: int, seed: int) -> None:
    """The oracle's own helper (the product sums edges in its laws' loops)."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-5.0, 5.0, (n, 2))
    g = o_neighbours.radius_graph(pos, 4.0)
    vals = rng.normal(size=(g.i.size, 2))
    out = o_neighbours.scatter_sum(g, vals)
    np.testing.assert_allclose(out.sum(axis=0), 0.0, atol=1e-9)
    # Brute force: node k gets +v for edges (k, j) and -v for edges (i, k).
    expected = np.zeros((n, 2))
    for e, (a, b) in enumerate(zip(g.i, g.j, strict=True)):
        expected[a] += vals[e]
        expected[b] -= vals[e]
    np.testing.assert_allclose(out, expected, atol=1e-12)


# --- coherent motion and diffusion ------------------------------------------------------------


@settings(max_examples=120, deadline=None)
@given(seeds, fleet_sizes)
def test_spacing_potential_equals_the_oracle(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    s = random_params(rng, 0).spacing
    pos = random_positions(rng, n, s.comm_range)
    got = coherence.spacing_potential(
        neighbours.radius_graph(pos, s.comm_range), s.r, s.social_range, s.cohesion
    )
    g = o_neighbours.radius_graph(pos, s.comm_range)
    ref = o_coherence.spacing_potential(
        g, s.r, o_coherence.social_edges(g, s.social_range), s.cohesion
    )
    np.testing.assert_allclose(got, ref, **TOL)
    nearest = g.nearest_distance()
    np.testing.assert_array_equal(
        coherence.in_spacing_band(nearest, s.r, s.eps),
        o_coherence.in_spacing_band(nearest, s.r, s.eps),
    )


@settings(max_examples=120, deadline=None)
@given(seeds, fleet_sizes)
def test_diffusion_equals_the_oracle(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    prm = random_params(rng, 0)
    comm = prm.spacing.comm_range
    pos = random_positions(rng, n, comm)
    got_g, ref_g = neighbours.radius_graph(pos, comm), o_neighbours.radius_graph(pos, comm)
    edge, self_w = diffusion.metropolis_weights(got_g)
    ref_edge, ref_self = o_diffusion.metropolis_weights(ref_g)
    where = edge_map(ref_g)
    order = [where[e] for e in zip(got_g.i.tolist(), got_g.j.tolist(), strict=True)]
    np.testing.assert_allclose(edge, ref_edge[order], **TOL)
    np.testing.assert_allclose(self_w, ref_self, **TOL)
    vg, v = rng.normal(0.0, 2.0, (n, 2)), rng.normal(0.0, 2.0, (n, 2))
    np.testing.assert_allclose(
        diffusion.atc_group_velocity(got_g, vg, v, prm.fleet.mu),
        o_diffusion.atc_group_velocity(ref_g, vg, v, prm.fleet.mu),
        **TOL,
    )


# --- Algorithm 1: threats, zones, fish, the escape line ----------------------------------------


@settings(max_examples=150, deadline=None)
@given(seeds, fleet_sizes, predator_counts)
def test_threats_zones_and_fish_velocity_equal_the_oracle(seed: int, n: int, p: int) -> None:
    rng = np.random.default_rng(seed)
    prm = random_params(rng, p)
    f = prm.fleet
    obs, mem = random_fleet(rng, prm, n, p)
    truth = oracle_observation(obs)
    pos = np.ascontiguousarray(obs.pose[:, :2])
    # Every UAV's own estimates, here all the truth (the oracle's one picture for the fleet).
    each = np.ascontiguousarray(np.broadcast_to(truth.pred_pos, (n, p, 2)))
    known = np.ascontiguousarray(np.broadcast_to(truth.pred_seen, (n, p)))
    got = fish.nearest_threat(pos, each, known, f.sensing_range)
    ref = o_fish.nearest_threat(pos, truth.pred_pos, truth.pred_seen, f.sensing_range)
    assert not mismatches(got, ref)
    np.testing.assert_array_equal(fish.zones(got, f.r_p), o_fish.zones(ref, f.r_p))
    pred_vel = (truth.pred_pos - oracle_memory(mem).pred_prev) / 0.1
    if p and rng.random() < 0.3:
        pred_vel[0] = 0.0  # a predator that has not moved: c1 = +1
    threat_vel = np.zeros((n, 2))
    if p:
        threat_vel = np.where((got.index >= 0)[:, None], pred_vel[np.maximum(got.index, 0)], 0.0)
    targets = np.ascontiguousarray(np.broadcast_to(truth.target, (n, 2)))
    np.testing.assert_allclose(
        fish.fish_velocity(pos, targets, got, threat_vel, f.r_p),
        o_fish.fish_velocity(pos, truth.target, ref, pred_vel, f.r_p),
        **TOL,
    )


@settings(max_examples=150, deadline=None)
@given(seeds, fleet_sizes)
def test_escape_heading_and_line_equal_the_oracle(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    f = random_params(rng, 0).fleet
    offset = rng.normal(0.0, f.r_p, (n, 2))
    vel = rng.normal(0.0, 2.0, (n, 2))
    vel[rng.random(n) < 0.2] = 0.0  # velocity unknown: approach along the line to the UAV
    np.testing.assert_allclose(
        evasion.approach_angle(vel, offset), o_evasion.approach_angle(vel, offset), **TOL
    )
    got = evasion.escape_heading(offset, vel, f.evasion_angle, f.printed_side)
    ref = o_evasion.escape_heading(offset, vel, f.evasion_angle, f.printed_side)
    assert not mismatches(got, ref, "esc_heading")
    origin = rng.normal(0.0, 20.0, (n, 2))
    steps = rng.integers(1, 50, n).astype(np.float64)
    dt = rng.uniform(0.02, 0.5)
    assert not mismatches(
        evasion.escape_reference(origin, got, steps, dt, f.evasion_speed),
        o_evasion.escape_reference(origin, got, steps, dt, f.evasion_speed),
    )


# --- reunion ----------------------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(seeds, fleet_sizes)
def test_nearest_other_cluster_and_reunion_velocity_equal_the_oracle(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    s = random_params(rng, 0).spacing
    pos = random_positions(rng, n, s.comm_range)
    ref_g = o_neighbours.radius_graph(pos, s.comm_range)
    labels = o_clustering.dbscan_labels(ref_g, s.min_samples)  # both laws get the same clusters
    count = int(labels.max()) + 1 if n else 0
    got_g = neighbours.radius_graph(pos, s.comm_range)
    got_g = got_g.restrict(labels[got_g.i] == labels[got_g.j])
    ref_g = ref_g.restrict(labels[ref_g.i] == labels[ref_g.j])
    got = reunion.nearest_other_cluster(pos, labels, count, s.reunion_range)
    ref = o_reunion.nearest_other_cluster(pos, labels, count, s.reunion_range)
    np.testing.assert_array_equal(got[0], ref[0])
    np.testing.assert_allclose(got[1], ref[1], **TOL)
    np.testing.assert_allclose(
        reunion.reunion_velocity(pos, got_g, labels, count, s.reunion_range),
        o_reunion.reunion_velocity(pos, ref_g, labels, count, s.reunion_range),
        **TOL,
    )


# --- the tracking controller and the plant ----------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(seeds, st.integers(0, 40))
def test_leash_track_and_follow_equal_the_oracle(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    prm = random_params(rng, 0)
    ctl, f = prm.control, prm.fleet
    pose = np.column_stack((rng.normal(0.0, 20.0, (n, 2)), rng.uniform(-np.pi, np.pi, n)))
    ref = pose[:, :2] + rng.normal(0.0, 2.0 * ctl.leash, (n, 2))
    v_d = rng.normal(0.0, f.v_max, (n, 2))
    v_d[rng.random(n) < 0.1] = 0.0
    theta_prev = rng.uniform(-np.pi, np.pi, n)
    primed = rng.random(n) < 0.7
    dt = rng.uniform(0.02, 0.5)
    speed = rng.uniform(0.5, 5.0, n)  # one limit per vehicle, as for predators
    np.testing.assert_allclose(
        tracking.leash(ref, pose[:, :2], ctl.leash),
        o_tracking.leash(ref, pose[:, :2], ctl.leash),
        **TOL,
    )
    got = tracking.track(pose, ref, v_d, theta_prev, primed, dt, one(ctl), speed, f.yaw_rate_max)
    exp = o_tracking.track(pose, ref, v_d, theta_prev, primed, dt, ctl, speed, f.yaw_rate_max)
    assert not mismatches(got[:2], exp[:2])
    assert not mismatches(got[2], exp[2], "theta_d")
    tr = tracking.Tracker(ref, theta_prev, primed)
    got_f = tracking.follow(pose, tr, v_d, dt, one(ctl), speed, f.yaw_rate_max)
    exp_f = o_tracking.follow(
        pose, o_tracking.Tracker(ref, theta_prev, primed), v_d, dt, ctl, speed, f.yaw_rate_max
    )
    assert not mismatches(got_f, exp_f)


@settings(max_examples=100, deadline=None)
@given(seeds, st.integers(0, 40), st.booleans())
def test_unicycle_step_equals_the_oracle(seed: int, n: int, disturbed: bool) -> None:
    rng = np.random.default_rng(seed)
    pose = np.column_stack((rng.normal(0.0, 20.0, (n, 2)), rng.uniform(-np.pi, np.pi, n)))
    u1, u2 = rng.uniform(0.0, 4.0, n), rng.uniform(-3.0, 3.0, n)
    dt = rng.uniform(0.02, 0.5)
    d = plant.disc_disturbance(rng, n, rng.uniform(0.0, 1.0)) if disturbed else None
    assert not mismatches(
        plant.unicycle_step(pose, u1, u2, dt, d), o_plant.unicycle_step(pose, u1, u2, dt, d), "pose"
    )


@settings(max_examples=60, deadline=None)
@given(seeds, st.integers(1, 12), st.integers(0, 30), st.floats(0.0, 2.0))
def test_disturbances_drawn_in_blocks_equal_per_tick_draws(
    seed: int, ticks: int, n: int, bound: float
) -> None:
    """The simulator draws Delta for many ticks at once: the same numbers as tick by tick."""
    block = plant.disc_disturbances(np.random.default_rng(seed), ticks, n, bound)
    rng = np.random.default_rng(seed)
    one_by_one = np.stack([plant.disc_disturbance(rng, n, bound) for _ in range(ticks)])
    np.testing.assert_array_equal(block, one_by_one)
    np.testing.assert_array_equal(
        block, o_plant.disc_disturbances(np.random.default_rng(seed), ticks, n, bound)
    )
    assert np.all(np.hypot(block[..., 0], block[..., 1]) <= bound + 1e-12)


# --- predators and target ---------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(seeds, fleet_sizes, st.integers(0, 5))
def test_predator_laws_equal_the_oracle(seed: int, n: int, p: int) -> None:
    rng = np.random.default_rng(seed)
    prm = random_params(rng, p)
    pp = prm.predators
    prey = rng.normal(0.0, 30.0, (n, 2))
    pred = rng.normal(0.0, 30.0, (p, 2))
    if n:
        near = rng.random(p) < 0.5
        pred[near] = prey[rng.integers(0, n, int(near.sum()))] + rng.normal(
            0.0, pp.R_ps, (int(near.sum()), 2)
        )
    home = pred + rng.normal(0.0, 40.0, (p, 2))
    prev = rng.integers(0, 3, p).astype(np.int64)
    goal = rng.normal(0.0, 20.0, 2)
    dist = predators.prey_distances(pred, prey)
    np.testing.assert_allclose(dist, o_predators.prey_distances(pred, prey), **TOL)
    mode = predators.predator_modes(pred, prev, home, dist, pp.R_ps, pp.territory)
    np.testing.assert_array_equal(
        mode, o_predators.predator_modes(pred, prev, home, prey, pp.R_ps, pp.territory)
    )
    hunting = mode == predators.HUNTING
    kept = rng.integers(-1, max(prey.shape[0], 1), p).astype(np.int64)  # claimed twice at times
    to_target = predators.target_distances(prey, goal)
    for by_target in (False, True):  # eq. (27): the nearest prey, or the closest to the target
        prey_of = predators.assign_prey(dist, hunting, kept, pp.R_ps, to_target, by_target)
        np.testing.assert_array_equal(
            prey_of,
            o_predators.assign_prey(
                pred, hunting, prey, None, kept, pp.R_ps, goal if by_target else None
            ),
        )
    np.testing.assert_allclose(
        predators.separation(pred, pp.r_pp), o_predators.separation(pred, pp.r_pp), **TOL
    )
    radius = pp.r_ft + pp.guard
    np.testing.assert_allclose(
        predators.zone_repulsion(pred, goal, radius),
        o_predators.zone_repulsion(pred, goal, radius),
        **TOL,
    )
    np.testing.assert_allclose(
        predators.predator_velocity(pred, mode, prey_of, prey, goal, home, one(pp), pp.v_max),
        o_predators.predator_velocity(pred, mode, prey_of, prey, goal, home, pp),
        **TOL,
    )


@settings(max_examples=150, deadline=None)
@given(seeds, fleet_sizes)
def test_target_velocity_equals_the_oracle(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    tp = random_params(rng, 0).target
    goal = rng.normal(0.0, 10.0, 2)
    uavs = goal + rng.normal(0.0, tp.r_tp, (n, 2))
    assert not mismatches(
        target.target_velocity(goal, uavs, one(tp)), o_target.target_velocity(goal, uavs, tp)
    )


@settings(max_examples=60, deadline=None)
@given(seeds, st.integers(0, 6))
def test_finite_difference_equals_the_oracle(seed: int, p: int) -> None:
    """Eq. (22) per UAV: two estimates measured on consecutive ticks differenced over dt, as
    the oracle's one finite difference for the fleet; nothing where either is missing."""
    rng = np.random.default_rng(seed)
    now, before = rng.normal(0.0, 10.0, (p, 2)), rng.normal(0.0, 10.0, (p, 2))
    valid = rng.random(p) < 0.6
    dt = rng.uniform(0.02, 0.5)
    n = 3
    was = estimates.Estimates(
        np.ascontiguousarray(np.broadcast_to(before, (n, p, 2))),
        np.where(valid, 0, estimates.NONE)[None].repeat(n, 0).astype(np.int64),
    )
    after = estimates.Estimates(
        np.ascontiguousarray(np.broadcast_to(now, (n, p, 2))), np.zeros((n, p), np.int64)
    )
    got = estimates.velocities(was, after, np.arange(n), dt)
    for k in range(n):
        np.testing.assert_allclose(
            got[k], o_estimates.finite_difference(now, before, valid, dt), **TOL
        )


@settings(max_examples=100, deadline=None)
@given(seeds, st.integers(0, 50))
def test_vector_helpers_equal_the_oracle(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    v = rng.normal(0.0, 5.0, (n, 2))
    v[rng.random(n) < 0.1] = 0.0
    limit = rng.uniform(0.0, 6.0, n)
    angles = rng.uniform(-50.0, 50.0, n)
    np.testing.assert_allclose(geometry.unit(v), o_geometry.unit(v), **TOL)
    np.testing.assert_allclose(geometry.saturate(v, limit), o_geometry.saturate(v, limit), **TOL)
    np.testing.assert_allclose(geometry.wrap_angle(angles), o_geometry.wrap_angle(angles), **TOL)
