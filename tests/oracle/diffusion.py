"""Adapt-then-combine diffusion of the group velocity v^g, eqs. (3), (4) and (17)."""

from __future__ import annotations

import numpy as np

from tests.oracle.geometry import FloatArray
from tests.oracle.neighbours import NeighbourGraph


def metropolis_weights(graph: NeighbourGraph) -> tuple[FloatArray, FloatArray]:
    """Metropolis combination weights over the graph: (per-edge a_lk, per-node a_kk).

    a_lk = 1 / (1 + max(n_k, n_l)) for each link and a_kk = 1 - sum_l a_lk, so every row sums to
    one over N_k (eq. 3) and the matrix is symmetric, hence doubly stochastic: the consensus is
    the cluster's average. The graph must hold only intra-cluster edges, which makes each
    cluster run its own diffusion.
    """
    deg = graph.degree()
    edge: FloatArray = 1.0 / (
        1.0 + np.maximum(np.take(deg, graph.i), np.take(deg, graph.j)).astype(np.float64)
    )
    self_w: FloatArray = 1.0 - (
        np.bincount(graph.i, weights=edge, minlength=graph.n)
        + np.bincount(graph.j, weights=edge, minlength=graph.n)
    ).astype(np.float64)
    return edge, self_w


def combine(
    graph: NeighbourGraph, edge_w: FloatArray, self_w: FloatArray, psi: FloatArray
) -> FloatArray:
    """w_k = sum_{l in N_k} a_lk psi_l, the combine step of eq. (4) with symmetric weights."""
    out = self_w[:, None] * psi
    for axis in range(psi.shape[1]):
        col = np.ascontiguousarray(psi[:, axis])
        out[:, axis] += np.bincount(
            graph.i, weights=edge_w * np.take(col, graph.j), minlength=graph.n
        ) + np.bincount(graph.j, weights=edge_w * np.take(col, graph.i), minlength=graph.n)
    return out


def atc_group_velocity(
    graph: NeighbourGraph, vg_prev: FloatArray, v: FloatArray, mu: float
) -> FloatArray:
    """Eq. (17): psi_i = (1 - mu) v^g_{i,k-1} + mu v_i, then v^g_i = sum_l a_li psi_l."""
    edge_w, self_w = metropolis_weights(graph)
    psi = (1.0 - mu) * vg_prev + mu * v
    return combine(graph, edge_w, self_w, psi)
