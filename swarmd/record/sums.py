"""One tick's reductions for swarmd.record.metrics.MetricsAccumulator, compiled: what the tick
adds to the mission's metrics, one record per tick (`SUMS`, fields by name). The definitions
are the accumulator's (its module docstring)."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmd.core.coherence import in_band
from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.jit import njit
from swarmd.core.modes import FleetMode, PredatorMode

FORAGING, EVADING, INACTIVE = (
    int(FleetMode.FORAGING),
    int(FleetMode.EVADING),
    int(FleetMode.INACTIVE),
)
REUNITING, PURSUING = int(FleetMode.REUNITING), int(FleetMode.PURSUING)
HUNTING = int(PredatorMode.HUNTING)

SUMS = np.dtype(
    [
        ("survivors", np.int64),  # active UAVs
        ("foraging", np.int64),  # of them FORAGING
        ("compliant", np.int64),  # of those, in the spacing band (eq. 15)
        ("reuniting", np.int64),  # active UAVs REUNITING (the network split, eq. 14)
        ("reuniting_compliant", np.int64),  # of those, in the spacing band
        ("gathered", np.int64),  # active UAVs PURSUING (within pursuit_radius of the target)
        ("gathered_compliant", np.int64),  # of those, in the spacing band
        ("closest", np.float64),  # closest pair of active UAVs neither of which is EVADING
        ("to_target", np.float64),  # closest predator to the target, of those out of its zone
        ("pair", np.float64),  # closest pair of predators
        ("shared", np.bool_),  # two predators hunt the same prey
        ("centroid", np.float64),  # survivors' centroid to the target (inf without survivors)
        ("evading", np.bool_),  # anyone EVADING
        ("calm", np.int64),  # active, not EVADING
        ("calm_band", np.int64),  # of them in the spacing band
        ("steals", np.int64),  # prey taken from a predator still hunting it within R_ps
        ("blocked", np.int64),  # hunting predators out of the zone whose prey lies behind it
    ]
)


@njit
def tick_sums(
    out: Any, row: int, fleet_pos: FloatArray, mode: IntArray, nearest: FloatArray,
    ei: IntArray, ej: IntArray, ed: FloatArray, pred_pos: FloatArray, pred_prey: IntArray,
    target: FloatArray, left_zone: BoolArray, r: float, eps: float, r_ft: float,
    pred_mode: IntArray, prev_prey: IntArray, R_ps: float,
) -> None:  # fmt: skip
    """Write the tick's sums into record `out[row]` (dtype SUMS); `left_zone` (which predators
    have been outside r_ft) and `prev_prey` (each predator's prey at the last tick) are updated
    in place.

    A steal (Assumption 1) is read from the assignment history alone, whatever rule made it: a
    prey pursued by another predator than at the last tick, while that predator is still
    hunting and still within R_ps of it at the tick's start (it neither lost nor abandoned it).

    A predator is blocked when it hunts, has left the zone, and the straight segment to its prey
    passes within r_ft of the target: the zone of eq. (26) stands in its way, so the tick tests
    the claim that predators go around it (Fig. 16) where a straight chase would break it."""
    n = mode.shape[0]
    survivors = foraging = compliant = calm = calm_band = 0
    reuniting = reuniting_compliant = gathered = gathered_compliant = 0
    evading = False
    cx = cy = 0.0
    is_calm = np.zeros(n, np.bool_)  # active and not evading
    for k in range(n):
        m = mode[k]
        if m == INACTIVE:
            continue
        survivors += 1
        cx += fleet_pos[k, 0]
        cy += fleet_pos[k, 1]
        band = in_band(nearest[k], r, eps)
        if m == FORAGING:
            foraging += 1
            compliant += band
        elif m == REUNITING:
            reuniting += 1
            reuniting_compliant += band
        elif m == PURSUING:
            gathered += 1
            gathered_compliant += band
        if m == EVADING:
            evading = True
        else:
            is_calm[k] = True
            calm += 1
            calm_band += band
    closest = np.inf
    for e in range(ei.shape[0]):
        if is_calm[ei[e]] and is_calm[ej[e]]:
            closest = min(closest, ed[e])
    n_pred = pred_pos.shape[0]
    to_target = np.inf
    for p in range(n_pred):
        dx, dy = pred_pos[p, 0] - target[0], pred_pos[p, 1] - target[1]
        d = np.sqrt(dx * dx + dy * dy)
        if d >= r_ft:
            left_zone[p] = True
        if left_zone[p]:
            to_target = min(to_target, d)
    pair = np.inf
    for p in range(n_pred):
        for q in range(n_pred):
            if p != q:
                dx, dy = pred_pos[p, 0] - pred_pos[q, 0], pred_pos[p, 1] - pred_pos[q, 1]
                pair = min(pair, np.sqrt(dx * dx + dy * dy))
    shared = False
    for p in range(n_pred):
        for q in range(p + 1, n_pred):
            if pred_prey[p] >= 0 and pred_prey[p] == pred_prey[q]:
                shared = True
    steals = 0
    for p in range(n_pred):
        q = pred_prey[p]
        for o in range(n_pred):
            if o == p or q < 0 or prev_prey[o] != q or pred_mode[o] != HUNTING:
                continue
            dx, dy = pred_pos[o, 0] - fleet_pos[q, 0], pred_pos[o, 1] - fleet_pos[q, 1]
            if np.sqrt(dx * dx + dy * dy) <= R_ps:
                steals += 1
    prev_prey[:] = pred_prey
    blocked = 0
    for p in range(n_pred):
        q = pred_prey[p]
        if q >= 0 and pred_mode[p] == HUNTING and left_zone[p]:
            blocked += segment_distance(pred_pos[p], fleet_pos[q], target) < r_ft
    centroid = np.inf
    if survivors:
        dx, dy = cx / survivors - target[0], cy / survivors - target[1]
        centroid = np.sqrt(dx * dx + dy * dy)
    rec = out[row]
    rec["survivors"], rec["foraging"], rec["compliant"] = survivors, foraging, compliant
    rec["reuniting"], rec["reuniting_compliant"] = reuniting, reuniting_compliant
    rec["gathered"], rec["gathered_compliant"] = gathered, gathered_compliant
    rec["closest"], rec["to_target"], rec["pair"] = closest, to_target, pair
    rec["shared"], rec["centroid"], rec["evading"] = shared, centroid, evading
    rec["calm"], rec["calm_band"], rec["steals"] = calm, calm_band, steals
    rec["blocked"] = blocked


@njit
def segment_distance(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
    """Distance from point c to the segment a-b (all (2,))."""
    abx, aby = b[0] - a[0], b[1] - a[1]
    acx, acy = c[0] - a[0], c[1] - a[1]
    length2 = abx * abx + aby * aby
    s = 0.0 if length2 == 0.0 else min(1.0, max(0.0, (acx * abx + acy * aby) / length2))
    dx, dy = acx - s * abx, acy - s * aby
    return float(np.sqrt(dx * dx + dy * dy))
