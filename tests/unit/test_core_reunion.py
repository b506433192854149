"""Reunion of split sub-networks (eqs. 13-14, Table 1, Algorithm 2 as read in NOTES.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.clustering import dbscan_labels
from swarmd.core.neighbours import radius_graph
from swarmd.core.reunion import nearest_other_cluster, reunion_velocity

COMM = 6.0


def grid(cx: float, cy: float, k: int = 3, s: float = 4.0) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(k) * s, np.arange(k) * s)
    return np.stack((xs.ravel() + cx, ys.ravel() + cy), axis=1)


def vb_of(
    pos: np.ndarray, reunion_range: float = math.inf, comm: float = COMM
) -> tuple[np.ndarray, np.ndarray]:
    g = radius_graph(pos, comm)
    labels = dbscan_labels(g, 1)
    return reunion_velocity(pos, g, labels, int(labels.max()) + 1, reunion_range), labels


def test_one_cluster_gets_no_pull() -> None:
    pos = grid(0.0, 0.0, 4)
    vb, labels = vb_of(pos)
    assert labels.max() == 0
    np.testing.assert_array_equal(vb, 0.0)
    idx, d = nearest_other_cluster(pos, labels, 1, math.inf)
    np.testing.assert_array_equal(idx, -1)
    assert np.all(np.isinf(d))


def test_only_the_facing_edge_of_each_cluster_pulls_toward_the_other() -> None:
    a = grid(0.0, 0.0)  # x in {0, 4, 8}
    b = grid(38.0, 0.0)  # x in {38, 42, 46}
    pos = np.vstack((a, b))
    vb, labels = vb_of(pos)
    np.testing.assert_array_equal(labels, [0] * 9 + [1] * 9)
    norms = np.linalg.norm(vb, axis=1)
    facing = np.zeros(18, dtype=bool)
    facing[:9] = a[:, 0] == 8.0  # A's right column
    facing[9:] = b[:, 0] == 38.0  # B's left column
    np.testing.assert_allclose(norms[facing], 1.0)
    np.testing.assert_array_equal(vb[~facing], 0.0)  # interior and far-side UAVs: zero
    # Each facing UAV points at the nearest UAV of the other cluster, the one level with it.
    for k in np.flatnonzero(facing):
        other = pos[labels != labels[k]]
        nearest = other[np.argmin(np.linalg.norm(other - pos[k], axis=1))]
        np.testing.assert_allclose(vb[k], (nearest - pos[k]) / np.linalg.norm(nearest - pos[k]))
    np.testing.assert_allclose(vb[facing][:3], np.tile([1.0, 0.0], (3, 1)))
    np.testing.assert_allclose(vb[facing][3:], np.tile([-1.0, 0.0], (3, 1)))


def test_reunion_range_limits_who_is_pulled() -> None:
    pos = np.vstack((grid(0.0, 0.0), grid(38.0, 0.0)))
    vb_far, _ = vb_of(pos, reunion_range=29.0)  # the gap is 30 m
    np.testing.assert_array_equal(vb_far, 0.0)
    vb_near, _ = vb_of(pos, reunion_range=30.5)
    assert np.count_nonzero(np.linalg.norm(vb_near, axis=1)) == 6
    # Only the pairs level with each other are within 30.5 m; the diagonals (30.27) too, but the
    # pull still targets the nearest (level) UAV.
    np.testing.assert_allclose(np.abs(vb_near[np.linalg.norm(vb_near, axis=1) > 0, 0]), 1.0)


def test_a_single_uav_cluster_is_its_own_edge() -> None:
    pos = np.vstack((grid(0.0, 0.0), [[30.0, 30.0]]))
    vb, labels = vb_of(pos)
    assert labels[-1] == 1
    nearest = pos[8]  # (8, 8), the closest corner
    np.testing.assert_allclose(vb[-1], (nearest - pos[-1]) / np.linalg.norm(nearest - pos[-1]))
    # On the grid side only the corner facing the loner pulls (its mates are beside or behind
    # it, outside the 60-degree cone toward the loner).
    nonzero = np.flatnonzero(np.linalg.norm(vb[:9], axis=1))
    np.testing.assert_array_equal(nonzero, [8])


configs = st.tuples(st.integers(2, 30), st.integers(0, 2**32 - 1))


@settings(max_examples=60, deadline=None)
@given(configs, st.sampled_from([math.inf, 15.0]))
def test_pull_laws_on_random_splits(cfg: tuple[int, int], rr: float) -> None:
    n, seed = cfg
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0.0, 60.0, (3, 2))
    pos = centres[rng.integers(0, 3, n)] + rng.uniform(-5.0, 5.0, (n, 2))
    vb, labels = vb_of(pos, reunion_range=rr)
    k_clusters = int(labels.max()) + 1
    dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    norms = np.linalg.norm(vb, axis=1)
    assert np.all((np.abs(norms - 1.0) < 1e-9) | (norms == 0.0))
    # The nearest UAV of another cluster (brute force).
    idx, d = nearest_other_cluster(pos, labels, k_clusters, rr)
    for k in range(n):
        other = np.flatnonzero(labels != labels[k])
        cand = other[dist[k, other] <= rr] if other.size else other
        if cand.size == 0:
            assert idx[k] == -1
            assert norms[k] == 0.0
            continue
        best = cand[np.argmin(dist[k, cand])]
        assert d[k] == pytest.approx(dist[k, best])
        assert labels[idx[k]] != labels[k]
        if norms[k] > 0:
            # A nonzero pull points at (one of) the nearest UAVs of another cluster.
            np.testing.assert_allclose(vb[k], (pos[idx[k]] - pos[k]) / dist[k, idx[k]], atol=1e-9)
    # Every cluster with another cluster in range has at least one pulling UAV: the member of
    # the closest pair cannot have a mate ahead of it (that mate would be closer still).
    for c in range(k_clusters):
        members = np.flatnonzero(labels == c)
        others = np.flatnonzero(labels != c)
        if others.size and dist[np.ix_(members, others)].min() <= rr:
            assert norms[members].max() == pytest.approx(1.0)


def test_interior_uav_of_a_dense_cluster_is_never_an_edge() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        blob = grid(0.0, 0.0, 5, 2.0)  # 5x5, 2 m apart, centre (4, 4)
        loner = rng.uniform(-1.0, 1.0, 2)
        loner = 40.0 * loner / np.linalg.norm(loner) + 4.0
        pos = np.vstack((blob, loner))
        vb, _ = vb_of(pos)
        np.testing.assert_array_equal(vb[12], 0.0)  # the centre has mates on every side
        interior = (np.abs(blob[:, 0] - 4.0) <= 2.0) & (np.abs(blob[:, 1] - 4.0) <= 2.0)
        np.testing.assert_array_equal(vb[:25][interior], 0.0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([math.inf, 25.0]))
def test_nearest_other_cluster_is_exact_for_large_and_small_clusters(seed: int, rr: float) -> None:
    """Both passes (k-nearest for small clusters, a tree of outsiders for large ones) agree with
    brute force on a fleet of two large lattices and a scatter of one-UAV clusters."""
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(5)), -1).reshape(-1, 2) * 4.0
    loners = rng.uniform(-60.0, 100.0, (12, 2))
    pos = np.vstack((grid, grid + np.array([60.0, 0.0]), loners))
    labels = dbscan_labels(radius_graph(pos, 8.0))
    k_clusters = int(labels.max()) + 1
    assert np.bincount(labels).max() > 16  # the large-cluster pass runs
    idx, d = nearest_other_cluster(pos, labels, k_clusters, rr)
    dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    outsider = labels[None, :] != labels[:, None]
    brute = np.where(outsider & (dist <= rr), dist, np.inf).min(axis=1)
    np.testing.assert_allclose(d, brute)
    found = np.isfinite(brute)
    np.testing.assert_array_equal(idx >= 0, found)
    assert (labels[idx[found]] != labels[found]).all()
    np.testing.assert_allclose(dist[np.flatnonzero(found), idx[found]], brute[found])
