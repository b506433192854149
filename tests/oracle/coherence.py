"""Coherent motion: the spacing goal (eq. 15) and the separation/cohesion potential (eq. 16),
between neighbours and from the bodies out of the network."""

from __future__ import annotations

import numpy as np

from tests.oracle.geometry import BoolArray, FloatArray
from tests.oracle.neighbours import NeighbourGraph, scatter_sum


def social_edges(graph: NeighbourGraph, social_range: float) -> BoolArray:
    """Edges of the social neighbourhood N_i of eq. (16), a sub-graph of the radius graph."""
    return graph.dist <= social_range


def spacing_potential(
    graph: NeighbourGraph, r: float, social: BoolArray, cohesion: float = 1.0
) -> FloatArray:
    """delta_i of eq. (16), one (n, 2) row per UAV.

    delta_i = 1/(|N_i| - 1) sum_{l in N_i \\ i} (1 - r/||x_l - x_i||)(x_l - x_i): a unit spring
    toward distance r with each social neighbour (|N_i| counts i itself, so the divisor is the
    number of neighbours). The term equals (d - r) u(x_l - x_i), bounded as d -> 0. A UAV
    without social neighbours gets zero. The social range should be close to r + eps
    (NOTES.md): a wider one also ties each UAV to its lattice diagonals (r sqrt 2) with springs
    of rest length r, and the lattice settles compressed below r - eps.
    """
    sub = graph.restrict(social)
    safe = np.maximum(sub.dist, 1e-9)
    gain = np.where(sub.dist > 1e-9, 1.0 - r / safe, 0.0)
    gain = np.where(gain > 0.0, cohesion * gain, gain)
    total = scatter_sum(sub, gain[:, None] * sub.offset)
    count = sub.degree()
    # A UAV with no social neighbour takes the (attractive) springs to its other neighbours.
    alone = count == 0
    far = graph.restrict(~social)
    far_gain = cohesion * (1.0 - r / np.maximum(far.dist, 1e-9))
    spring = far_gain[:, None] * far.offset
    alone_i, alone_j = alone[far.i], alone[far.j]
    np.add.at(total, far.i[alone_i], spring[alone_i])
    np.subtract.at(total, far.j[alone_j], spring[alone_j])
    far_count = np.bincount(far.i[alone_i], minlength=graph.n) + np.bincount(
        far.j[alone_j], minlength=graph.n
    )
    return total / np.maximum(count + far_count, 1)[:, None]


def body_separation(pos: FloatArray, bodies: FloatArray, r: float) -> FloatArray:
    """Eq. (16)'s repulsive springs (d - r) u(x_b - x_i) from every body b closer than r, summed
    whole (not averaged: a body is no neighbour), one (n, 2) row per UAV at `pos`."""
    offset = np.reshape(bodies, (1, -1, 2)) - pos[:, None, :]  # (n, B, 2)
    d = np.linalg.norm(offset, axis=2)
    gain = np.where((d < r) & (d > 1e-9), 1.0 - r / np.maximum(d, 1e-9), 0.0)
    out: FloatArray = (gain[..., None] * offset).sum(axis=1)
    return out


def in_spacing_band(nearest: FloatArray, r: float, eps: float) -> BoolArray:
    """Eq. (15) judged on the nearest neighbour: r - eps <= d <= r + eps."""
    return (nearest >= r - eps) & (nearest <= r + eps)
