"""The offline simulator's ticks in one compiled call per block: the world step (the same
`swarmd.core.world.world_step` that `step` flies), the metric sums and the recording, with the
world kept inside compiled code between ticks. What it saves is the Python between ticks, most
of a small fleet's tick; the numbers are those of `step` called tick by tick, bit for bit."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from swarmd.core.fleet import NO_NOISE
from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.jit import njit
from swarmd.core.world import World, contacts, world_step
from swarmd.record.estimation import EstimationBlock, estimation_sums
from swarmd.record.sums import tick_sums


class Recording(NamedTuple):
    """Where `fly` writes tick k's state and decisions (arrays of swarmd.record.trajectory's
    Recorder; zero ticks long for a run that records nothing)."""

    t: FloatArray  # (T,)
    fleet_pose: FloatArray  # (T, N, 3)
    fleet_mode: IntArray  # (T, N)
    fleet_cluster: IntArray  # (T, N)
    predator_pose: FloatArray  # (T, P, 3)
    predator_mode: IntArray  # (T, P)
    target_pose: FloatArray  # (T, 3)
    target_mode: IntArray  # (T,)


@njit
def fly(
    world: World, prm: Any, pred_v_max: FloatArray, dt: float, draws: FloatArray,
    noise: FloatArray, k0: int,
    left_zone: BoolArray, prev_prey: IntArray, r: float, eps: float, r_ft: float, R_ps: float,
    sums: Any, clusters: IntArray, rec: Recording, est: EstimationBlock, n_active: IntArray,
) -> World:  # fmt: skip
    """Fly ticks k0 .. k0 + len(draws) - 1 (disturbance draws[i] and, unless `noise` is empty,
    the sensors' noise[i] at tick k0 + i); tick i's metric
    sums go to sums[i] and its cluster count to clusters[i]; the state each tick starts from
    and the modes it decides go to `rec` at row k0 + i; the estimates' errors against the
    truth go to `est` and the number of active UAVs to n_active[i]. Returns the world after the
    last."""
    recording = rec.t.shape[0] > 0
    noisy = noise.shape[0] > 0
    for i in range(draws.shape[0]):
        before = world
        nz = noise[i] if noisy else NO_NOISE
        world, info = world_step(world, prm, pred_v_max, dt, draws[i], nz)
        adv, old = world.adversaries, before.adversaries
        fleet = info.fleet
        tick_sums(
            sums, i, np.ascontiguousarray(before.fleet_pose[:, :2]), world.fleet_memory.mode,
            fleet.nearest, fleet.edge_i, fleet.edge_j, fleet.edge_dist,
            np.ascontiguousarray(old.pred_pose[:, :2]), adv.pred_prey, old.target_pose[:2].copy(),
            left_zone, r, eps, r_ft, adv.pred_mode, prev_prey, R_ps,
        )  # fmt: skip
        clusters[i] = fleet.n_clusters
        estimation_sums(
            est.rows, est.hist, est.sighted, est.agreed, i, world.fleet_memory.estimates,
            before.fleet_active, contacts(old), fleet.cluster, fleet.n_clusters, est.memory_ticks,
            est.tol, est.edges,
        )  # fmt: skip
        n_active[i] = np.count_nonzero(before.fleet_active)
        if recording:
            k = k0 + i
            rec.t[k] = k * dt
            rec.fleet_pose[k] = before.fleet_pose
            rec.fleet_mode[k] = world.fleet_memory.mode
            rec.fleet_cluster[k] = fleet.cluster
            rec.predator_pose[k] = old.pred_pose
            rec.predator_mode[k] = adv.pred_mode
            rec.target_pose[k] = old.target_pose
            rec.target_mode[k] = adv.target_mode
    return world
