"""One radius-neighbour graph per tick, shared by coherence, diffusion, clustering and reunion.

Built once from a k-d tree (scipy cKDTree) at the communication range R of Section III-A:
N_k = {l != k : ||x_k - x_l|| <= R}. Laws that need a smaller neighbourhood (the social one of
eq. 16) filter its edges by distance instead of searching again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from tests.oracle.geometry import BoolArray, FloatArray, IntArray, norm


@dataclass(frozen=True, slots=True, eq=False)
class NeighbourGraph:
    """Undirected edges (i < j) between n nodes within `radius`, with offsets x_j - x_i."""

    n: int
    radius: float
    i: IntArray
    j: IntArray
    dist: FloatArray
    offset: FloatArray  # (E, 2) x_j - x_i

    def degree(self, mask: BoolArray | None = None) -> IntArray:
        """Neighbours per node, counting only the edges in `mask` if given."""
        w = None if mask is None else mask.astype(np.float64)
        return (
            np.bincount(self.i, weights=w, minlength=self.n)
            + np.bincount(self.j, weights=w, minlength=self.n)
        ).astype(np.int64)

    def nearest_distance(self) -> FloatArray:
        """Distance to the nearest neighbour within `radius`; inf for an isolated node."""
        out = np.full(self.n, np.inf)
        np.minimum.at(out, self.i, self.dist)
        np.minimum.at(out, self.j, self.dist)
        return out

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


def radius_graph(pos: FloatArray, radius: float) -> NeighbourGraph:
    """All pairs of (n, 2) positions closer than `radius` (inclusive), searched once."""
    n = pos.shape[0]
    if n < 2:
        empty_i = np.zeros(0, dtype=np.int64)
        return NeighbourGraph(n, radius, empty_i, empty_i, np.zeros(0), np.zeros((0, 2)))
    # An unbalanced, uncompacted tree builds about 3x faster and queries as fast here.
    tree = cKDTree(pos, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    i = np.ascontiguousarray(pairs[:, 0], dtype=np.int64)
    j = np.ascontiguousarray(pairs[:, 1], dtype=np.int64)
    # np.take on rows is several times faster than fancy indexing on this hot path.
    offset = np.take(pos, j, axis=0) - np.take(pos, i, axis=0)
    return NeighbourGraph(n, radius, i, j, norm(offset), offset)


def scatter_sum(graph: NeighbourGraph, edge_values: FloatArray) -> FloatArray:
    """Sum antisymmetric per-edge vectors onto nodes: +v to i, -v to j (for v defined i -> j)."""
    out = np.zeros((graph.n, edge_values.shape[1]))
    for axis in range(edge_values.shape[1]):
        out[:, axis] = np.bincount(
            graph.i, weights=edge_values[:, axis], minlength=graph.n
        ) - np.bincount(graph.j, weights=edge_values[:, axis], minlength=graph.n)
    return out
