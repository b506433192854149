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

from swarmd.core.geometry import FloatArray, IntArray, unit2
from swarmd.core.jit import njit
from swarmd.core.neighbours import NeighbourGraph

FRONT_COS = 0.5  # cos 60 deg: the cone in which a cluster-mate counts as "in front"


@njit
def _sweep(
    q: float, qx: float, qy: float, keys: FloatArray, order: IntArray, pos: FloatArray,
    best_d2: float, best_i: int,
) -> tuple[float, int]:  # fmt: skip
    """Nearest of a cluster's points to (qx, qy), scanning them outward from coordinate q in
    `order` (sorted by `keys`, one axis), stopping once that axis alone is farther than the
    best found (`best_i` -1: none yet, `best_d2` the bound); ties go to the lower index."""
    m = order.shape[0]
    start = np.searchsorted(keys, q)
    for direction in (1, -1):
        a = start if direction == 1 else start - 1
        while 0 <= a < m:
            gap = keys[a] - q
            if gap * gap > best_d2:
                break
            p = order[a]
            dx, dy = pos[p, 0] - qx, pos[p, 1] - qy
            d2 = dx * dx + dy * dy
            if d2 < best_d2 or (d2 == best_d2 and (best_i < 0 or p < best_i)):
                best_d2, best_i = d2, p
            a += direction
    return best_d2, best_i


@njit
def nearest_other_cluster(
    pos: FloatArray, labels: IntArray, n_clusters: int, reunion_range: float
) -> tuple[IntArray, FloatArray]:
    """For each UAV, the index of (and distance to) the nearest UAV in another cluster, -1 and
    inf if none is within the reunion range (ties: the lower index).

    Exact and cheap for an attack's scatter of one-UAV clusters and for two large halves alike:
    each cluster keeps its bounding box and its members sorted by x and by y; a UAV visits the
    other clusters whose box is nearer than its best so far, nearest box first, and sweeps each
    along the axis on which the box lies farther from it, stopping once that axis alone is
    farther than the best."""
    n = pos.shape[0]
    best_d = np.full(n, np.inf)
    best_i = np.full(n, -1, np.int64)
    if n_clusters < 2:
        return best_i, best_d
    size = np.zeros(n_clusters, np.int64)
    for k in range(n):
        size[labels[k]] += 1
    first = np.zeros(n_clusters + 1, np.int64)
    for c in range(n_clusters):
        first[c + 1] = first[c] + size[c]
    members = np.empty(n, np.int64)  # cluster c's members at first[c]:first[c + 1]
    fill = first[:-1].copy()
    for k in range(n):
        members[fill[labels[k]]] = k
        fill[labels[k]] += 1
    box = np.empty((n_clusters, 4))  # x min, x max, y min, y max
    by_x = np.empty(n, np.int64)
    by_y = np.empty(n, np.int64)
    key_x = np.empty(n)
    key_y = np.empty(n)
    for c in range(n_clusters):
        lo, hi = first[c], first[c + 1]
        mem = members[lo:hi]
        xs, ys = pos[mem, 0], pos[mem, 1]
        box[c, 0], box[c, 1], box[c, 2], box[c, 3] = xs.min(), xs.max(), ys.min(), ys.max()
        ox, oy = np.argsort(xs, kind="mergesort"), np.argsort(ys, kind="mergesort")
        by_x[lo:hi], key_x[lo:hi] = mem[ox], xs[ox]
        by_y[lo:hi], key_y[lo:hi] = mem[oy], ys[oy]
    limit = reunion_range * reunion_range
    gaps = np.empty(n_clusters)
    along_x = np.empty(n_clusters, np.bool_)  # the box lies farther along x than along y
    for k in range(n):
        qx, qy, own = pos[k, 0], pos[k, 1], labels[k]
        for c in range(n_clusters):
            gx = max(box[c, 0] - qx, qx - box[c, 1], 0.0)
            gy = max(box[c, 2] - qy, qy - box[c, 3], 0.0)
            gaps[c] = gx * gx + gy * gy
            along_x[c] = gx >= gy
        d2, idx = limit, -1  # the search is bounded by the reunion range from the start
        for c in np.argsort(gaps):
            if c == own:
                continue
            if gaps[c] > d2:
                break
            lo, hi = first[c], first[c + 1]
            if along_x[c]:
                d2, idx = _sweep(qx, qx, qy, key_x[lo:hi], by_x[lo:hi], pos, d2, idx)
            else:
                d2, idx = _sweep(qy, qx, qy, key_y[lo:hi], by_y[lo:hi], pos, d2, idx)
        if idx >= 0:
            d = np.sqrt(d2)
            if d <= reunion_range:
                best_d[k], best_i[k] = d, idx
    return best_i, best_d


@njit
def edge_pull(pos: FloatArray, graph: NeighbourGraph, other: IntArray) -> FloatArray:
    """v^b of eq. (14) given each UAV's nearest outsider `other` (-1 if none): edge UAVs (no
    cluster-mate in front, Table 1 on eq. 13) pull toward it; `graph` holds intra-cluster
    edges only."""
    n = pos.shape[0]
    toward = np.zeros((n, 2))
    for k in range(n):
        if other[k] >= 0:
            toward[k, 0], toward[k, 1] = unit2(
                pos[other[k], 0] - pos[k, 0], pos[other[k], 1] - pos[k, 1]
            )
    blocked = np.zeros(n, np.bool_)
    for e in range(graph.i.shape[0]):
        i, j = graph.i[e], graph.j[e]
        d = max(graph.dist[e], 1e-9)
        ahead = toward[i, 0] * graph.offset[e, 0] + toward[i, 1] * graph.offset[e, 1]
        if ahead > FRONT_COS * d:
            blocked[i] = True
        if -(toward[j, 0] * graph.offset[e, 0] + toward[j, 1] * graph.offset[e, 1]) > FRONT_COS * d:
            blocked[j] = True
    vb = np.zeros((n, 2))
    for k in range(n):
        if other[k] >= 0 and not blocked[k]:
            vb[k, 0], vb[k, 1] = toward[k, 0], toward[k, 1]
    return vb


@njit
def reunion_velocity(
    pos: FloatArray,
    graph: NeighbourGraph,
    labels: IntArray,
    n_clusters: int,
    reunion_range: float,
) -> FloatArray:
    """v^b of eq. (14) for each UAV: the nearest other cluster, then the edge UAVs' pull."""
    other, _ = nearest_other_cluster(pos, labels, n_clusters, reunion_range)
    return edge_pull(pos, graph, other)
