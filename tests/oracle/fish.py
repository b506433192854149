"""Fish behaviour by zone around the nearest predator, Algorithm 1, eqs. (8)-(10), Fig. 6."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tests.oracle.geometry import BoolArray, FloatArray, IntArray, cross2, perp, unit

ZONE_I = 1  # d > 2 r_p (or no predator sensed): forage toward the target
ZONE_II_III = 2  # r_p < d <= 2 r_p: sidestep the predator's line
ZONE_IV = 4  # d <= r_p: flee


@dataclass(frozen=True, slots=True, eq=False)
class NearestThreat:
    """Per UAV: nearest sensed predator (index, -1 if none), its offset X - w^p and distance."""

    index: IntArray
    offset: FloatArray  # (n, 2) X_i - w^p_l
    dist: FloatArray  # inf where none is sensed


def nearest_threat(
    pos: FloatArray, pred_pos: FloatArray, pred_seen: BoolArray, sensing_range: float
) -> NearestThreat:
    """Step 5 of Algorithm 1: the nearest predator, among those the UAV can sense."""
    n = pos.shape[0]
    if pred_pos.shape[0] == 0 or not pred_seen.any():
        return NearestThreat(np.full(n, -1), np.zeros((n, 2)), np.full(n, np.inf))
    dx = pos[:, 0, None] - pred_pos[None, :, 0]  # (n, P)
    dy = pos[:, 1, None] - pred_pos[None, :, 1]
    d2 = np.where(pred_seen[None, :], dx * dx + dy * dy, np.inf)
    idx = np.argmin(d2, axis=1)
    rows = np.arange(n)
    d = np.sqrt(d2[rows, idx])
    sensed = d <= sensing_range
    offset = np.stack((dx[rows, idx], dy[rows, idx]), axis=1)
    return NearestThreat(
        np.where(sensed, idx, -1),
        np.where(sensed[:, None], offset, 0.0),
        np.where(sensed, d, np.inf),
    )


def zones(threat: NearestThreat, r_p: float) -> IntArray:
    """Zone of Fig. 6 for each UAV."""
    return np.where(
        threat.dist <= r_p, ZONE_IV, np.where(threat.dist <= 2.0 * r_p, ZONE_II_III, ZONE_I)
    )


def fish_velocity(
    pos: FloatArray,
    target: FloatArray,
    threat: NearestThreat,
    pred_vel: FloatArray,
    r_p: float,
) -> FloatArray:
    """v^a of Algorithm 1 for each UAV.

    Zone I, eq. (8): u(w^f - X). Zones II-III, eq. (9): c1 u((X - w^p)^perp), a step
    perpendicular to the predator with c1 = sign((X - w^p) . (w^p_k - w^p_{k-1})^perp): the
    rotation that carries the UAV around the predator toward its tail, never along its course
    (the fish "fountain" of Fig. 6). Ahead of the predator this opens the gap to its line of
    approach; behind it, the UAV closes on the wake the predator is leaving. c1 = +1 for a
    predator that has not moved. Zone IV, eq. (10): u(X - w^p)(r_p - d), straight away, harder
    the closer.
    """
    zone = zones(threat, r_p)
    va = unit(target[None, :] - pos)
    side = zone == ZONE_II_III
    if side.any():
        step = pred_vel[threat.index[side]]
        c1 = np.sign(cross2(step, threat.offset[side]))
        c1[c1 == 0] = 1.0
        va[side] = c1[:, None] * unit(perp(threat.offset[side]))
    flee = zone == ZONE_IV
    if flee.any():
        va[flee] = unit(threat.offset[flee]) * (r_p - threat.dist[flee])[:, None]
    return va
