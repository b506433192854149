"""The gathered lattice against fleet size: a fleet on a 4 m grid (the paper's r = 4) flies to
a stationary target 40 m beyond its front edge and gathers on it, no predators; per N, spacing
compliance (eq. 15 on each UAV's nearest neighbour) in transit (FORAGING) and on the target
(PURSUING), the smallest distance between two UAVs, and how far the centroid ends from the
target. Issue 10: with eq. (8) pulling every UAV to the one point, N = 100 fell to compliance
0.2-0.4 and 1.7 m < r/2 as it gathered.
Run: `PYTHONPATH=. .venv/bin/python benchmarks/gathering.py [N ...]` (default 4 25 100 225 1000
10000; `--seconds S` flies S simulated seconds, 200 by default; `--every K` measures every K-th
tick, 10 by default). Nothing here is timed.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.spatial import cKDTree

from swarmd.core.modes import FleetMode
from swarmd.core.world import World, step
from swarmd.mission import (
    Mission,
    fleet_poses,
    mission_from_data,
    predator_poses,
    target_pose,
    world_params,
)

R, EPS = 4.0, 0.5
FORAGING, PURSUING, INACTIVE = (
    int(FleetMode.FORAGING),
    int(FleetMode.PURSUING),
    int(FleetMode.INACTIVE),
)


def scene(n: int, seconds: float) -> Mission:
    """N UAVs on a 4 m grid heading north, the target 40 m beyond the grid's front edge."""
    front = (math.ceil(n / math.ceil(math.sqrt(n))) - 1) * R / 2
    return mission_from_data(
        {
            "name": f"gathering-{n}",
            "seed": 1,
            "duration": seconds,
            "fleet": {
                "count": n,
                "layout": {"kind": "grid", "center": [0, 0], "spacing": R, "heading_deg": 90},
            },
            "spacing": {"r": R, "eps": EPS},
            "target": {"position": [0, front + 40.0], "r_ft": 12},
        }
    )


def measure(n: int, seconds: float, every: int) -> dict[str, float]:
    """Fly the scene tick by tick (no disturbance) and measure the lattice every `every` ticks."""
    mission = scene(n, seconds)
    params = world_params(mission)
    world = World.initial(fleet_poses(mission), predator_poses(mission), target_pose(mission))
    band = {FORAGING: [0, 0], PURSUING: [0, 0]}
    closest = math.inf
    for k in range(round(seconds / mission.dt)):
        world, _ = step(world, params, mission.dt)
        if k % every:
            continue
        mode = world.fleet_memory.mode
        pos = world.fleet_pose[mode != INACTIVE, :2]
        nn = cKDTree(pos).query(pos, 2)[0][:, 1]
        closest = min(closest, float(nn.min()))
        inside = (nn >= R - EPS) & (nn <= R + EPS)
        for m, acc in band.items():
            sel = mode[mode != INACTIVE] == m
            acc[0] += int(inside[sel].sum())
            acc[1] += int(sel.sum())
    centroid = world.fleet_pose[:, :2].mean(axis=0)
    return {
        "transit": band[FORAGING][0] / max(band[FORAGING][1], 1),
        "gathered": band[PURSUING][0] / max(band[PURSUING][1], 1),
        "pursuing_share": float((world.fleet_memory.mode == PURSUING).mean()),
        "min_separation": closest,
        "centroid_to_target": float(np.hypot(*(centroid - world.adversaries.target_pose[:2]))),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sizes", nargs="*", type=int, default=[4, 25, 100, 225, 1000, 10000])
    parser.add_argument("--seconds", type=float, default=200.0)
    parser.add_argument("--every", type=int, default=10)
    args = parser.parse_args()
    print(f"# gathering on a stationary target, {args.seconds:g} s, r = {R}, eps = {EPS}")
    head = f"{'N':>6} {'transit':>8} {'gathered':>9} {'pursuing':>9} {'min sep':>8} {'centroid':>9}"
    print(head)
    print("-" * len(head))
    for n in args.sizes:
        m = measure(n, args.seconds, args.every)
        print(
            f"{n:6d} {m['transit']:8.3f} {m['gathered']:9.3f} {m['pursuing_share']:9.2f} "
            f"{m['min_separation']:8.2f} {m['centroid_to_target']:9.1f}",
            flush=True,
        )
    print("transit, gathered: spacing compliance (eq. 15, nearest neighbour) of the FORAGING and")
    print("PURSUING UAV-ticks; pursuing: share of the fleet PURSUING at the end; min sep: metres;")
    print("centroid: the fleet's centroid to the target at the end, metres")


if __name__ == "__main__":
    main()
