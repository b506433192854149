"""The world: fleet, predators and target advanced together. The single definition of one tick,
reused by the offline simulator (`step`) and by the simulated vehicles, where the fleet's
(u1, u2) arrive over MAVLink instead of from `fleet_guidance` (`advance`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmd.core.modes import PredatorMode, TargetMode
from swarmd.core.params import WorldParams
from tests.oracle.fleet import FleetInfo, FleetMemory, FleetObservation, fleet_guidance
from tests.oracle.geometry import BoolArray, FloatArray, IntArray
from tests.oracle.plant import unicycle_step
from tests.oracle.predators import (
    assign_prey,
    predator_modes,
    predator_velocity,
    prey_distances,
)
from tests.oracle.target import target_velocity
from tests.oracle.tracking import Tracker, follow


@dataclass(frozen=True, slots=True, eq=False)
class Adversaries:
    """Predators (P agents) and the target, with their controllers' memory."""

    pred_pose: FloatArray  # (P, 3)
    pred_home: FloatArray  # (P, 2) where each predator started: its territory's centre
    pred_mode: IntArray  # (P,) PredatorMode
    pred_prey: IntArray  # (P,) fleet index of the prey being hunted, -1 if none
    pred_tracker: Tracker
    target_pose: FloatArray  # (3,)
    target_mode: int  # TargetMode
    target_tracker: Tracker  # of one agent


@dataclass(frozen=True, slots=True, eq=False)
class World:
    """Everything at tick k, time t = k dt."""

    k: int
    t: float
    fleet_pose: FloatArray  # (N, 3)
    fleet_active: BoolArray  # (N,) not inactivated
    fleet_memory: FleetMemory
    adversaries: Adversaries

    @staticmethod
    def initial(fleet_pose: FloatArray, pred_pose: FloatArray, target_pose: FloatArray) -> World:
        n_pred = pred_pose.shape[0]
        adv = Adversaries(
            pred_pose=pred_pose.astype(np.float64).copy(),
            pred_home=pred_pose[:, :2].astype(np.float64).copy(),
            pred_mode=np.full(n_pred, PredatorMode.IDLE, dtype=np.int64),
            pred_prey=np.full(n_pred, -1, dtype=np.int64),
            pred_tracker=Tracker.at(pred_pose),
            target_pose=target_pose.astype(np.float64).copy(),
            target_mode=int(TargetMode.IDLE),
            target_tracker=Tracker.at(target_pose[None, :]),
        )
        pose = fleet_pose.astype(np.float64).copy()
        return World(
            0, 0.0, pose, np.ones(pose.shape[0], dtype=bool), FleetMemory.initial(pose, n_pred), adv
        )


@dataclass(frozen=True, slots=True, eq=False)
class StepInfo:
    """What happened during a tick."""

    fleet: FleetInfo
    caught: IntArray  # (N,) index of the predator that inactivated the UAV this tick, else -1


def observe(world: World) -> FleetObservation:
    """The fleet's view of the world: every predator is visible to sensors in range (the range
    is applied per UAV by the guidance); the target's position is known to all."""
    adv = world.adversaries
    return FleetObservation(
        pose=world.fleet_pose,
        active=world.fleet_active,
        pred_pos=adv.pred_pose[:, :2],
        pred_seen=np.ones(adv.pred_pose.shape[0], dtype=bool),
        target=adv.target_pose[:2],
    )


