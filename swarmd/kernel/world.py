"""swarmd.core.world.advance and step compiled: predators (Algorithm 3, eqs. 25-29), the target
(Algorithm 4, eq. 30), the unicycle plant (eqs. 6-7, 38) and inactivation within r_down, in one
numba call; `step` pairs it with the compiled guidance. Tested equal to the core's on random
worlds (tests/unit/test_kernel_world.py). The offline simulator flies it; sim_autopilot keeps
the core's `advance`, which its vehicles call once per physics tick."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from swarmd.core.fleet import FleetMemory, FleetObservation
from swarmd.core.geometry import FloatArray, IntArray
from swarmd.core.modes import PredatorMode, TargetMode
from swarmd.core.params import WorldParams
from swarmd.core.tracking import Tracker
from swarmd.core.world import Adversaries, StepInfo, World, observe
from swarmd.kernel import laws
from swarmd.kernel.graph import NJIT
from swarmd.kernel.guidance import fleet_guidance

IDLE, HUNTING, RETURNING = (
    int(PredatorMode.IDLE),
    int(PredatorMode.HUNTING),
    int(PredatorMode.RETURNING),
)
FLEEING = int(TargetMode.FLEEING)


@numba.njit(**NJIT)
def _unit(x: float, y: float) -> tuple[float, float]:
    d = np.sqrt(x * x + y * y)
    if d > laws.TINY:
        s = 1.0 / d
        return x * s, y * s
    return 0.0, 0.0


@numba.njit(**NJIT)
def _assign_prey(dist: Any, hunting: Any) -> Any:
    """swarmd.core.predators.assign_prey: greedy on distance, one prey per predator."""
    n_pred, n_prey = dist.shape
    prey = np.full(n_pred, -1, np.int64)
    if n_prey == 0:
        return prey
    d = dist.copy()
    rounds = 0
    for p in range(n_pred):
        if hunting[p]:
            rounds += 1
        else:
            d[p, :] = np.inf
    for _ in range(min(rounds, n_prey)):
        bp, bq, bd = 0, 0, d[0, 0]
        for p in range(n_pred):  # np.argmin of the flattened array: the first minimum
            for q in range(n_prey):
                if d[p, q] < bd:
                    bp, bq, bd = p, q, d[p, q]
        if not np.isfinite(bd):
            break
        prey[bp] = bq
        d[bp, :] = np.inf
        d[:, bq] = np.inf
    return prey


@numba.njit(**NJIT)
def _move(pose: Any, k: int, u1: float, u2: float, dt: float, dist: Any, row: int) -> None:
    """swarmd.core.plant.unicycle_step for row k, in place, with disturbance row `row` (none
    when `dist` is empty or `row` is negative: a zero one, which changes no bit)."""
    theta = pose[k, 2]
    x = pose[k, 0] + dt * u1 * np.cos(theta)
    y = pose[k, 1] + dt * u1 * np.sin(theta)
    if dist.shape[0] > 0 and row >= 0:
        x += dt * dist[row, 0]
        y += dt * dist[row, 1]
    pose[k, 0], pose[k, 1] = x, y
    pose[k, 2] = laws.wrap(theta + dt * u2)


@numba.njit(**NJIT)
def _advance(
    fleet_pose: Any, active: Any, u1: Any, u2: Any, disturbance: Any,
    pred_pose: Any, pred_home: Any, pred_mode_prev: Any, pred_ref: Any, pred_theta: Any,
    pred_primed: Any, target_pose: Any, target_ref: Any, target_theta: Any, target_primed: Any,
    dt: float, R_ps: float, territory: float, r_pp: float, guard_radius: float,
    gamma3: float, gamma4: float, gamma5: float, pred_vmax: Any, pred_yaw: float,
    mobile: bool, r_tp: float, t_gain: float, t_vmax: float, t_yaw: float,
    k1: float, a_c: Any, eta: float, phi: float, cos_min: float, leash: float, r_down: float,
) -> tuple[Any, Any, Any, Any, Any, Any, Any, Any, Any, Any, int, Any]:  # fmt: skip
    n = fleet_pose.shape[0]
    n_pred = pred_pose.shape[0]
    prey_idx = np.flatnonzero(active)
    n_prey = prey_idx.shape[0]
    tx, ty = target_pose[0], target_pose[1]

    # Algorithm 3: modes, prey, velocity (eqs. 25-29), tracked by the same controller.
    dist = np.empty((n_pred, n_prey))
    for p in range(n_pred):
        for q in range(n_prey):
            dx = pred_pose[p, 0] - fleet_pose[prey_idx[q], 0]
            dy = pred_pose[p, 1] - fleet_pose[prey_idx[q], 1]
            dist[p, q] = np.sqrt(dx * dx + dy * dy)
    mode = np.empty(n_pred, np.int64)
    for p in range(n_pred):
        hx, hy = pred_pose[p, 0] - pred_home[p, 0], pred_pose[p, 1] - pred_home[p, 1]
        from_home = np.sqrt(hx * hx + hy * hy)
        returning = from_home > territory or (
            pred_mode_prev[p] == RETURNING and from_home > 0.25 * territory
        )
        hunting = n_prey > 0 and dist[p].min() <= R_ps
        mode[p] = RETURNING if returning else (HUNTING if hunting else IDLE)
    local = _assign_prey(dist, mode == HUNTING)
    new_pred = pred_pose.copy()
    new_pred_ref = np.empty((n_pred, 2))
    new_pred_theta = np.empty(n_pred)
    pred_prey = np.full(n_pred, -1, np.int64)
    for p in range(n_pred):
        px, py = pred_pose[p, 0], pred_pose[p, 1]
        hx, hy = 0.0, 0.0
        if mode[p] == HUNTING and local[p] >= 0:
            q = prey_idx[local[p]]
            hx, hy = _unit(fleet_pose[q, 0] - px, fleet_pose[q, 1] - py)  # eq. (28)
        elif mode[p] == RETURNING:
            hx, hy = _unit(pred_home[p, 0] - px, pred_home[p, 1] - py)
        sx, sy = 0.0, 0.0  # eq. (25)
        for q in range(n_pred):
            ox, oy = px - pred_pose[q, 0], py - pred_pose[q, 1]
            d = np.sqrt(ox * ox + oy * oy)
            if d < r_pp and d > 0.0:
                ux, uy = _unit(ox, oy)
                sx += (r_pp - d) * ux
                sy += (r_pp - d) * uy
        ox, oy = px - tx, py - ty  # eq. (26), from the guard band in
        d_t = np.sqrt(ox * ox + oy * oy)
        zx, zy = 0.0, 0.0
        if d_t < guard_radius:
            ux, uy = _unit(ox, oy)
            zx, zy = (guard_radius - d_t) * ux, (guard_radius - d_t) * uy
        vm = pred_vmax[p]
        vx = vm * (gamma3 * hx + gamma4 * sx + gamma5 * zx)
        vy = vm * (gamma3 * hy + gamma4 * sy + gamma5 * zy)
        outx, outy = _unit(ox, oy)
        inward = min(vx * outx + vy * outy, 0.0)
        if d_t < guard_radius:  # skirt the zone: no motion toward the target
            vx -= inward * outx
            vy -= inward * outy
        speed = np.sqrt(vx * vx + vy * vy)
        scale = min(1.0, vm / speed) if speed > laws.TINY else 1.0
        vx, vy = vx * scale, vy * scale
        rx, ry = pred_ref[p, 0], pred_ref[p, 1]
        ex, ey = rx - px, ry - py
        d = np.sqrt(ex * ex + ey * ey)
        s = min(1.0, leash / d) if d > leash else 1.0
        rx, ry = px + ex * s, py + ey * s
        pu1, pu2, new_pred_theta[p] = laws.track_one(
            px, py, pred_pose[p, 2], rx, ry, vx, vy, pred_theta[p], pred_primed[p], dt, k1, a_c,
            eta, phi, cos_min, vm, pred_yaw,
        )  # fmt: skip
        new_pred_ref[p, 0], new_pred_ref[p, 1] = rx + dt * vx, ry + dt * vy
        _move(new_pred, p, pu1, pu2, dt, disturbance, n + p)
        if local[p] >= 0:
            pred_prey[p] = prey_idx[local[p]]

    # Algorithm 4 (eq. 30): flee the nearest UAV within r_tp.
    target_mode = 0
    new_target = target_pose.reshape(1, 3).copy()
    new_target_ref = target_ref.copy()
    new_target_theta = target_theta.copy()
    if mobile:
        vx, vy = 0.0, 0.0
        if n_prey > 0:
            best, bd = 0, np.inf
            for q in range(n_prey):
                ox = tx - fleet_pose[prey_idx[q], 0]
                oy = ty - fleet_pose[prey_idx[q], 1]
                d = np.sqrt(ox * ox + oy * oy)
                if d < bd:
                    best, bd = q, d
            if bd < r_tp:
                ox = tx - fleet_pose[prey_idx[best], 0]
                oy = ty - fleet_pose[prey_idx[best], 1]
                ux, uy = _unit(ox, oy)
                vx, vy = t_gain * (r_tp - bd) * ux, t_gain * (r_tp - bd) * uy
                speed = np.sqrt(vx * vx + vy * vy)
                scale = min(1.0, t_vmax / speed) if speed > laws.TINY else 1.0
                vx, vy = vx * scale, vy * scale
                target_mode = FLEEING
        rx, ry = target_ref[0, 0], target_ref[0, 1]
        ex, ey = rx - tx, ry - ty
        d = np.sqrt(ex * ex + ey * ey)
        s = min(1.0, leash / d) if d > leash else 1.0
        rx, ry = tx + ex * s, ty + ey * s
        tu1, tu2, new_target_theta[0] = laws.track_one(
            tx, ty, target_pose[2], rx, ry, vx, vy, target_theta[0], target_primed[0], dt, k1,
            a_c, eta, phi, cos_min, t_vmax, t_yaw,
        )  # fmt: skip
        new_target_ref[0, 0], new_target_ref[0, 1] = rx + dt * vx, ry + dt * vy
        _move(new_target, 0, tu1, tu2, dt, disturbance, n + n_pred)

    # Eqs. (6)-(7) for the fleet; inactive UAVs do not move. Then inactivation within r_down.
    new_fleet = fleet_pose.copy()
    for k in range(n):
        if active[k]:
            _move(new_fleet, k, u1[k], u2[k], dt, disturbance, k)
        else:  # as the reference: a zero command and a zero disturbance (theta re-wrapped)
            _move(new_fleet, k, 0.0, 0.0, dt, disturbance, -1)
    caught = np.full(n, -1, np.int64)
    fleet_active = active.copy()
    if n_pred > 0:
        for k in range(n):
            if not active[k]:
                continue
            best, bd = 0, np.inf
            for p in range(n_pred):
                dx = new_fleet[k, 0] - new_pred[p, 0]
                dy = new_fleet[k, 1] - new_pred[p, 1]
                d = np.sqrt(dx * dx + dy * dy)
                if d < bd:
                    best, bd = p, d
            if bd <= r_down:
                caught[k] = best
                fleet_active[k] = False
    return (
        new_fleet, fleet_active, caught, new_pred, mode, pred_prey, new_pred_ref,
        new_pred_theta, new_target[0], new_target_ref, target_mode, new_target_theta,
    )  # fmt: skip


def advance(
    world: World,
    u1: FloatArray,
    u2: FloatArray,
    params: WorldParams,
    dt: float,
    disturbance: FloatArray | None = None,
    fleet_memory: FleetMemory | None = None,
) -> tuple[World, IntArray]:
    """swarmd.core.world.advance, compiled; the same signature and results."""
    adv = world.adversaries
    pp, tp, ctl = params.predators, params.target, params.control
    n_pred = adv.pred_pose.shape[0]
    dist = np.zeros((0, 2)) if disturbance is None else np.ascontiguousarray(disturbance)
    out = _advance(
        world.fleet_pose, world.fleet_active, np.ascontiguousarray(u1, dtype=np.float64),
        np.ascontiguousarray(u2, dtype=np.float64), dist,
        adv.pred_pose, adv.pred_home, adv.pred_mode, adv.pred_tracker.ref,
        adv.pred_tracker.theta_d, adv.pred_tracker.primed, adv.target_pose,
        adv.target_tracker.ref, adv.target_tracker.theta_d, adv.target_tracker.primed,
        dt, pp.R_ps, pp.territory, pp.r_pp, pp.r_ft + pp.guard, pp.gamma3, pp.gamma4,
        pp.gamma5, np.ascontiguousarray(pp.v_max, dtype=np.float64), pp.yaw_rate_max,
        tp.mobile, tp.r_tp, tp.gain, tp.v_max, tp.yaw_rate_max,
        ctl.k1, np.ascontiguousarray(ctl.A_c, dtype=np.float64), ctl.eta, ctl.boundary_layer,
        ctl.cos_min, ctl.leash, params.fleet.r_down,
    )  # fmt: skip
    (fleet_pose, fleet_active, caught, pred_pose, pred_mode, pred_prey, pred_ref, pred_theta,
     target_pose, target_ref, target_mode, target_theta) = out  # fmt: skip
    target_tracker = adv.target_tracker
    if tp.mobile:
        target_tracker = Tracker(target_ref, target_theta, np.ones(1, dtype=bool))
    new_adv = Adversaries(
        pred_pose,
        adv.pred_home,
        pred_mode,
        pred_prey,
        Tracker(pred_ref, pred_theta, np.ones(n_pred, dtype=bool)),
        target_pose,
        int(target_mode),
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
    world: World, params: WorldParams, dt: float, disturbance: FloatArray | None = None
) -> tuple[World, StepInfo]:
    """swarmd.core.world.step with the compiled guidance and the compiled advance."""
    obs: FleetObservation = observe(world)
    u1, u2, memory, info = fleet_guidance(
        obs,
        world.fleet_memory,
        dt,
        params.spacing,
        params.fleet,
        params.control,
        params.target.mobile,
    )
    new_world, caught = advance(world, u1, u2, params, dt, disturbance, memory)
    return new_world, StepInfo(info, caught)
