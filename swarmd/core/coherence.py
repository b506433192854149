"""Coherent motion: the spacing goal (eq. 15) and the separation/cohesion potential (eq. 16),
between neighbours and from the bodies out of the network (live: vehicles whose telemetry went
stale, still in the air), whose separation is the same spring."""

from __future__ import annotations

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray
from swarmd.core.jit import njit
from swarmd.core.neighbours import NeighbourGraph


@njit
def spring(d: float, r: float, cohesion: float) -> float:
    """The gain g of eq. (16)'s spring between two UAVs d apart, the term being g (x_l - x_i):
    g = 1 - r/d, so the term is (d - r) u(x_l - x_i), repulsive within r and bounded as d -> 0
    (zero at d = 0, which has no direction); the attractive half (d > r) weighted by
    `cohesion`."""
    if d <= 1e-9:
        return 0.0
    gain = 1.0 - r / d
    return gain * cohesion if gain > 0.0 else gain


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
        gain = spring(d, r, cohesion)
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
def body_separation(pos: FloatArray, bodies: FloatArray, r: float) -> FloatArray:
    """The repulsive half of eq. (16)'s springs from each body within r, one (n, 2) row per UAV
    at `pos`: sum_b (d_b - r) u(x_b - x_i) over the bodies b closer than r, pointing away from
    each. A body is not a neighbour: it never attracts, and its spring is added whole rather
    than averaged into delta_i, since it does not move apart in turn (two neighbours each fly
    their share of the separation; a body flies none of it)."""
    n, m = pos.shape[0], bodies.shape[0]
    out = np.zeros((n, 2))
    for k in range(n):
        for b in range(m):
            dx, dy = bodies[b, 0] - pos[k, 0], bodies[b, 1] - pos[k, 1]
            d = np.sqrt(dx * dx + dy * dy)
            if d < r:
                gain = spring(d, r, 1.0)
                out[k, 0] += gain * dx
                out[k, 1] += gain * dy
    return out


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
