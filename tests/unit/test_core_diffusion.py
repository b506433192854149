"""Metropolis weights (eq. 3) and adapt-then-combine diffusion of v^g (eqs. 4, 17)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from swarmd.core.diffusion import atc_group_velocity, combine, metropolis_weights
from swarmd.core.neighbours import NeighbourGraph, radius_graph


def dense_weights(g: NeighbourGraph) -> np.ndarray:
    """The combination matrix A (a_kl) as a dense array, from the per-edge/per-node weights."""
    edge, self_w = metropolis_weights(g)
    a = np.diag(self_w)
    a[g.i, g.j] = edge
    a[g.j, g.i] = edge
    return a


graphs = st.tuples(
    st.integers(1, 30), st.integers(0, 2**32 - 1), st.floats(1.0, 8.0, allow_nan=False)
)


def _graph(n: int, seed: int, radius: float) -> tuple[np.ndarray, NeighbourGraph]:
    pos = np.random.default_rng(seed).uniform(0.0, 25.0, (n, 2))
    return pos, radius_graph(pos, radius)


@settings(max_examples=80, deadline=None)
@given(graphs)
def test_metropolis_rows_sum_to_one_nonnegative_symmetric(cfg: tuple[int, int, float]) -> None:
    _, g = _graph(*cfg)
    a = dense_weights(g)
    np.testing.assert_allclose(a.sum(axis=1), 1.0, atol=1e-12)  # eq. (3)
    np.testing.assert_allclose(a.sum(axis=0), 1.0, atol=1e-12)  # doubly stochastic
    assert np.all(a >= 0.0)
    np.testing.assert_array_equal(a, a.T)
    # Zero outside N_k: a_kl > 0 only for linked pairs (and the diagonal).
    linked = np.eye(g.n, dtype=bool)
    linked[g.i, g.j] = linked[g.j, g.i] = True
    assert np.all(a[~linked] == 0.0)
    # Metropolis rule on each link: 1 / (1 + max degree), independent of the core's bincounts.
    deg = linked.sum(axis=1) - 1
    for i, j in zip(g.i, g.j, strict=True):
        assert a[i, j] == 1.0 / (1.0 + max(deg[i], deg[j]))
    # Self weights are strictly positive (aperiodic chain), so consensus converges.
    assert np.all(np.diag(a) > 0.0)


@settings(max_examples=60, deadline=None)
@given(graphs, st.integers(0, 2**32 - 1))
def test_combine_is_the_matrix_product(cfg: tuple[int, int, float], vseed: int) -> None:
    _, g = _graph(*cfg)
    psi = np.random.default_rng(vseed).normal(size=(g.n, 2))
    edge, self_w = metropolis_weights(g)
    np.testing.assert_allclose(combine(g, edge, self_w, psi), dense_weights(g) @ psi, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(graphs, st.integers(0, 2**32 - 1), st.floats(0.1, 1.0, allow_nan=False))
def test_repeated_atc_reaches_each_components_average(
    cfg: tuple[int, int, float], vseed: int, mu: float
) -> None:
    """Fed back on itself, eq. (17) is x <- A x: per-cluster consensus on each average.

    The error to the component's average contracts at least as fast as the component's second
    largest eigenvalue modulus of A (A symmetric), computed here with numpy.
    """
    _, g = _graph(*cfg)
    v0 = np.random.default_rng(vseed).normal(size=(g.n, 2))
    x = v0.copy()
    steps = 300
    for _ in range(steps):
        x = atc_group_velocity(g, x, x, mu)
    adj = csr_matrix((np.ones(g.i.size), (g.i, g.j)), shape=(g.n, g.n))
    _, comp = connected_components(adj, directed=False)
    a = dense_weights(g)
    for c in np.unique(comp):
        members = comp == c
        mean = v0[members].mean(axis=0)
        # The average is conserved (doubly stochastic weights) ...
        np.testing.assert_allclose(x[members].mean(axis=0), mean, atol=1e-9)
        # ... and the disagreement shrinks by the spectral rate.
        eig = np.sort(np.abs(np.linalg.eigvalsh(a[np.ix_(members, members)])))[::-1]
        rate = eig[1] if eig.size > 1 else 0.0
        assert rate < 1.0  # connected component: consensus is reached
        before = np.linalg.norm(v0[members] - mean)
        after = np.linalg.norm(x[members] - mean)
        assert after <= rate**steps * before + 1e-9
    # Small components are at their average outright.
    for c in np.unique(comp):
        members = comp == c
        if members.sum() <= 4:
            np.testing.assert_allclose(
                x[members], np.broadcast_to(v0[members].mean(axis=0), x[members].shape), atol=1e-6
            )


def test_two_disconnected_groups_reach_their_own_averages() -> None:
    left = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    right = left + np.array([50.0, 0.0])
    g = radius_graph(np.vstack((left, right)), 1.5)
    v = np.array(
        [
            [1.0, 0.0],
            [3.0, 0.0],
            [5.0, 2.0],
            [-1.0, 2.0],
            [0.0, -4.0],
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 0.0],
        ]
    )
    x = v.copy()
    for _ in range(400):
        x = atc_group_velocity(g, x, x, 1.0)
    np.testing.assert_allclose(x[:4], np.tile(v[:4].mean(axis=0), (4, 1)), atol=1e-9)
    np.testing.assert_allclose(x[4:], np.tile(v[4:].mean(axis=0), (4, 1)), atol=1e-9)
    # Not the global average.
    assert not np.allclose(x[0], v.mean(axis=0))


def test_atc_adapts_then_combines() -> None:
    """Eq. (17): psi = (1 - mu) v^g_prev + mu v, then one combine step."""
    g = radius_graph(np.array([[0.0, 0.0], [1.0, 0.0]]), 2.0)
    vg = np.array([[2.0, 0.0], [0.0, 0.0]])
    v = np.array([[0.0, 0.0], [0.0, 4.0]])
    out = atc_group_velocity(g, vg, v, 0.25)
    # psi = [[1.5, 0], [0, 1]]; both have degree 1: a_01 = 1/2, a_00 = a_11 = 1/2.
    np.testing.assert_allclose(out, [[0.75, 0.5], [0.75, 0.5]])


def test_isolated_uav_keeps_its_adapted_velocity() -> None:
    g = radius_graph(np.array([[0.0, 0.0]]), 1.0)
    out = atc_group_velocity(g, np.array([[1.0, 1.0]]), np.array([[3.0, -1.0]]), 0.5)
    np.testing.assert_allclose(out, [[2.0, 0.0]])
