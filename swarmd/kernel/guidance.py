"""swarmd.core.fleet.fleet_guidance compiled: the same tick (Algorithm 1, Section IV, eq. (18),
the escape of Section V-A, the tracking controller) with the same inputs and outputs, in two
numba calls instead of about a thousand numpy ones. The core stays the reference and the
definition; this twin is tested equal to it on random states (tests/unit/test_kernel_guidance.py)
and used where speed counts: the offline simulator and the live daemon.

Not compiled: DBSCAN with min_samples > 1 (the reference runs, it needs scikit-learn), and the
nearest other cluster of large split fleets (the reference's k-d tree; brute force below
BRUTE_FORCE_MAX UAVs)."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from swarmd.core.fleet import FleetInfo, FleetMemory, FleetObservation
from swarmd.core.fleet import fleet_guidance as reference_guidance
from swarmd.core.geometry import FloatArray
from swarmd.core.modes import FleetMode
from swarmd.core.params import ControlParams, FleetParams, SpacingParams
from swarmd.core.reunion import nearest_other_cluster as reference_nearest_other
from swarmd.core.tracking import Tracker
from swarmd.kernel import laws
from swarmd.kernel.graph import NJIT, component_labels, nearest_distance, radius_pairs

BRUTE_FORCE_MAX = 1000  # UAVs: above, the nearest other cluster comes from the k-d tree
FORAGING, EVADING = int(FleetMode.FORAGING), int(FleetMode.EVADING)
REUNITING, PURSUING = int(FleetMode.REUNITING), int(FleetMode.PURSUING)
INACTIVE = int(FleetMode.INACTIVE)


@numba.njit(**NJIT)
def _network(pos: Any, comm_range: float) -> tuple[Any, Any, Any, Any, Any, int]:
    ei, ej, dist, offset = radius_pairs(pos, comm_range)
    labels, count = component_labels(pos.shape[0], ei, ej)
    return ei, ej, dist, offset, labels, count


@numba.njit(**NJIT)
def _tick(
    pose: Any, vg_prev: Any, v_prev: Any, ref_prev: Any, theta_prev: Any, primed: Any,
    escaping: Any, esc_origin_prev: Any, esc_heading_prev: Any, esc_step_prev: Any,
    pred_vel: Any, pred_pos: Any, pred_seen: Any, target: Any, target_vel: Any,
    ei: Any, ej: Any, dist: Any, offset: Any, n_clusters: int, other: Any, dt: float,
    prm: Any, a_c: Any,
) -> tuple[Any, Any, Any, Any, Any, Any, Any, Any, Any, Any, Any]:  # fmt: skip
    (r, social, cohesion, alpha, beta, gamma, lam, mu, v_max, speed_max, yaw_max, r_p, sensing,
     evasion_angle, evasion_speed, line, pursuit_radius, arrival_radius, mobile, k1, eta, phi,
     cos_min, leash) = prm  # fmt: skip
    line_planner, target_mobile = line > 0.5, mobile > 0.5
    n = pose.shape[0]
    pos = pose[:, :2]
    delta = laws.spacing_potential(n, ei, ej, dist, offset, r, social, cohesion)
    vg = laws.atc_group_velocity(n, ei, ej, vg_prev, v_prev, mu)
    t_idx, t_off, t_dist = laws.nearest_threat(pos, pred_pos, pred_seen, sensing)
    zone = np.empty(n, np.int64)
    for k in range(n):
        zone[k] = laws.zone_of(t_dist[k], r_p)
    va = laws.fish_velocity(pos, target, zone, t_idx, t_off, t_dist, pred_vel, r_p)
    pursuing = np.zeros(n, np.bool_)
    for k in range(n):
        dx, dy = target[0] - pos[k, 0], target[1] - pos[k, 1]
        to_target = np.sqrt(dx * dx + dy * dy)
        pursuing[k] = zone[k] == laws.ZONE_I and to_target < pursuit_radius
        if pursuing[k] and not target_mobile:
            taper = min(1.0, to_target / max(arrival_radius, 1e-9))
            va[k, 0] *= taper
            va[k, 1] *= taper
    if n_clusters > 1:
        vb = laws.reunion_velocity(pos, ei, ej, dist, offset, other)
    else:
        vb = np.zeros((n, 2))

    # Eq. (18), saturated at v_max.
    v = np.empty((n, 2))
    for k in range(n):
        active = (
            np.sqrt(va[k, 0] ** 2 + va[k, 1] ** 2) > 0.0
            or np.sqrt(vb[k, 0] ** 2 + vb[k, 1] ** 2) > 0.0
        )
        on = lam if active else 0.0
        for c in range(2):
            v[k, c] = on * (alpha * va[k, c] + beta * vb[k, c]) + (1.0 - on) * vg[k, c]
            v[k, c] += gamma * delta[k, c]
            if target_mobile and pursuing[k]:
                v[k, c] += target_vel[c]
        speed = np.sqrt(v[k, 0] * v[k, 0] + v[k, 1] * v[k, 1])
        scale = min(1.0, v_max / speed) if speed > laws.TINY else 1.0
        v[k, 0] *= scale
        v[k, 1] *= scale

    # Section V-A: the straight-line escape inside r_p; the controller for everyone.
    escape = np.zeros(n, np.bool_)
    esc_origin = esc_origin_prev.copy()
    esc_heading = esc_heading_prev.copy()
    esc_step = np.zeros(n)
    u1 = np.empty(n)
    u2 = np.empty(n)
    new_ref = np.empty((n, 2))
    new_theta = np.empty(n)
    for k in range(n):
        escape[k] = line_planner and zone[k] == laws.ZONE_IV
        if escape[k]:
            esc_step[k] = esc_step_prev[k] + 1.0
            if not escaping[k]:
                esc_origin[k, 0], esc_origin[k, 1] = pos[k, 0], pos[k, 1]
                p = t_idx[k]
                esc_heading[k] = laws.escape_heading(
                    t_off[k, 0], t_off[k, 1], pred_vel[p, 0], pred_vel[p, 1], evasion_angle
                )
                esc_step[k] = 1.0
        x, y, theta = pose[k, 0], pose[k, 1], pose[k, 2]
        rx, ry = ref_prev[k, 0], ref_prev[k, 1]
        if escaping[k] and not escape[k]:  # back from an escape: the reference restarts here
            rx, ry = x, y
        ex, ey = rx - x, ry - y  # leash: the reference within `leash` of the vehicle
        d = np.sqrt(ex * ex + ey * ey)
        s = min(1.0, leash / d) if d > leash else 1.0
        rx, ry = x + ex * s, y + ey * s
        if escape[k]:
            cx, cy = np.cos(esc_heading[k]), np.sin(esc_heading[k])
            lam_n = evasion_speed * dt * esc_step[k]
            rx, ry = esc_origin[k, 0] + lam_n * cx, esc_origin[k, 1] + lam_n * cy
            v[k, 0], v[k, 1] = evasion_speed * cx, evasion_speed * cy
            new_ref[k, 0], new_ref[k, 1] = rx, ry
        else:
            new_ref[k, 0], new_ref[k, 1] = rx + dt * v[k, 0], ry + dt * v[k, 1]
        u1[k], u2[k], new_theta[k] = laws.track_one(
            x, y, theta, rx, ry, v[k, 0], v[k, 1], theta_prev[k], primed[k], dt, k1, a_c,
            eta, phi, cos_min, speed_max, yaw_max,
        )  # fmt: skip

    # Modes of Fig. 2.
    mode = np.empty(n, np.int64)
    for k in range(n):
        if zone[k] != laws.ZONE_I:
            mode[k] = EVADING
        elif pursuing[k]:
            mode[k] = PURSUING
        else:
            mode[k] = REUNITING if n_clusters > 1 else FORAGING
    return u1, u2, vg, v, new_ref, new_theta, escape, esc_origin, esc_heading, esc_step, mode


_PACKED: dict[tuple[int, int, int, bool], tuple[Any, ...]] = {}


def _packed(
    spacing: SpacingParams, fleet: FleetParams, ctl: ControlParams, mobile: bool
) -> tuple[FloatArray, FloatArray]:
    """The tick's scalar parameters as one array (a numba call checks each argument: 24 floats
    would cost more than the arithmetic), kept per parameter objects (frozen, so the same
    objects mean the same values; they are kept alive with their array)."""
    key = (id(spacing), id(fleet), id(ctl), mobile)
    hit = _PACKED.get(key)
    if hit is None or hit[0] is not spacing or hit[1] is not fleet or hit[2] is not ctl:
        prm = np.array(
            [
                spacing.r, spacing.social_range, spacing.cohesion, fleet.alpha, fleet.beta,
                fleet.gamma, fleet.lam, fleet.mu, fleet.v_max, float(fleet.speed_max),
                fleet.yaw_rate_max, fleet.r_p, fleet.sensing_range, fleet.evasion_angle,
                fleet.evasion_speed, float(fleet.evasion_planner == "line"), fleet.pursuit_radius,
                fleet.arrival_radius, float(mobile), ctl.k1, ctl.eta, ctl.boundary_layer,
                ctl.cos_min, ctl.leash,
            ]
        )  # fmt: skip
        a_c = np.ascontiguousarray(ctl.A_c, dtype=np.float64)
        if len(_PACKED) > 64:
            _PACKED.clear()
        hit = _PACKED[key] = (spacing, fleet, ctl, prm, a_c)
    return hit[3], hit[4]


def warm_up() -> None:
    """Compile (or load from the disk cache) every kernel a tick may call, on a tiny split
    fleet with a predator near, so that no real tick pays for it (a first compile takes
    seconds)."""
    pose = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.5], [50.0, 0.0, 1.0]])
    obs = FleetObservation(
        pose, np.ones(3, dtype=bool), np.array([[0.5, 0.5]]), np.ones(1, dtype=bool), np.zeros(2)
    )
    spacing = SpacingParams(r=1.0, eps=0.1, social_range=1.1, comm_range=2.0)
    fleet = FleetParams(
        alpha=1.0, beta=1.0, gamma=1.0, lam=0.5, mu=0.5, v_max=1.0, speed_max=1.0,
        yaw_rate_max=1.0, r_p=1.0, r_down=0.1, sensing_range=10.0, evasion_angle=0.5,
        evasion_speed=1.0, evasion_planner="line", pursuit_radius=1.0, arrival_radius=1.0,
    )  # fmt: skip
    ctl = ControlParams(k1=1.0, A_c=-np.eye(2), eta=0.1, boundary_layer=0.5, cos_min=0.1, leash=1.0)
    fleet_guidance(obs, FleetMemory.initial(pose, 1), 0.1, spacing, fleet, ctl, False)


def fleet_guidance(
    obs: FleetObservation,
    mem: FleetMemory,
    dt: float,
    spacing: SpacingParams,
    fleet: FleetParams,
    ctl: ControlParams,
    target_mobile: bool,
) -> tuple[FloatArray, FloatArray, FleetMemory, FleetInfo]:
    """swarmd.core.fleet.fleet_guidance, compiled; the same signature and results."""
    if spacing.min_samples > 1:
        return reference_guidance(obs, mem, dt, spacing, fleet, ctl, target_mobile)
    n = obs.pose.shape[0]
    idx = np.flatnonzero(obs.active)
    everyone = idx.size == n

    def sel(full: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(full if everyone else full[idx])

    pose = sel(obs.pose)
    valid = obs.pred_seen & mem.pred_prev_seen
    pred_vel = np.where(valid[:, None], (obs.pred_pos - mem.pred_prev) / dt, 0.0)
    target_vel = (obs.target - mem.target_prev) / dt if mem.target_prev_valid else np.zeros(2)
    ei, ej, dist, offset, labels, n_clusters = _network(pose[:, :2].copy(), spacing.comm_range)
    if n_clusters < 2:
        other = np.full(idx.size, -1, dtype=np.int64)
    elif idx.size <= BRUTE_FORCE_MAX:
        other, _ = laws.nearest_other_cluster(pose[:, :2].copy(), labels, spacing.reunion_range)
    else:
        other, _ = reference_nearest_other(pose[:, :2], labels, n_clusters, spacing.reunion_range)
    tr = mem.tracker
    prm, a_c = _packed(spacing, fleet, ctl, target_mobile)
    u1, u2, vg, v, ref, theta_d, escape, esc_origin, esc_heading, esc_step, mode_active = _tick(
        pose, sel(mem.vg), sel(mem.v_prev), sel(tr.ref), sel(tr.theta_d), sel(tr.primed),
        sel(mem.escaping), sel(mem.esc_origin), sel(mem.esc_heading), sel(mem.esc_step),
        np.ascontiguousarray(pred_vel), np.ascontiguousarray(obs.pred_pos, dtype=np.float64),
        np.ascontiguousarray(obs.pred_seen), np.ascontiguousarray(obs.target, dtype=np.float64),
        np.ascontiguousarray(target_vel, dtype=np.float64),
        ei, ej, dist, offset, n_clusters, other, dt, prm, a_c,
    )  # fmt: skip

    def put(full: np.ndarray, part: np.ndarray) -> np.ndarray:
        if everyone:
            return part
        out = full.copy()
        out[idx] = part
        return out

    def fill(value: float, part: np.ndarray) -> np.ndarray:
        if everyone:
            return part
        out = np.full(n, value, dtype=part.dtype)
        out[idx] = part
        return out

    new_mem = FleetMemory(
        tracker=Tracker(
            put(tr.ref, ref), put(tr.theta_d, theta_d), put(tr.primed, np.ones(idx.size, bool))
        ),
        vg=put(mem.vg, vg),
        v_prev=put(mem.v_prev, v),
        mode=fill(INACTIVE, mode_active),
        escaping=put(mem.escaping, escape),
        esc_origin=put(mem.esc_origin, esc_origin),
        esc_heading=put(mem.esc_heading, esc_heading),
        esc_step=put(mem.esc_step, esc_step),
        pred_prev=obs.pred_pos.copy(),
        pred_prev_seen=obs.pred_seen.copy(),
        target_prev=obs.target.copy(),
        target_prev_valid=True,
    )
    nearest = nearest_distance(idx.size, ei, ej, dist)
    info = FleetInfo(
        fill(-1, labels),
        n_clusters,
        fill(np.inf, nearest),
        ei if everyone else idx[ei],
        ej if everyone else idx[ej],
        dist,
        pred_vel,
        target_vel,
    )
    return fill(0.0, u1), fill(0.0, u2), new_mem, info
