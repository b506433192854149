"""Reunion of split sub-networks: edge UAVs (eq. 13, Table 1) and their pull v^b (eq. 14).

Algorithm 2's body is missing from the paper; this is the reading of NOTES.md, run every tick:
the neighbours within range are recomputed, DBSCAN relabels the clusters, then for each UAV k
(i) l-hat is the nearest UAV of another cluster within the reunion range (eq. 14's candidate);
(ii) k expresses each cluster-mate l in the frame W whose first axis points at l-hat,
x^k_l = W^T (x_l - x_k) (eq. 13), and reads Table 1: a mate with first coordinate > 0 is in front;
(iii) k is an edge UAV of its cluster toward l-hat when no mate lies in front of it, within 60
degrees of that direction (so neighbours beside it on the same front do not disqualify it);
(iv) an edge UAV gets v^b = u(x_l-hat - x_k), every other UAV v^b = 0 (eq. 14). The rest of the
cluster follows through the diffusion of v^g (eq. 17).
The frame uses the direction to l-hat rather than the UAV's velocity: it asks "is anyone of my
cluster between me and the other cluster", which is what the pull needs.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from tests.oracle.geometry import FloatArray, IntArray, unit
from tests.oracle.neighbours import NeighbourGraph

_FRONT_COS = 0.5  # cos 60 deg: the cone in which a cluster-mate counts as "in front"


_SMALL = 16  # clusters up to this size are served by one k-nearest query of the whole fleet


def nearest_other_cluster(
    pos: FloatArray, labels: IntArray, n_clusters: int, reunion_range: float
) -> tuple[IntArray, FloatArray]:
    """For each UAV, the index of (and distance to) the nearest UAV in another cluster, -1 and
    inf if none is within the reunion range.

    Exact, in two passes that keep an attack's many one-UAV clusters cheap: the members of small
    clusters (size s <= _SMALL) query the whole fleet for their s + 1 nearest points, among which
    the nearest outsider must be; each large cluster queries a tree of everyone outside it.
    """
    n = pos.shape[0]
    best_d = np.full(n, np.inf)
    best_i = np.full(n, -1, dtype=np.int64)
    if n_clusters < 2:
        return best_i, best_d
    sizes = np.bincount(labels, minlength=n_clusters)
    small = np.flatnonzero(sizes[labels] <= _SMALL)
    if small.size:
        k = min(int(sizes[labels[small]].max()) + 1, n)
        tree = cKDTree(pos, balanced_tree=False, compact_nodes=False)
        d, j = tree.query(pos[small], k=k, distance_upper_bound=reunion_range)
        d = d.reshape(small.size, k)
        j = j.reshape(small.size, k)
        found = j < n
        outsider = found & (labels[np.where(found, j, 0)] != labels[small][:, None])
        first = np.argmax(outsider, axis=1)
        rows = np.arange(small.size)
        has = outsider[rows, first]
        best_i[small[has]] = j[rows, first][has]
        best_d[small[has]] = d[rows, first][has]
    for c in np.flatnonzero(sizes > _SMALL):
        members = np.flatnonzero(labels == c)
        others = np.flatnonzero(labels != c)
        d1, k1 = cKDTree(pos[others]).query(pos[members], distance_upper_bound=reunion_range)
        found1 = np.isfinite(d1)
        best_d[members[found1]] = d1[found1]
        best_i[members[found1]] = others[k1[found1]]
    return best_i, best_d


def reunion_velocity(
    pos: FloatArray,
    graph: NeighbourGraph,
    labels: IntArray,
    n_clusters: int,
    reunion_range: float,
) -> FloatArray:
    """v^b of eq. (14) for each UAV; `graph` holds intra-cluster edges only."""
    n = pos.shape[0]
    vb = np.zeros((n, 2))
    target_idx, _ = nearest_other_cluster(pos, labels, n_clusters, reunion_range)
    has = target_idx >= 0
    if not has.any():
        return vb
    toward = np.zeros((n, 2))
    toward[has] = unit(pos[target_idx[has]] - pos[has])
    # Table 1 on eq. (13): first coordinate of x^k_l = toward_k . (x_l - x_k).
    dist = np.maximum(graph.dist, 1e-9)
    front_of_i = np.einsum("ij,ij->i", toward[graph.i], graph.offset) > _FRONT_COS * dist
    front_of_j = np.einsum("ij,ij->i", toward[graph.j], -graph.offset) > _FRONT_COS * dist
    blocked = np.zeros(n, dtype=bool)
    blocked[graph.i[front_of_i]] = True
    blocked[graph.j[front_of_j]] = True
    edge = has & ~blocked
    vb[edge] = toward[edge]
    return vb
