"""Compiled twins of swarmd.core.neighbours and swarmd.core.clustering (min_samples = 1): the
tick's radius graph by a cell list, its connected components by union-find, canonical labels.

Same results as the reference (tests/unit/test_kernel_guidance.py): every pair within the
radius (inclusive), i < j, in another order; components numbered in order of their lowest member.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from swarmd.kernel import CACHE

NJIT: dict[str, Any] = {"cache": CACHE, "nogil": True, "fastmath": False, "error_model": "numpy"}


@numba.njit(**NJIT)
def _scan(spos: Any, order: Any, skey: Any, span: int, r2: float, ei: Any, ej: Any) -> int:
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


@numba.njit(**NJIT)
def radius_pairs(pos: Any, radius: float) -> tuple[Any, Any, Any, Any]:
    """(i, j, dist, offset) of every pair with ||x_j - x_i|| <= radius, i < j, offset x_j - x_i.

    Points are binned into square cells of side `radius` and sorted by cell; each cell is paired
    with itself and its eight neighbours, found by binary search in the sorted cell keys. One
    pass writes the pairs into room for 8 per point (a 4 m lattice has 6 within 8 m); a fleet
    packed denser is scanned again with room for all (cheaper than growing arrays in the
    loop)."""
    n = pos.shape[0]
    if n < 2 or not radius > 0.0:
        return np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty((0, 2))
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
    return ei, ej, dist, offset


@numba.njit(**NJIT)
def _find(parent: Any, k: int) -> int:
    root = k
    while parent[root] != root:
        root = parent[root]
    while parent[k] != root:  # path compression
        parent[k], k = root, parent[k]
    return root


@numba.njit(**NJIT)
def component_labels(n: int, ei: Any, ej: Any) -> tuple[Any, int]:
    """Canonical connected-component labels (clusters numbered by their lowest member) and
    their count. Unions keep the lower index as the root, so a root is its component's lowest
    member and labels can be handed out in one pass in index order."""
    parent = np.arange(n)
    for e in range(ei.shape[0]):
        a = _find(parent, ei[e])
        b = _find(parent, ej[e])
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    labels = np.empty(n, np.int64)
    count = 0
    for k in range(n):
        root = _find(parent, k)
        if root == k:
            labels[k] = count
            count += 1
        else:
            labels[k] = labels[root]
    return labels, count


@numba.njit(**NJIT)
def nearest_distance(n: int, ei: Any, ej: Any, dist: Any) -> Any:
    """Distance to the nearest neighbour in the graph; inf for an isolated node."""
    out = np.full(n, np.inf)
    for e in range(ei.shape[0]):
        d = dist[e]
        out[ei[e]] = min(out[ei[e]], d)
        out[ej[e]] = min(out[ej[e]], d)
    return out
