"""Adapt-then-combine diffusion of the group velocity v^g, eqs. (3), (4) and (17)."""

from __future__ import annotations

import numpy as np

from swarmd.core.geometry import FloatArray
from swarmd.core.jit import njit
from swarmd.core.neighbours import NeighbourGraph


@njit
def metropolis_weights(graph: NeighbourGraph) -> tuple[FloatArray, FloatArray]:
    """Metropolis combination weights over the graph: (per-edge a_lk, per-node a_kk).

    a_lk = 1 / (1 + max(n_k, n_l)) for each link and a_kk = 1 - sum_l a_lk, so every row sums to
    one over N_k (eq. 3) and the matrix is symmetric, hence doubly stochastic: the consensus is
    the cluster's average. The graph must hold only intra-cluster edges, which makes each
    cluster run its own diffusion.
    """
    m = graph.i.shape[0]
    deg = np.zeros(graph.n)
    for e in range(m):
        deg[graph.i[e]] += 1.0
        deg[graph.j[e]] += 1.0
    edge = np.empty(m)
    self_w = np.ones(graph.n)
    for e in range(m):
        i, j = graph.i[e], graph.j[e]
        edge[e] = 1.0 / (1.0 + max(deg[i], deg[j]))
        self_w[i] -= edge[e]
        self_w[j] -= edge[e]
    return edge, self_w


@njit
def combine(
    graph: NeighbourGraph, edge_w: FloatArray, self_w: FloatArray, psi: FloatArray
) -> FloatArray:
    """w_k = sum_{l in N_k} a_lk psi_l, the combine step of eq. (4) with symmetric weights."""
    out = np.zeros(psi.shape)
    for e in range(graph.i.shape[0]):
        i, j, a = graph.i[e], graph.j[e], edge_w[e]
        for c in range(psi.shape[1]):
            out[i, c] += a * psi[j, c]
            out[j, c] += a * psi[i, c]
    for k in range(graph.n):
        for c in range(psi.shape[1]):
            out[k, c] += self_w[k] * psi[k, c]
    return out


@njit
def atc_velocity(
    graph: NeighbourGraph, edge_w: FloatArray, self_w: FloatArray, vg_prev: FloatArray,
    v: FloatArray, mu: float,
) -> FloatArray:  # fmt: skip
    """Eq. (17) with the weights given: psi_i = (1 - mu) v^g_{i,k-1} + mu v_i, then
    v^g_i = sum_l a_li psi_l."""
    psi = (1.0 - mu) * vg_prev + mu * v
    return combine(graph, edge_w, self_w, psi)


@njit
def atc_group_velocity(
    graph: NeighbourGraph, vg_prev: FloatArray, v: FloatArray, mu: float
) -> FloatArray:
    """Eq. (17) with the Metropolis weights of `graph`."""
    edge_w, self_w = metropolis_weights(graph)
    return atc_velocity(graph, edge_w, self_w, vg_prev, v, mu)
