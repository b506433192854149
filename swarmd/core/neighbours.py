"""One radius-neighbour graph per tick, shared by coherence, diffusion, clustering and reunion.

Built once by a cell list at the communication range R of Section III-A:
N_k = {l != k : ||x_k - x_l|| <= R}. Laws that need a smaller neighbourhood (the social one of
eq. 16) filter its edges by distance instead of searching again.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.jit import njit


class NeighbourGraph(NamedTuple):
    """Undirected edges (i < j) between n nodes within `radius`, with offsets x_j - x_i."""

    n: int
    radius: float
    i: IntArray
    j: IntArray
    dist: FloatArray
    offset: FloatArray  # (E, 2) x_j - x_i

    def degree(self, mask: BoolArray | None = None) -> IntArray:
        """Neighbours per node, counting only the edges in `mask` if given."""
        keep = np.ones(self.i.shape[0], dtype=bool) if mask is None else mask
        return degrees(self, np.ascontiguousarray(keep, dtype=bool))

    def nearest_distance(self) -> FloatArray:
        """Distance to the nearest neighbour within `radius`; inf for an isolated node."""
        return nearest_distance(self)

    def restrict(self, keep: BoolArray) -> NeighbourGraph:
        """The same nodes with only the edges in `keep`."""
        e = np.flatnonzero(keep)
        return NeighbourGraph(
            self.n,
            self.radius,
            np.take(self.i, e),
            np.take(self.j, e),
            np.take(self.dist, e),
            np.take(self.offset, e, axis=0),
        )


@njit
def degrees(graph: NeighbourGraph, keep: BoolArray) -> IntArray:
    """Neighbours per node over the edges in `keep`."""
    out = np.zeros(graph.n, np.int64)
    for e in range(graph.i.shape[0]):
        if keep[e]:
            out[graph.i[e]] += 1
            out[graph.j[e]] += 1
    return out


@njit
def _scan(
    spos: FloatArray,
    order: IntArray,
    skey: IntArray,
    span: int,
    r2: float,
    ei: IntArray,
    ej: IntArray,
) -> int:
    """Visit every pair of points in the same or neighbouring cells once; write those within
    the radius into (ei, ej) while there is room, and return how many there are (more than
    the room: the caller scans again with enough). `spos` holds the points in cell order
    (contiguous cells), `order` their original index."""
    n = spos.shape[0]
    room = ei.shape[0]
    m = 0
    start = 0
    while start < n:
        ck = skey[start]
        stop = start
        while stop < n and skey[stop] == ck:
            stop += 1
        for ddx in range(-1, 2):
            for ddy in range(-1, 2):
                nk = ck + ddx * span + ddy
                if nk < ck:
                    continue  # each pair of distinct cells once: from the lower key
                lo = start if nk == ck else np.searchsorted(skey, nk)
                if lo >= n or skey[lo] != nk:
                    continue
                hi = lo
                while hi < n and skey[hi] == nk:
                    hi += 1
                for a in range(start, stop):
                    px, py = spos[a, 0], spos[a, 1]
                    for b in range(a + 1 if nk == ck else lo, hi):
                        dx = spos[b, 0] - px
                        dy = spos[b, 1] - py
                        if dx * dx + dy * dy <= r2:
                            if m < room:
                                p, q = order[a], order[b]
                                ei[m], ej[m] = min(p, q), max(p, q)
                            m += 1
        start = stop
    return m


@njit
def radius_graph(pos: FloatArray, radius: float) -> NeighbourGraph:
    """Every pair of (n, 2) positions with ||x_j - x_i|| <= radius (inclusive), i < j, at once.

    Points are binned into square cells of side `radius` and sorted by cell; each cell is paired
    with itself and its eight neighbours, found by binary search in the sorted cell keys. One
    pass writes the pairs into room for 8 per point (a 4 m lattice has 6 within 8 m); a fleet
    packed denser is scanned again with room for all (cheaper than growing arrays in the
    loop)."""
    n = pos.shape[0]
    if n < 2 or not radius > 0.0:
        return NeighbourGraph(
            n, radius, np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty((0, 2))
        )
    inv = 1.0 / radius
    cx = np.empty(n, np.int64)
    cy = np.empty(n, np.int64)
    for k in range(n):
        cx[k] = np.int64(np.floor(pos[k, 0] * inv))
        cy[k] = np.int64(np.floor(pos[k, 1] * inv))
    ox, oy = cx.min(), cy.min()
    span = cy.max() - oy + 3
    key = (cx - ox + 1) * span + (cy - oy + 1)
    order = np.argsort(key, kind="mergesort")
    skey = key[order]
    r2 = radius * radius
    spos = np.empty((n, 2))
    for a in range(n):
        spos[a, 0], spos[a, 1] = pos[order[a], 0], pos[order[a], 1]
    ei = np.empty(8 * n, np.int64)
    ej = np.empty(8 * n, np.int64)
    m = _scan(spos, order, skey, span, r2, ei, ej)
    if m > ei.shape[0]:
        ei = np.empty(m, np.int64)
        ej = np.empty(m, np.int64)
        _scan(spos, order, skey, span, r2, ei, ej)
    ei, ej = ei[:m], ej[:m]
    offset = np.empty((m, 2))
    dist = np.empty(m)
    for e in range(m):
        dx = pos[ej[e], 0] - pos[ei[e], 0]
        dy = pos[ej[e], 1] - pos[ei[e], 1]
        offset[e, 0], offset[e, 1] = dx, dy
        dist[e] = np.sqrt(dx * dx + dy * dy)
    return NeighbourGraph(n, radius, ei, ej, dist, offset)


@njit
def nearest_distance(graph: NeighbourGraph) -> FloatArray:
    """Distance to the nearest neighbour in the graph; inf for an isolated node."""
    out = np.full(graph.n, np.inf)
    for e in range(graph.i.shape[0]):
        a, b, d = graph.i[e], graph.j[e], graph.dist[e]
        out[a] = min(out[a], d)
        out[b] = min(out[b], d)
    return out