def advance(
    world: World,
    u1: FloatArray,
    u2: FloatArray,
    params: WorldParams,
    dt: float,
    disturbance: FloatArray | None = None,
    fleet_memory: FleetMemory | None = None,
    greedy: bool = False,
) -> tuple[World, IntArray]:
    """Advance the physical world one tick under the fleet's commands (u1, u2). `greedy`
    re-decides every predator's prey each tick from distances (the rule before Assumption 1 was
    kept), to show what prey_steals catches.

    Predators (Algorithm 3) and the target (Algorithm 4) run their own guidance and the same
    tracking controller; all agents move by the unicycle plant with `disturbance`, a
    (N + P + 1, 2) draw of Delta (eq. 38): fleet rows first, then predators, then the target.
    A UAV that ends the tick within r_down of a predator is inactivated for good. Returns the
    new world and, per UAV, the predator that caught it this tick (-1 if none).
    """
    adv = world.adversaries
    n = world.fleet_pose.shape[0]
    n_pred = adv.pred_pose.shape[0]
    active = world.fleet_active
    prey_idx = np.flatnonzero(active)
    prey_pos = world.fleet_pose[prey_idx, :2]
    target = adv.target_pose[:2]
    pp = params.predators

    # Algorithm 3.
    pred_pos = adv.pred_pose[:, :2]
    dist = prey_distances(pred_pos, prey_pos)
    pred_mode = predator_modes(
        pred_pos, adv.pred_mode, adv.pred_home, prey_pos, pp.R_ps, pp.territory, dist
    )
    # The prey each predator pursued, as an index among this tick's active prey (-1: none).
    kept = np.array(
        [int(np.searchsorted(prey_idx, q)) if q in prey_idx and not greedy else -1
         for q in adv.pred_prey],
        dtype=np.int64,
    )  # fmt: skip
    local_prey = assign_prey(
        pred_pos, pred_mode == PredatorMode.HUNTING, prey_pos, dist, kept, pp.R_ps,
        target if pp.prey_to_target else None,
    )  # fmt: skip
    v_pred = predator_velocity(pred_pos, pred_mode, local_prey, prey_pos, target, adv.pred_home, pp)
    p_u1, p_u2, pred_tracker = follow(
        adv.pred_pose, adv.pred_tracker, v_pred, dt, params.control, pp.v_max, pp.yaw_rate_max
    )
    pred_prey = np.full(n_pred, -1, dtype=np.int64)
    hunted = local_prey >= 0
    pred_prey[hunted] = prey_idx[local_prey[hunted]]

    # Algorithm 4.
    tp = params.target
    v_target, target_mode = target_velocity(target, prey_pos, tp)
    target_tracker = adv.target_tracker
    if tp.mobile:  # a stationary target has nothing to track
        t_u1, t_u2, target_tracker = follow(
            adv.target_pose[None, :],
            adv.target_tracker,
            v_target[None, :],
            dt,
            params.control,
            tp.v_max,
            tp.yaw_rate_max,
        )

    # Eqs. (6)-(7) for everyone; inactive UAVs do not move.
    u1 = np.where(active, u1, 0.0)
    u2 = np.where(active, u2, 0.0)
    d_fleet = d_pred = d_target = None
    if disturbance is not None:
        d_fleet = np.where(active[:, None], disturbance[:n], 0.0)
        d_pred = disturbance[n : n + n_pred]
        d_target = disturbance[n + n_pred :]
    fleet_pose = unicycle_step(world.fleet_pose, u1, u2, dt, d_fleet)
    pred_pose = unicycle_step(adv.pred_pose, p_u1, p_u2, dt, d_pred)
    target_pose = adv.target_pose
    if tp.mobile:
        target_pose = unicycle_step(target_pose[None, :], t_u1, t_u2, dt, d_target)[0]

    # Inactivation within r_down (Algorithm 1, step 4).
    caught = np.full(n, -1, dtype=np.int64)
    if n_pred:
        reach = prey_distances(fleet_pose[:, :2], pred_pose[:, :2])  # (N, P)
        hit = active & (reach.min(axis=1) <= params.fleet.r_down)
        caught[hit] = np.argmin(reach[hit], axis=1)
    fleet_active = active & (caught < 0)

    new_adv = Adversaries(
        pred_pose,
        adv.pred_home,
        pred_mode,
        pred_prey,
        pred_tracker,
        target_pose,
        target_mode,
        target_tracker,
    )
    new_world = World(
        world.k + 1,
        (world.k + 1) * dt,
        fleet_pose,
        fleet_active,
        world.fleet_memory if fleet_memory is None else fleet_memory,
        new_adv,
    )
    return new_world, caught


def step(
    world: World,
    params: WorldParams,
    dt: float,
    disturbance: FloatArray | None = None,
    greedy: bool = False,
) -> tuple[World, StepInfo]:
    """One tick of the whole model: fleet guidance and control, then `advance`."""
    u1, u2, memory, info = fleet_guidance(observe(world), world.fleet_memory, dt, params)
    new_world, caught = advance(world, u1, u2, params, dt, disturbance, memory, greedy)
    return new_world, StepInfo(info, caught)


__all__ = ["Adversaries", "StepInfo", "World", "advance", "observe", "step"]
