"""Claims read off a recorded trajectory, independent of the metrics the simulator accumulates:
the spacing goal of eq. (15) per mode, the closest pair of UAVs neither of which is evading,
the fleet's centroid to the target. Brute force over a k-d tree of each tick's positions."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from swarmd.core.modes import FleetMode
from swarmd.record.trajectory import Trajectory

EVADING, INACTIVE = int(FleetMode.EVADING), int(FleetMode.INACTIVE)


def nearest_neighbours(pos: np.ndarray) -> np.ndarray:
    """Each point's distance to its nearest other point (inf for a point alone)."""
    if len(pos) < 2:
        return np.full(len(pos), np.inf)
    dist, _ = cKDTree(pos).query(pos, 2)
    return np.asarray(dist[:, 1])


def compliance_by_mode(
    traj: Trajectory, r: float, eps: float, ticks: slice | np.ndarray = slice(None)
) -> dict[FleetMode, tuple[float, int]]:
    """Per fleet mode: (fraction of the active UAV-ticks in that mode whose nearest active
    neighbour lies in [r - eps, r + eps], the number of those UAV-ticks), over `ticks` (a
    slice or a boolean mask of the trajectory's ticks)."""
    hits: dict[int, list[int]] = {}
    for k in np.arange(len(traj.t))[ticks]:
        mode = traj.fleet_mode[k]
        active = mode != INACTIVE
        if active.sum() < 2:  # a lone survivor has no neighbour to keep eq. (15) with
            continue
        nn = nearest_neighbours(traj.fleet_pose[k, active, :2])
        band = (nn >= r - eps) & (nn <= r + eps)
        for m in np.unique(mode[active]):
            sel = mode[active] == m
            acc = hits.setdefault(int(m), [0, 0])
            acc[0] += int(band[sel].sum())
            acc[1] += int(sel.sum())
    return {FleetMode(m): (a / n, n) for m, (a, n) in hits.items()}


def min_calm_separation(traj: Trajectory, recover_ticks: int = 0) -> float:
    """The smallest distance between two active UAVs neither of which is EVADING, nor was in
    the last `recover_ticks` ticks, at any tick."""
    best = np.inf
    evading = traj.fleet_mode == EVADING
    for k in range(len(traj.t)):
        mode = traj.fleet_mode[k]
        recent = evading[max(0, k - recover_ticks) : k + 1].any(axis=0)
        calm = (mode != INACTIVE) & ~recent
        best = min(
            best, float(nearest_neighbours(traj.fleet_pose[k, calm, :2]).min(initial=np.inf))
        )
    return best


def centroid_to_target(traj: Trajectory) -> np.ndarray:
    """(T,) distance from the active UAVs' centroid to the target, each tick."""
    out = np.full(len(traj.t), np.inf)
    for k in range(len(traj.t)):
        active = traj.fleet_mode[k] != INACTIVE
        if active.any():
            c = traj.fleet_pose[k, active, :2].mean(axis=0)
            out[k] = float(np.hypot(*(c - traj.target_pose[k, :2])))
    return out


def settled_ticks(traj: Trajectory, dt: float, settle_s: float) -> np.ndarray:
    """(T,) the ticks at least `settle_s` after the start and after the last tick with a UAV
    EVADING: where the paper claims the lattice ("the distance requirement could not be
    satisfied during transient or evasion modes", Section VIII)."""
    evading = (traj.fleet_mode == EVADING).any(axis=1)
    last = -np.inf
    out = np.zeros(len(traj.t), dtype=bool)
    for k in range(len(traj.t)):
        if evading[k]:
            last = traj.t[k]
        out[k] = traj.t[k] >= settle_s and traj.t[k] - last >= settle_s and not evading[k]
    return out
