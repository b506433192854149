"""Arrival on the target (swarmd.core.arrival), in numpy over whole arrays: each cluster pulls
along its members' mean bearing to the target (averaged with a member's own bearing while it
is outside the disc its gathered lattice needs), tapered by how far the cluster's farthest
member is from that disc; pursuing within max(pursuit_radius, the disc)."""

from __future__ import annotations

from typing import Any

import numpy as np

from tests.oracle.fish import ZONE_I
from tests.oracle.geometry import BoolArray, FloatArray, IntArray, norm


def arrival(
    pos: FloatArray, target: FloatArray, zone: IntArray, labels: IntArray, n_clusters: int,
    va: FloatArray, r: float, f: Any,
) -> tuple[FloatArray, BoolArray]:  # fmt: skip
    """(v^a, pursuing): zone-I rows replaced by their cluster's tapered pull, the others kept."""
    calm = zone == ZONE_I
    dist = norm(target - pos)
    sizes = np.bincount(labels, minlength=n_clusters)
    rim = r * np.sqrt(f.gather_area * sizes / np.pi)
    farthest = np.zeros(n_clusters)
    np.maximum.at(farthest, labels[calm], dist[calm])
    count = np.bincount(labels[calm], minlength=n_clusters)
    total = np.zeros((n_clusters, 2))
    np.add.at(total, labels[calm], va[calm])
    mean = total / np.maximum(count, 1)[:, None]
    taper = np.minimum(1.0, np.maximum(0.0, farthest - rim) / max(f.arrival_radius, 1e-9))
    outside = (dist > rim[labels])[:, None]
    pull = np.where(outside, 0.5 * (mean[labels] + va), mean[labels])
    out = np.where(calm[:, None], taper[labels, None] * pull, va)
    pursuing = calm & (dist < np.maximum(f.pursuit_radius, rim[labels]))
    return out, pursuing
