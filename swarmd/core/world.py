"""The world: fleet, predators and target advanced together. The single definition of one tick,
flown by the offline simulator (`step`, or `world_step` inside its compiled loop) and by the
simulated vehicles, where the fleet's (u1, u2) arrive over MAVLink instead of from the fleet's
guidance (`advance`)."""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import numpy as np

from swarmd.core.estimates import sense
from swarmd.core.fleet import (
    NO_NOISE,
    FleetInfo,
    FleetMemory,
    FleetObservation,
    fleet_guidance,
    guidance_step,
)
from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.jit import njit
from swarmd.core.modes import PredatorMode, TargetMode
from swarmd.core.params import WorldParams, record_of
from swarmd.core.plant import NO_DISTURBANCE, move
from swarmd.core.predators import (
    HUNTING,
    assign_prey,
    predator_modes,
    predator_velocity,
    prey_distances,
    target_distances,
)
from swarmd.core.target import target_velocity
from swarmd.core.tracking import Tracker, follow


class Adversaries(NamedTuple):
    """Predators (P agents) and the target, with their controllers' memory."""

    pred_pose: FloatArray  # (P, 3)
    pred_home: FloatArray  # (P, 2) where each predator started: its territory's centre
    pred_mode: IntArray  # (P,) PredatorMode
    pred_prey: IntArray  # (P,) fleet index of the prey being hunted, -1 if none
    pred_tracker: Tracker
    target_pose: FloatArray  # (3,)
    target_mode: int  # TargetMode
    target_tracker: Tracker  # of one agent


class World(NamedTuple):
    """Everything at tick k, time t = k dt."""

    k: int
    t: float
    fleet_pose: FloatArray  # (N, 3)
    fleet_active: BoolArray  # (N,) not inactivated
    fleet_memory: FleetMemory
    adversaries: Adversaries

    @staticmethod
    def initial(fleet_pose: FloatArray, pred_pose: FloatArray, target_pose: FloatArray) -> World:
        pred = np.ascontiguousarray(pred_pose, dtype=np.float64).reshape(-1, 3)
        target = np.ascontiguousarray(target_pose, dtype=np.float64).copy()
        n_pred = pred.shape[0]
        adv = Adversaries(
            pred_pose=pred.copy(),
            pred_home=np.ascontiguousarray(pred[:, :2]),
            pred_mode=np.full(n_pred, PredatorMode.IDLE, dtype=np.int64),
            pred_prey=np.full(n_pred, -1, dtype=np.int64),
            pred_tracker=Tracker.at(pred),
            target_pose=target,
            target_mode=int(TargetMode.IDLE),
            target_tracker=Tracker.at(target[None, :]),
        )
        pose = np.ascontiguousarray(fleet_pose, dtype=np.float64).copy()
        memory = FleetMemory.initial(pose, n_pred, target[:2])
        return World(0, 0.0, pose, np.ones(pose.shape[0], dtype=bool), memory, adv)


class StepInfo(NamedTuple):
    """What happened during a tick."""

    fleet: FleetInfo
    caught: IntArray  # (N,) index of the predator that inactivated the UAV this tick, else -1


@njit
def contacts(adv: Adversaries) -> FloatArray:
    """Where the contacts of swarmd.core.estimates truly are, (P + 1, 2): the predators, then
    the target."""
    n_pred = adv.pred_pose.shape[0]
    truth = np.empty((n_pred + 1, 2))
    truth[:n_pred] = adv.pred_pose[:, :2]
    truth[n_pred] = adv.target_pose[:2]
    return truth


@njit
def observe(world: World, prm: Any, noise: FloatArray) -> FleetObservation:
    """What the fleet's sensors measure of the world (swarmd.core.estimates.sense): each active
    UAV the predators within its sensing range, and the target; `noise` a (N, P + 1, 2)
    standard normal draw, empty for exact sensors."""
    truth = contacts(world.adversaries)
    e = prm.estimation
    m = sense(
        world.fleet_pose, world.fleet_active, truth, np.ones(truth.shape[0], np.bool_),
        prm.fleet.sensing_range, e.range_sd, e.bearing_sd, noise,
    )  # fmt: skip
    return FleetObservation(world.fleet_pose, world.fleet_active, m.pos, m.seen, np.zeros((0, 2)))


