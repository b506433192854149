"""Arrival on the target: how eq. (8)'s pull toward the target ends, and who is pursuing.

Section II: "If the target is stationary, the UAV fleet will gather on the target", and Fig. 10
shows the gathered fleet in the lattice of eq. (15). Eq. (8) read per UAV, v^a = u(w^f - X_i),
pulls every UAV to the one point: each link of the lattice then carries the pulls of all the
UAVs behind it, which grows with N (issue 10: at N = 100 spacing compliance fell to 0.2-0.4
and the minimum separation to 1.7 m, under r/2), and any taper decided by each UAV's own
distance makes the UAVs ahead slow before those behind, the same squeeze again.

The reading here: a cluster (Section IV) pursues the target as one body. Each zone-I UAV pulls
along its cluster's mean of eq. (8)'s bearings, u_c = mean over the cluster's zone-I UAVs of
u(w^f - X_l): the same vector for all of them, which moves the lattice without deforming it, and
which is eq. (8) itself for a UAV alone and, to first order, for a cluster far from the target.
It vanishes when the target is at the cluster's geometric median, so the gathered lattice
settles centred on the target. A UAV still outside the disc below pulls along the mean of u_c
and its own u(w^f - X_i): the part of eq. (8) that converges on the target draws a straggler
back into the springs of eq. (16) (Fig. 11's corner UAV, spread just beyond the social range),
and, acting on the disc's rim only once the cluster is there, squeezes only that rim. The pull
tapers as the cluster arrives,

    v^a = b_i min(1, (d_far - R_c) / arrival_radius),  R_c = r sqrt(gather_area N_c / pi),

b_i = u_c inside the disc, (u_c + u(w^f - X_i)) / 2 outside,

with d_far the distance of the cluster's farthest zone-I UAV to the target and R_c the radius
of the disc its gathered lattice of N_c UAVs covers (area r^2 per UAV for gather_area = 1, the
square lattice the fleets start in). A UAV is pursuing (Fig. 2) in zone I within
max(pursuit_radius, R_c) of the target. In zone I this law acts (I = 1 in eq. 18) even where
the pull has ended, so the group velocity of an arrived fleet decays; for a fleeing target
eq. (18) adds the target's velocity to it (swarmd.core.fleet), which puts the law in the
target's frame: it closes on a fleeing target as on a standing one.

Algorithm 1 takes "active UAV positions" as data, and Section IV gives each UAV its cluster
("to identify these groups and their members"); N_c, d_far and u_c are a count, a maximum and
a mean over that cluster. They are computed here from the tick's clusters exactly; on vehicles
each is one consensus over the cluster's communication graph (flooding for the count and the
maximum, converging in the graph's diameter in hops; the ATC diffusion of eq. 4 for the mean).
The cluster's own size, not the mission's fleet size, so that a cluster arriving alone gathers
centred, and two that merge take the disc of the merged network.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmd.core.fish import ZONE_I
from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.jit import njit


@njit
def gathered_radius(count: int, r: float, gather_area: float) -> float:
    """R_c = r sqrt(gather_area N_c / pi): the disc a gathered lattice of N_c UAVs covers."""
    return float(r * np.sqrt(gather_area * count / np.pi))


@njit
def cluster_sizes(labels: IntArray, n_clusters: int) -> IntArray:
    """The number of UAVs in each cluster, from the UAVs' cluster labels."""
    sizes = np.zeros(n_clusters, np.int64)
    for k in range(labels.shape[0]):
        sizes[labels[k]] += 1
    return sizes


@njit
def arrival(
    pos: FloatArray, target: FloatArray, zone: IntArray, labels: IntArray, n_clusters: int,
    va: FloatArray, r: float, f: Any,
) -> tuple[FloatArray, BoolArray]:  # fmt: skip
    """(v^a, pursuing) per UAV: the zone-I rows of `va` (Algorithm 1, eq. 8 there) replaced by
    their cluster's tapered mean, the other rows kept. `target` (n, 2) is each UAV's target
    position, `labels` the UAVs' clusters, `f` the fleet's record (gather_area,
    arrival_radius, pursuit_radius)."""
    n = pos.shape[0]
    out = va.copy()
    pursuing = np.zeros(n, np.bool_)
    sizes = cluster_sizes(labels, n_clusters)
    dist = np.zeros(n)
    farthest = np.zeros(n_clusters)
    bearing = np.zeros((n_clusters, 2))
    count = np.zeros(n_clusters)
    for k in range(n):
        dx, dy = target[k, 0] - pos[k, 0], target[k, 1] - pos[k, 1]
        dist[k] = np.sqrt(dx * dx + dy * dy)
        if zone[k] == ZONE_I:
            c = labels[k]
            farthest[c] = max(farthest[c], dist[k])
            bearing[c, 0] += va[k, 0]
            bearing[c, 1] += va[k, 1]
            count[c] += 1.0
    for k in range(n):
        if zone[k] != ZONE_I:
            continue
        c = labels[k]
        rim = gathered_radius(sizes[c], r, f.gather_area)
        pursuing[k] = dist[k] < max(f.pursuit_radius, rim)
        taper = min(1.0, max(0.0, farthest[c] - rim) / max(f.arrival_radius, 1e-9))
        bx, by = bearing[c, 0] / count[c], bearing[c, 1] / count[c]
        if dist[k] > rim:  # not yet in the disc: its own bearing too, eq. (8) as printed
            bx, by = 0.5 * (bx + va[k, 0]), 0.5 * (by + va[k, 1])
        out[k, 0], out[k, 1] = taper * bx, taper * by
    return out, pursuing
