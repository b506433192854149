"""Coherent motion: the spacing goal (eq. 15) and the separation/cohesion potential (eq. 16)."""

from __future__ import annotations

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray
from swarmd.core.jit import njit
from swarmd.core.neighbours import NeighbourGraph


@njit
def spacing_potential(
    graph: NeighbourGraph, r: float, social_range: float, cohesion: float
) -> FloatArray:
    """delta_i of eq. (16), one (n, 2) row per UAV.

    delta_i = 1/(|N_i| - 1) sum_{l in N_i \\ i} (1 - r/||x_l - x_i||)(x_l - x_i): a unit spring
    toward distance r with each social neighbour (the edges no longer than `social_range`;
    |N_i| counts i itself, so the divisor is the number of neighbours). The term equals
    (d - r) u(x_l - x_i), bounded as d -> 0. The attractive half (d > r) is weighted by
    `cohesion` (1 in the paper). A UAV with no social neighbour but some in the graph (its
    communication neighbours: the paper's N_i) takes the springs to those instead, all of them
    attractive: without them a UAV that regroups just beyond the social range, within
    communication range, is pulled by nothing and the gap closes over minutes. The social range
    should be close to r + eps (NOTES.md): a wider one also ties each UAV to its lattice diagonals
    (r sqrt 2) with springs of rest length r, and the lattice settles compressed below r - eps.
    """
    n = graph.n
    total = np.zeros((n, 2))
    count = np.zeros(n)
    for e in range(graph.i.shape[0]):
        d = graph.dist[e]
        if d > social_range:
            continue
        gain = 1.0 - r / max(d, 1e-9) if d > 1e-9 else 0.0
        if gain > 0.0:
            gain *= cohesion
        i, j = graph.i[e], graph.j[e]
        total[i, 0] += gain * graph.offset[e, 0]
        total[i, 1] += gain * graph.offset[e, 1]
        total[j, 0] -= gain * graph.offset[e, 0]
        total[j, 1] -= gain * graph.offset[e, 1]
        count[i] += 1.0
        count[j] += 1.0
    far = np.zeros(n)
    for e in range(graph.i.shape[0]):
        d = graph.dist[e]
        if d <= social_range:
            continue
        i, j = graph.i[e], graph.j[e]
        gain = cohesion * (1.0 - r / d)
        if count[i] == 0.0:
            total[i, 0] += gain * graph.offset[e, 0]
            total[i, 1] += gain * graph.offset[e, 1]
            far[i] += 1.0
        if count[j] == 0.0:
            total[j, 0] -= gain * graph.offset[e, 0]
            total[j, 1] -= gain * graph.offset[e, 1]
            far[j] += 1.0
    for k in range(n):
        c = max(count[k] + far[k], 1.0)
        total[k, 0] /= c
        total[k, 1] /= c
    return total


@njit
def in_band(nearest: float, r: float, eps: float) -> bool:
    """Eq. (15) judged on the nearest neighbour: r - eps <= d <= r + eps."""
    return r - eps <= nearest <= r + eps


@njit
def _in_band_all(nearest: FloatArray, r: float, eps: float) -> BoolArray:
    out = np.empty(nearest.shape[0], np.bool_)
    for k in range(nearest.shape[0]):
        out[k] = in_band(nearest[k], r, eps)
    return out


def in_spacing_band(nearest: FloatArray, r: float, eps: float) -> BoolArray:
    """`in_band` for nearest-neighbour distances of any shape."""
    d = np.asarray(nearest, dtype=np.float64)
    out: BoolArray = _in_band_all(d.reshape(-1), r, eps).reshape(d.shape)
    return out