@njit
def advance_world(
    world: World, u1: FloatArray, u2: FloatArray, prm: Any, pred_v_max: FloatArray,
    dt: float, disturbance: FloatArray, fleet_memory: FleetMemory,
) -> tuple[World, IntArray]:  # fmt: skip
    """Advance the physical world one tick under the fleet's commands (u1, u2).

    Predators (Algorithm 3) and the target (Algorithm 4) run their own guidance and the same
    tracking controller; all agents move by the unicycle plant with `disturbance`, a
    (N + P + 1, 2) draw of Delta (eq. 38; empty for none): fleet rows first, then predators,
    then the target. A UAV that ends the tick within r_down of a predator is inactivated for
    good. Returns the new world (carrying `fleet_memory`) and, per UAV, the predator that
    caught it this tick (-1 if none). `prm` is the world's parameter record."""
    adv = world.adversaries
    pp, tp, ctl = prm.predators, prm.target, prm.control
    n = world.fleet_pose.shape[0]
    n_pred = adv.pred_pose.shape[0]
    active = world.fleet_active
    prey_idx = np.flatnonzero(active)
    prey_pos = np.ascontiguousarray(world.fleet_pose[prey_idx, :2])
    target = adv.target_pose[:2].copy()

    # Algorithm 3: modes, prey (eq. 27), velocity (eqs. 25-29), tracked by the same controller.
    pred_pos = np.ascontiguousarray(adv.pred_pose[:, :2])
    dist = prey_distances(pred_pos, prey_pos)
    pred_mode = predator_modes(pred_pos, adv.pred_mode, adv.pred_home, dist, pp.R_ps, pp.territory)
    local_of = np.full(n, -1, np.int64)  # fleet index -> index among the active prey
    local_of[prey_idx] = np.arange(prey_idx.shape[0])
    kept = np.full(n_pred, -1, np.int64)
    for p in range(n_pred):
        if 0 <= adv.pred_prey[p] < n:
            kept[p] = local_of[adv.pred_prey[p]]  # -1 once caught
    to_target = target_distances(prey_pos, target)
    local = assign_prey(dist, pred_mode == HUNTING, kept, pp.R_ps, to_target, pp.prey_to_target)
    v_pred = predator_velocity(pred_pos, pred_mode, local, prey_pos, target, adv.pred_home, pp,
                               pred_v_max)  # fmt: skip
    p_u1, p_u2, pred_tracker = follow(
        adv.pred_pose, adv.pred_tracker, v_pred, dt, ctl, pred_v_max, pp.yaw_rate_max
    )
    new_pred = adv.pred_pose.copy()
    pred_prey = np.full(n_pred, -1, np.int64)
    for p in range(n_pred):
        move(new_pred, p, p_u1[p], p_u2[p], dt, disturbance, n + p)
        if local[p] >= 0:
            pred_prey[p] = prey_idx[local[p]]

    # Algorithm 4 (eq. 30): flee the nearest UAV within r_tp.
    new_target = adv.target_pose.reshape(1, 3).copy()
    target_tracker = adv.target_tracker
    v_target, target_mode = target_velocity(target, prey_pos, tp)
    if tp.mobile:  # a stationary target has nothing to track
        t_u1, t_u2, target_tracker = follow(
            new_target, adv.target_tracker, v_target.reshape(1, 2), dt, ctl,
            np.full(1, tp.v_max), tp.yaw_rate_max,
        )  # fmt: skip
        move(new_target, 0, t_u1[0], t_u2[0], dt, disturbance, n + n_pred)

    # Eqs. (6)-(7) for the fleet; inactive UAVs do not move. Then inactivation within r_down.
    new_fleet = world.fleet_pose.copy()
    for k in range(n):
        if active[k]:
            move(new_fleet, k, u1[k], u2[k], dt, disturbance, k)
        else:
            move(new_fleet, k, 0.0, 0.0, dt, disturbance, -1)
    caught = np.full(n, -1, np.int64)
    fleet_active = active.copy()
    for k in range(n):
        if not active[k] or n_pred == 0:
            continue
        best, bd = 0, np.inf
        for p in range(n_pred):
            dx = new_fleet[k, 0] - new_pred[p, 0]
            dy = new_fleet[k, 1] - new_pred[p, 1]
            d = np.sqrt(dx * dx + dy * dy)
            if d < bd:
                best, bd = p, d
        if bd <= prm.fleet.r_down:
            caught[k] = best
            fleet_active[k] = False

    new_adv = Adversaries(
        new_pred, adv.pred_home, pred_mode, pred_prey, pred_tracker, new_target[0], target_mode,
        target_tracker,
    )  # fmt: skip
    k1 = world.k + 1
    return World(k1, k1 * dt, new_fleet, fleet_active, fleet_memory, new_adv), caught


