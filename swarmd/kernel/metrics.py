"""One tick's reductions for swarmd.record.metrics.MetricsAccumulator, compiled: what the tick
adds to the mission's metrics, in one numba call instead of some forty numpy ones. The
definitions are the accumulator's (its module docstring); tests/unit/test_kernel_metrics.py
checks this against a plain numpy computation of each."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from swarmd.core.modes import FleetMode
from swarmd.kernel.graph import NJIT

FORAGING, EVADING, INACTIVE = (
    int(FleetMode.FORAGING),
    int(FleetMode.EVADING),
    int(FleetMode.INACTIVE),
)


TickSums = tuple[int, int, int, float, float, float, bool, float, bool, int, int]
"""What tick_sums returns (see there)."""


@numba.njit(**NJIT)
def tick_sums(
    fleet_pos: Any, mode: Any, nearest: Any, ei: Any, ej: Any, ed: Any, pred_pos: Any,
    pred_prey: Any, target: Any, left_zone: Any, r: float, eps: float, r_ft: float,
) -> tuple[int, int, int, float, float, float, bool, float, bool, int, int]:  # fmt: skip
    """(survivors, foraging, compliant, closest calm pair, closest predator to the target
    (of those that have left its zone; `left_zone` is updated in place), closest predator
    pair, shared prey, centroid-target distance (inf without survivors), anyone evading,
    calm UAVs, calm UAVs in the spacing band)."""
    n = mode.shape[0]
    survivors = foraging = compliant = calm = calm_band = 0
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
        band = r - eps <= nearest[k] <= r + eps
        if m == FORAGING:
            foraging += 1
            compliant += band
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
    centroid = np.inf
    if survivors:
        dx, dy = cx / survivors - target[0], cy / survivors - target[1]
        centroid = np.sqrt(dx * dx + dy * dy)
    return (survivors, foraging, compliant, closest, to_target, pair, shared, centroid,
            evading, calm, calm_band)  # fmt: skip
