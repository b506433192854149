"""Section IV clustering: dbscan_labels agrees with scikit-learn's DBSCAN on the raw positions,
is canonical, and does not depend on the order of the UAVs.

scikit-learn is run on the positions themselves (metric euclidean, eps = radius), not on the
graph the core builds, so the comparison also checks the graph. For min_samples > 1 DBSCAN's
assignment of a border point reachable from two clusters depends on the visiting order; such a
point is only required to join one of the clusters it can reach.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.cluster import DBSCAN

from swarmd.core.clustering import canonical_labels, dbscan_labels
from swarmd.core.neighbours import radius_graph

configs = st.tuples(
    st.integers(1, 40), st.integers(0, 2**32 - 1), st.floats(1.0, 6.0, allow_nan=False)
)


def _positions(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    # A few blobs plus uniform points, so clusters, borders and noise all occur.
    centres = rng.uniform(0.0, 30.0, (3, 2))
    blob = centres[rng.integers(0, 3, n)] + rng.normal(0.0, 2.0, (n, 2))
    uniform = rng.uniform(0.0, 30.0, (n, 2))
    return np.where(rng.random(n)[:, None] < 0.7, blob, uniform)


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """a and b put the same pairs of points together (labels may differ)."""
    return bool(np.array_equal(a[:, None] == a[None, :], b[:, None] == b[None, :]))


def _check_against_sklearn(pos: np.ndarray, radius: float, min_samples: int) -> None:
    ours = dbscan_labels(radius_graph(pos, radius), min_samples)
    ref = DBSCAN(eps=radius, min_samples=min_samples, metric="euclidean").fit(pos)
    sk = ref.labels_
    core = np.zeros(pos.shape[0], dtype=bool)
    core[ref.core_sample_indices_] = True
    # Core points: the same partition, and a one-to-one map sklearn cluster -> our label.
    assert _same_partition(ours[core], sk[core])
    mapping = {int(c): int(o) for c, o in zip(sk[core], ours[core], strict=True)}
    assert len(set(mapping.values())) == len(mapping)
    dist = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    for k in np.flatnonzero(~core):
        reach = {int(sk[m]) for m in np.flatnonzero(core & (dist[k] <= radius))}
        if not reach:
            # sklearn noise: a cluster of one UAV in the core.
            assert sk[k] == -1
            assert np.sum(ours == ours[k]) == 1
        else:
            assert int(ours[k]) in {mapping[c] for c in reach}
            if len(reach) == 1:
                assert int(ours[k]) == mapping[int(sk[k])]


@settings(max_examples=60, deadline=None)
@given(configs)
def test_min_samples_1_equals_sklearn_dbscan(cfg: tuple[int, int, float]) -> None:
    n, seed, radius = cfg
    pos = _positions(n, seed)
    ours = dbscan_labels(radius_graph(pos, radius), 1)
    sk = DBSCAN(eps=radius, min_samples=1).fit(pos).labels_
    assert np.all(sk >= 0)  # every point is core with min_samples = 1
    assert _same_partition(ours, sk)


@settings(max_examples=60, deadline=None)
@given(configs, st.sampled_from([2, 3, 5]))
def test_min_samples_above_1_agrees_with_sklearn(cfg: tuple[int, int, float], ms: int) -> None:
    n, seed, radius = cfg
    _check_against_sklearn(_positions(n, seed), radius, ms)


def _is_canonical(labels: np.ndarray) -> bool:
    seen: list[int] = []
    for lab in labels.tolist():
        if lab not in seen:
            seen.append(lab)
    return seen == list(range(len(seen)))


@settings(max_examples=60, deadline=None)
@given(configs, st.sampled_from([1, 3]))
def test_labels_are_canonical(cfg: tuple[int, int, float], ms: int) -> None:
    n, seed, radius = cfg
    labels = dbscan_labels(radius_graph(_positions(n, seed), radius), ms)
    assert labels.dtype == np.int64
    assert labels.shape == (n,)
    assert _is_canonical(labels)


@settings(max_examples=60, deadline=None)
@given(configs, st.integers(0, 2**32 - 1))
def test_partition_is_unchanged_by_permuting_the_uavs(cfg: tuple[int, int, float], p: int) -> None:
    n, seed, radius = cfg
    pos = _positions(n, seed)
    perm = np.random.default_rng(p).permutation(n)
    base = dbscan_labels(radius_graph(pos, radius), 1)
    permuted = dbscan_labels(radius_graph(pos[perm], radius), 1)
    assert _same_partition(base[perm], permuted)
    assert _is_canonical(permuted)


@settings(max_examples=40, deadline=None)
@given(configs, st.integers(0, 2**32 - 1))
def test_min_samples_3_partition_of_unambiguous_points_is_permutation_invariant(
    cfg: tuple[int, int, float], p: int
) -> None:
    n, seed, radius = cfg
    pos = _positions(n, seed)
    ref = DBSCAN(eps=radius, min_samples=3).fit(pos)
    core = np.zeros(n, dtype=bool)
    core[ref.core_sample_indices_] = True
    dist = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    # Drop border points that can be reached from two clusters: their label is order-dependent.
    ambiguous = np.array(
        [
            not core[k]
            and len({int(ref.labels_[m]) for m in np.flatnonzero(core & (dist[k] <= radius))}) > 1
            for k in range(n)
        ],
        dtype=bool,
    )
    perm = np.random.default_rng(p).permutation(n)
    base = dbscan_labels(radius_graph(pos, radius), 3)
    permuted = dbscan_labels(radius_graph(pos[perm], radius), 3)
    keep = ~ambiguous[perm]
    assert _same_partition(base[perm][keep], permuted[keep])


def test_two_separated_groups_and_a_loner() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [20.0, 0.0], [2.0, 0.0], [21.0, 0.0], [50.0, 50.0]])
    labels = dbscan_labels(radius_graph(pos, 1.5), 1)
    np.testing.assert_array_equal(labels, [0, 0, 1, 0, 1, 2])


def test_min_samples_3_makes_noise_singletons() -> None:
    # A chain of 4 spaced 1 m (the two middle points are core for min_samples 3) and a pair.
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [10.0, 0.0], [11.0, 0.0]])
    labels = dbscan_labels(radius_graph(pos, 1.2), 3)
    np.testing.assert_array_equal(labels, [0, 0, 0, 0, 1, 2])


def test_coincident_uavs_stay_linked_with_min_samples_above_1() -> None:
    """A zero distance must not read as a missing edge in the sparse metric."""
    pos = np.array([[5.0, 5.0], [5.0, 5.0], [5.0, 5.0], [40.0, 40.0]])
    labels = dbscan_labels(radius_graph(pos, 1.0), 3)
    np.testing.assert_array_equal(labels, [0, 0, 0, 1])


def test_empty_and_single() -> None:
    assert dbscan_labels(radius_graph(np.zeros((0, 2)), 1.0)).size == 0
    np.testing.assert_array_equal(dbscan_labels(radius_graph(np.zeros((1, 2)), 1.0), 3), [0])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-5, 50), min_size=0, max_size=30))
def test_canonical_labels_keeps_the_partition(raw: list[int]) -> None:
    labels = np.array(raw, dtype=np.int64)
    out = canonical_labels(labels)
    assert _same_partition(out, labels)
    assert _is_canonical(out)


def test_a_border_point_between_two_clusters_joins_one_of_them() -> None:
    left = [[-1.0, 0.0], [-1.3, 0.2], [-1.3, -0.2], [-1.6, 0.0]]
    right = [[-x, y] for x, y in left]
    pos = np.array([*left, [0.0, 0.0], *right])  # index 4 reaches both cores at exactly 1 m
    for perm_seed in range(5):
        perm = np.random.default_rng(perm_seed).permutation(pos.shape[0])
        _check_against_sklearn(pos[perm], 1.0 + 1e-9, 4)
    labels = dbscan_labels(radius_graph(pos, 1.0 + 1e-9), 4)
    assert len(set(labels[:4].tolist())) == 1
    assert len(set(labels[5:].tolist())) == 1
    assert labels[0] != labels[5]
    assert labels[4] in (labels[0], labels[5])
