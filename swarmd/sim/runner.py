"""Fly a mission offline with the core's world step. The loop is the edge: it owns the random
generator (seeded from the mission), the wall clock and the recording.

Engines: "compiled" (the default) flies swarmd.kernel's numba twin of the core's world step, the
whole tick in one call (kernel.loop) where it can, else tick by tick as "stepwise" does (the
same numbers, bit for bit); "reference" flies the core's numpy definition. Compiled and
reference agree tick by tick to rounding, but a long mission amplifies rounding, so their
trajectories part."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from swarmd.core.geometry import FloatArray
from swarmd.core.params import WorldParams
from swarmd.core.plant import disc_disturbances
from swarmd.core.world import StepInfo, World, step
from swarmd.mission import Mission, fleet_poses, predator_poses, target_pose, world_params
from swarmd.record.metrics import MetricsAccumulator
from swarmd.record.trajectory import Recorder, Trajectory

Progress = Callable[[int, int], None]  # (ticks done, ticks in all)
Engine = Literal["compiled", "stepwise", "reference"]
DRAW_TICKS = 128  # disturbance drawn for this many ticks at once
ENGINES: tuple[Engine, ...] = ("compiled", "stepwise", "reference")


Step = Callable[[World, WorldParams, float, FloatArray | None], tuple[World, StepInfo]]


def step_of(engine: Engine) -> Step:
    """The world step an engine flies."""
    if engine == "reference":
        return step  # the core's
    # numba takes about half a second to import: only for the runs that use it.
    from swarmd.kernel.world import step as compiled  # noqa: PLC0415

    return compiled  # "compiled" flies it where the fused tick cannot, "stepwise" always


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
    engine: Engine = "compiled",
) -> SimResult:
    """Run the mission; the same mission and seed give bit-identical trajectory and metrics
    (except wall_time_s)."""
    seed = mission.seed if seed is None else seed
    params = world_params(mission)
    dt = mission.dt
    n_steps = steps_of(mission)
    world = World.initial(fleet_poses(mission), predator_poses(mission), target_pose(mission))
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
    )
    tick = step_of(engine)
    flat = None
    if engine == "compiled":
        # numba takes about half a second to import: only for the runs that use it.
        from swarmd.kernel.loop import FlatWorld, fused_step, supports  # noqa: PLC0415

        flat = FlatWorld.of(world) if supports(params, n) else None
    rec = Recorder(n_steps, n, n_pred) if record else None
    every = max(1, n_steps // 100)
    start = time.perf_counter()
    for k in range(n_steps):
        before = world
        if k % DRAW_TICKS == 0:  # the same numbers as a draw per tick, fewer calls
            draws = disc_disturbances(rng, min(DRAW_TICKS, n_steps - k), n + n_pred + 1, bound)
        t = k * dt
        if flat is not None:  # the whole tick in one compiled call
            poses = (flat.fleet_pose, flat.pred_pose, flat.target_pose)  # replaced, not changed
            out = fused_step(flat, params, dt, draws[k % DRAW_TICKS], acc.pred_left_zone,
                             acc.r, acc.eps, acc.r_ft)  # fmt: skip
            acc.add(t, out.sums, out.n_clusters)
            if rec is not None:
                rec.put(k, t, poses, flat.mode, out.cluster, flat.pred_mode, flat.target_mode)
            if progress is not None and (k % every == 0 or k == n_steps - 1):
                progress(k + 1, n_steps)
            continue
        world, info = tick(world, params, dt, draws[k % DRAW_TICKS])
        mode = world.fleet_memory.mode
        adv = world.adversaries
        acc.update(
            t,
            before.fleet_pose[:, :2],
            mode,
            info.fleet.nearest,
            (info.fleet.edge_i, info.fleet.edge_j, info.fleet.edge_dist),
            info.fleet.n_clusters,
            before.adversaries.pred_pose[:, :2],
            adv.pred_prey,
            before.adversaries.target_pose[:2],
        )
        if rec is not None:
            poses = (
                before.fleet_pose,
                before.adversaries.pred_pose,
                before.adversaries.target_pose,
            )
            rec.put(k, t, poses, mode, info.fleet.cluster, adv.pred_mode, adv.target_mode)
        if progress is not None and (k % every == 0 or k == n_steps - 1):
            progress(k + 1, n_steps)
    wall = time.perf_counter() - start
    metrics = {
        "mission": mission.name,
        "seed": seed,
        "engine": engine,
        **acc.result(),
        "wall_time_s": wall,
    }
    return SimResult(mission.name, seed, metrics, rec.done() if rec is not None else None)
