"""Fly a mission offline with the core's world step. The loop is the edge: it owns the random
generator (seeded from the mission), the wall clock and the recording.

Ticks are flown in blocks of DRAW_TICKS by one compiled call (swarmd.sim.loop.fly) where the
clusters are the communication graph's components (DBSCAN min_samples = 1), else tick by tick
with `swarmd.core.world.step` (scikit-learn relabels the clusters between the compiled laws);
`stepwise=True` flies tick by tick always. Both fly the same laws: the same numbers, bit for
bit. Under NUMBA_DISABLE_JIT=1 the same code runs uncompiled (`metrics.json`'s "engine").
`wire=True` flies tick by tick through MAVLink's wire (swarmd.sim.wire): the lockstep live
flight's numbers (`metrics.json`'s "wire")."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmd.core.estimates import memory_ticks
from swarmd.core.geometry import FloatArray
from swarmd.core.jit import COMPILED
from swarmd.core.params import WorldParams, record_of
from swarmd.core.plant import disc_disturbances
from swarmd.core.world import Link, World, contacts, step
from swarmd.mission import Mission, fleet_poses, predator_poses, target_pose, world_params
from swarmd.record.estimation import EstimationAccumulator
from swarmd.record.metrics import MetricsAccumulator
from swarmd.record.sums import SUMS
from swarmd.record.trajectory import Recorder, Trajectory
from swarmd.sim.loop import Recording, fly
from swarmd.sim.wire import Wire

Progress = Callable[[int, int], None]  # (ticks done, ticks in all)
DRAW_TICKS = 128  # ticks flown (and disturbance drawn) per block


@dataclass(frozen=True, slots=True, eq=False)
class SimResult:
    mission: str
    seed: int
    metrics: dict[str, Any]
    trajectory: Trajectory | None


def steps_of(mission: Mission) -> int:
    """Number of ticks in the mission: duration / dt, rounded to the nearest tick."""
    return round(mission.duration / mission.dt)


def simulate(
    mission: Mission,
    seed: int | None = None,
    *,
    record: bool = True,
    progress: Progress | None = None,
    stepwise: bool = False,
    wire: bool = False,
) -> SimResult:
    """Run the mission (through MAVLink's wire if `wire`); the same mission and seed give
    bit-identical trajectory and metrics (except wall_time_s)."""
    seed = mission.seed if seed is None else seed
    params = world_params(mission)
    dt = mission.dt
    n_steps = steps_of(mission)
    world = World.initial(fleet_poses(mission), predator_poses(mission), target_pose(mission))
    link = Wire.of(mission) if wire else None
    if link is not None:
        world = link.start(world)
    n = world.fleet_pose.shape[0]
    n_pred = world.adversaries.pred_pose.shape[0]
    rng = np.random.default_rng(seed)
    bound = mission.disturbance.bound
    acc = MetricsAccumulator(
        r=params.spacing.r,
        eps=params.spacing.eps,
        r_ft=params.predators.r_ft,
        dt=dt,
        fleet_size=n,
        n_predators=n_pred,
        R_ps=params.predators.R_ps,
    )
    est = EstimationAccumulator(
        n_predators=n_pred,
        dt=dt,
        r=params.spacing.r,
        memory_ticks=memory_ticks(params.estimation.memory, dt),
    )
    rec = Recorder(n_steps if record else 0, n, n_pred)
    blocks = not stepwise and not wire and params.spacing.min_samples <= 1
    prm = record_of(params)[0]
    v_max = np.ascontiguousarray(params.predators.v_max, dtype=np.float64)
    sums = np.zeros(DRAW_TICKS, dtype=SUMS)
    block = est.block(DRAW_TICKS)
    n_active = np.zeros(DRAW_TICKS, dtype=np.int64)
    clusters = np.zeros(DRAW_TICKS, dtype=np.int64)
    every = max(1, n_steps // 100)
    start = time.perf_counter()
    e = params.estimation
    noisy = e.range_sd > 0.0 or e.bearing_sd > 0.0
    no_noise = np.zeros((0, n, n_pred + 1, 2))
    for k0 in range(0, n_steps, DRAW_TICKS):
        m = min(DRAW_TICKS, n_steps - k0)
        draws = disc_disturbances(rng, m, n + n_pred + 1, bound)
        noise = rng.standard_normal((m, n, n_pred + 1, 2)) if noisy else no_noise
        if blocks:
            world = fly(
                world, prm, v_max, dt, draws, noise, k0, acc.pred_left_zone, acc.pred_prev_prey,
                acc.r, acc.eps, acc.r_ft, acc.R_ps, sums, clusters, Recording(*rec.arrays()),
                block, n_active,
            )  # fmt: skip
            for i in range(m):
                acc.add((k0 + i) * dt, sums[i], int(clusters[i]))
            est.add_block(k0 * dt, block, m, n_active)
        else:
            for i in range(m):
                nz = noise[i] if noisy else None
                world = _tick(
                    world, params, dt, draws[i], nz, k0 + i, acc, est, rec if record else None,
                    link,
                )  # fmt: skip
        if progress is not None:
            for k in range(k0, k0 + m):
                if k % every == 0 or k == n_steps - 1:
                    progress(k + 1, n_steps)
    wall = time.perf_counter() - start
    metrics = {
        "mission": mission.name,
        "seed": seed,
        "engine": "compiled" if COMPILED else "uncompiled",
        "wire": wire,
        **acc.result(),
        **est.result(),
        "wall_time_s": wall,
    }
    traj = rec.done(est.series_array()) if record else None
    return SimResult(mission.name, seed, metrics, traj)


def _tick(
    world: World,
    params: WorldParams,
    dt: float,
    draw: FloatArray,
    noise: FloatArray | None,
    k: int,
    acc: MetricsAccumulator,
    est: EstimationAccumulator,
    rec: Recorder | None,
    link: Link | None = None,
) -> World:
    """Tick k flown by `step` (through `link`), folded into the metrics and the recording."""
    before = world
    world, info = step(world, params, dt, draw, noise, link)
    mode = world.fleet_memory.mode
    adv, old = world.adversaries, before.adversaries
    t = k * dt
    fleet = info.fleet
    edges = (fleet.edge_i, fleet.edge_j, fleet.edge_dist)
    acc.update(
        t, before.fleet_pose[:, :2], mode, fleet.nearest, edges, fleet.n_clusters,
        old.pred_pose[:, :2], adv.pred_prey, old.target_pose[:2], adv.pred_mode,
    )  # fmt: skip
    est.update(t, world.fleet_memory.estimates, before.fleet_active, contacts(old),
               fleet.cluster, fleet.n_clusters)  # fmt: skip
    if rec is not None:
        poses = (before.fleet_pose, old.pred_pose, old.target_pose)
        rec.put(k, t, poses, mode, fleet.cluster, adv.pred_mode, adv.target_mode)
    return world
