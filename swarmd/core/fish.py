"""Fish behaviour by zone around the nearest predator, Algorithm 1, eqs. (8)-(10), Fig. 6."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray, IntArray, sign1, unit2
from swarmd.core.jit import njit

ZONE_I = 1  # d > 2 r_p (or no predator sensed): forage toward the target
ZONE_II_III = 2  # r_p < d <= 2 r_p: sidestep the predator's line
ZONE_IV = 4  # d <= r_p: flee


class NearestThreat(NamedTuple):
    """Per UAV: nearest sensed predator (index, -1 if none), its offset X - w^p and distance."""

    index: IntArray  # type: ignore[assignment]  # shadows tuple.index, as the paper names it
    offset: FloatArray  # (n, 2) X_i - w^p_l
    dist: FloatArray  # inf where none is sensed


@njit
def nearest_threat(
    pos: FloatArray, pred_pos: FloatArray, pred_known: BoolArray, sensing_range: float
) -> NearestThreat:
    """Step 5 of Algorithm 1: the nearest predator within sensing range, by each UAV's own
    estimates `pred_pos` (n, P, 2), among those it knows (`pred_known`, (n, P))."""
    n = pos.shape[0]
    idx = np.full(n, -1, np.int64)
    off = np.zeros((n, 2))
    dist = np.full(n, np.inf)
    for k in range(n):
        best, best_d2, bx, by = -1, np.inf, 0.0, 0.0
        for p in range(pred_pos.shape[1]):
            if not pred_known[k, p]:
                continue
            dx = pos[k, 0] - pred_pos[k, p, 0]
            dy = pos[k, 1] - pred_pos[k, p, 1]
            d2 = dx * dx + dy * dy
            if best < 0 or d2 < best_d2:
                best, best_d2, bx, by = p, d2, dx, dy
        if best >= 0:
            d = np.sqrt(best_d2)
            if d <= sensing_range:
                idx[k], dist[k] = best, d
                off[k, 0], off[k, 1] = bx, by
    return NearestThreat(idx, off, dist)


@njit
def zone_of(d: float, r_p: float) -> int:
    """Zone of Fig. 6 at distance d from the nearest sensed predator."""
    if d <= r_p:
        return ZONE_IV
    return ZONE_II_III if d <= 2.0 * r_p else ZONE_I


@njit
def zones(threat: NearestThreat, r_p: float) -> IntArray:
    """Zone of Fig. 6 for each UAV."""
    out = np.empty(threat.dist.shape[0], np.int64)
    for k in range(out.shape[0]):
        out[k] = zone_of(threat.dist[k], r_p)
    return out


@njit
def fish_velocity(
    pos: FloatArray,
    target: FloatArray,
    threat: NearestThreat,
    threat_vel: FloatArray,
    r_p: float,
) -> FloatArray:
    """v^a of Algorithm 1 for each UAV, from its own estimates: of the target (n, 2), and of
    its nearest threat's velocity (n, 2), eq. (22).

    Zone I, eq. (8): u(w^f - X). Zones II-III, eq. (9): c1 u((X - w^p)^perp), a step
    perpendicular to the predator with c1 = sign((X - w^p) . (w^p_k - w^p_{k-1})^perp): the
    rotation that carries the UAV around the predator toward its tail, never along its course
    (the fish "fountain" of Fig. 6). Ahead of the predator this opens the gap to its line of
    approach; behind it, the UAV closes on the wake the predator is leaving. c1 = +1 for a
    predator that has not moved. Zone IV, eq. (10): u(X - w^p)(r_p - d), straight away, harder
    the closer.
    """
    n = pos.shape[0]
    va = np.zeros((n, 2))
    for k in range(n):
        z = zone_of(threat.dist[k], r_p)
        ox, oy = threat.offset[k, 0], threat.offset[k, 1]
        if z == ZONE_II_III:
            c1 = sign1(np.sign(threat_vel[k, 0] * oy - threat_vel[k, 1] * ox))
            ux, uy = unit2(-oy, ox)
            va[k, 0], va[k, 1] = c1 * ux, c1 * uy
        elif z == ZONE_IV:
            ux, uy = unit2(ox, oy)
            gain = r_p - threat.dist[k]
            va[k, 0], va[k, 1] = ux * gain, uy * gain
        else:
            va[k, 0], va[k, 1] = unit2(target[k, 0] - pos[k, 0], target[k, 1] - pos[k, 1])
    return va