@njit
def world_step(
    world: World, prm: Any, pred_v_max: FloatArray, dt: float, disturbance: FloatArray,
    noise: FloatArray,
) -> tuple[World, StepInfo]:  # fmt: skip
    """One tick of the whole model, the fleet's sensing (`noise` as `observe` takes it),
    guidance and control, then `advance_world`, for clusters as connected components (DBSCAN
    min_samples = 1)."""
    obs = observe(world, prm, noise)
    u1, u2, memory, info = guidance_step(obs, world.fleet_memory, dt, prm)
    new_world, caught = advance_world(world, u1, u2, prm, pred_v_max, dt, disturbance, memory)
    return new_world, StepInfo(info, caught)


def _disturbance(disturbance: FloatArray | None) -> FloatArray:
    if disturbance is None:
        return NO_DISTURBANCE
    return np.ascontiguousarray(disturbance, dtype=np.float64)


def advance(
    world: World,
    u1: FloatArray,
    u2: FloatArray,
    params: WorldParams,
    dt: float,
    disturbance: FloatArray | None = None,
    fleet_memory: FleetMemory | None = None,
) -> tuple[World, IntArray]:
    """`advance_world` for callers that hold parameter objects (the simulated vehicles); the
    new world carries `fleet_memory` itself (the old world's when None), not a copy."""
    memory = world.fleet_memory if fleet_memory is None else fleet_memory
    new_world, caught = advance_world(
        world,
        np.ascontiguousarray(u1, dtype=np.float64),
        np.ascontiguousarray(u2, dtype=np.float64),
        record_of(params)[0],
        np.ascontiguousarray(params.predators.v_max, dtype=np.float64),
        dt,
        _disturbance(disturbance),
        memory,
    )
    return new_world._replace(fleet_memory=memory), caught


class Link(Protocol):
    """What carries the fleet's sensing to its guidance and its commands to the vehicles: on a
    live flight MAVLink, which keeps only so much of each (swarmd.sim.wire models it); the
    model's own step has none."""

    def seen(self, obs: FleetObservation) -> FleetObservation:
        """The observation as the guidance receives it."""
        ...

    def flown(self, u1: FloatArray, u2: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The commands as the vehicles fly them."""
        ...


def step(
    world: World,
    params: WorldParams,
    dt: float,
    disturbance: FloatArray | None = None,
    noise: FloatArray | None = None,
    link: Link | None = None,
) -> tuple[World, StepInfo]:
    """One tick of the whole model: `world_step`, or with DBSCAN's min_samples > 1 the same
    laws with the clusters relabelled by scikit-learn in between. `noise`: the sensors' draw
    (`observe`), None for exact sensors; `link`: what the observation and the commands go
    through between the world and the guidance, None for nothing."""
    prm = record_of(params)[0]
    v_max = np.ascontiguousarray(params.predators.v_max, dtype=np.float64)
    dist = _disturbance(disturbance)
    nz = NO_NOISE if noise is None else np.ascontiguousarray(noise, dtype=np.float64)
    if params.spacing.min_samples <= 1 and link is None:
        out: tuple[World, StepInfo] = world_step(world, prm, v_max, dt, dist, nz)
        return out
    obs = observe(world, prm, nz)
    if link is not None:
        obs = link.seen(obs)
    u1, u2, memory, info = fleet_guidance(obs, world.fleet_memory, dt, params)
    if link is not None:
        u1, u2 = link.flown(u1, u2)
    new_world, caught = advance_world(world, u1, u2, prm, v_max, dt, dist, memory)
    return new_world, StepInfo(info, caught)


__all__ = [
    "Adversaries", "Link", "StepInfo", "World", "advance", "contacts", "observe", "step",
    "world_step",
]  # fmt: skip
