"""Fleet guidance: one tick of Algorithm 1, the network (Section IV), eq. (18) and the escape of
Section V-A, ending in (u1, u2) from the tracking controller. Pure: the caller passes in what
the fleet observes (its own poses, the predators it can see, the target) and its memory.

Modes (Fig. 2), in priority order for an active UAV: EVADING when a sensed predator is within
2 r_p (zones II-IV); PURSUING when the target is within pursuit_radius or the
disc of its cluster's gathered lattice (tests.oracle.arrival); REUNITING while the
active network is split into more than one cluster; FORAGING otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarmd.core.modes import FleetMode
from swarmd.core.params import WorldParams
from tests.oracle.arrival import arrival
from tests.oracle.clustering import dbscan_labels
from tests.oracle.coherence import body_separation, spacing_potential
from tests.oracle.diffusion import atc_group_velocity
from tests.oracle.estimates import finite_difference
from tests.oracle.evasion import escape_heading, escape_reference
from tests.oracle.fish import ZONE_I, ZONE_IV, fish_velocity, nearest_threat, zones
from tests.oracle.geometry import BoolArray, FloatArray, IntArray, norm, saturate
from tests.oracle.neighbours import radius_graph
from tests.oracle.reunion import reunion_velocity
from tests.oracle.tracking import Tracker, follow, track


@dataclass(frozen=True, slots=True, eq=False)
class FleetObservation:
    """What the fleet knows at a tick: its own poses, the predators it can see, the target."""

    pose: FloatArray  # (N, 3)
    active: BoolArray  # (N,) flying and part of the network
    pred_pos: FloatArray  # (P, 2)
    pred_seen: BoolArray  # (P,) position known this tick
    target: FloatArray  # (2,) known to all (Section II)
    # (B, 2) bodies in the air out of the network: only in the separation (eq. 16's repulsion)
    bodies: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass(frozen=True, slots=True, eq=False)
class FleetMemory:
    """What the fleet's guidance carries from tick to tick."""

    tracker: Tracker
    vg: FloatArray  # (N, 2) group velocity estimate v^g, eq. (17)
    v_prev: FloatArray  # (N, 2) last combined velocity, eq. (18)
    mode: IntArray  # (N,) FleetMode
    escaping: BoolArray  # (N,) flying an escape line
    esc_origin: FloatArray  # (N, 2) x(t0) of eq. (19)
    esc_heading: FloatArray  # (N,) th_d of eq. (21)
    esc_step: FloatArray  # (N,) n of eq. (19)
    pred_prev: FloatArray  # (P, 2) last predator positions, for eq. (22)
    pred_prev_seen: BoolArray  # (P,)
    target_prev: FloatArray  # (2,) for eq. (23)
    target_prev_valid: bool

    @staticmethod
    def initial(pose: FloatArray, n_predators: int) -> FleetMemory:
        n = pose.shape[0]
        return FleetMemory(
            tracker=Tracker.at(pose),
            vg=np.zeros((n, 2)),
            v_prev=np.zeros((n, 2)),
            mode=np.full(n, FleetMode.FORAGING, dtype=np.int64),
            escaping=np.zeros(n, dtype=bool),
            esc_origin=pose[:, :2].copy(),
            esc_heading=pose[:, 2].copy(),
            esc_step=np.zeros(n),
            pred_prev=np.zeros((n_predators, 2)),
            pred_prev_seen=np.zeros(n_predators, dtype=bool),
            target_prev=np.zeros(2),
            target_prev_valid=False,
        )


def restart(mem: FleetMemory, rows: BoolArray, pose: FloatArray) -> FleetMemory:
    """The memory with `rows` started afresh at `pose`, as FleetMemory.initial would: for a
    UAV that rejoins the network after being away (its old reference, group velocity and
    escape line describe a past it did not fly)."""
    fresh = FleetMemory.initial(pose, mem.pred_prev.shape[0])
    m = rows[:, None]
    return FleetMemory(
        tracker=Tracker(
            np.where(m, fresh.tracker.ref, mem.tracker.ref),
            np.where(rows, fresh.tracker.theta_d, mem.tracker.theta_d),
            np.where(rows, fresh.tracker.primed, mem.tracker.primed),
        ),
        vg=np.where(m, fresh.vg, mem.vg),
        v_prev=np.where(m, fresh.v_prev, mem.v_prev),
        mode=np.where(rows, fresh.mode, mem.mode),
        escaping=np.where(rows, fresh.escaping, mem.escaping),
        esc_origin=np.where(m, fresh.esc_origin, mem.esc_origin),
        esc_heading=np.where(rows, fresh.esc_heading, mem.esc_heading),
        esc_step=np.where(rows, fresh.esc_step, mem.esc_step),
        pred_prev=mem.pred_prev,
        pred_prev_seen=mem.pred_prev_seen,
        target_prev=mem.target_prev,
        target_prev_valid=mem.target_prev_valid,
    )


@dataclass(frozen=True, slots=True, eq=False)
class FleetInfo:
    """Diagnostics of a tick, per UAV (N,), for metrics and telemetry."""

    cluster: IntArray  # canonical cluster label, -1 for inactive UAVs
    n_clusters: int
    nearest: FloatArray  # distance to the nearest active UAV within comm range, inf if none
    edge_i: IntArray  # (E,) fleet indices of the communication links of the tick
    edge_j: IntArray  # (E,)
    edge_dist: FloatArray  # (E,) their lengths
    pred_vel: FloatArray  # (P, 2) the fleet's predator velocity estimates, eq. (22)
    target_vel: FloatArray  # (2,) the target velocity estimate, eq. (23)


def fleet_guidance(
    obs: FleetObservation,
    mem: FleetMemory,
    dt: float,
    params: WorldParams,
) -> tuple[FloatArray, FloatArray, FleetMemory, FleetInfo]:
    """One guidance and control tick: (u1, u2) per UAV, the new memory and diagnostics."""
    spacing, fleet, ctl = params.spacing, params.fleet, params.control
    target_mobile = params.target.mobile
    n = obs.pose.shape[0]
    idx = np.flatnonzero(obs.active)
    everyone = idx.size == n  # the common case: no gather/scatter copies needed

    def sel(full: np.ndarray) -> np.ndarray:
        return full if everyone else full[idx]

    pose = sel(obs.pose)
    pos = pose[:, :2]

    # Section V-B: predator and target velocity estimates, eqs. (22)-(23).
    pred_vel = finite_difference(
        obs.pred_pos, mem.pred_prev, obs.pred_seen & mem.pred_prev_seen, dt
    )
    target_vel = (obs.target - mem.target_prev) / dt if mem.target_prev_valid else np.zeros(2)

    # The tick's one neighbour search, then clusters (Section IV).
    graph = radius_graph(pos, spacing.comm_range)
    labels = dbscan_labels(graph, spacing.min_samples)
    n_clusters = int(labels.max()) + 1 if labels.size else 0
    if spacing.min_samples > 1:
        graph = graph.restrict(labels[graph.i] == labels[graph.j])

    # Coherent motion (eq. 16) and diffusion of v^g (eq. 17), per cluster by construction.
    delta = spacing_potential(
        graph, spacing.r, graph.dist <= spacing.social_range, spacing.cohesion
    ) + body_separation(pos, obs.bodies, spacing.r)
    vg = atc_group_velocity(graph, sel(mem.vg), sel(mem.v_prev), fleet.mu)

    # Algorithm 1 by zone, then pursuit of the target.
    threat = nearest_threat(pos, obs.pred_pos, obs.pred_seen, fleet.sensing_range)
    zone = zones(threat, fleet.r_p)
    va = fish_velocity(pos, obs.target, threat, pred_vel, fleet.r_p)
    target_rows = np.broadcast_to(obs.target, pos.shape)
    va, pursuing = arrival(pos, target_rows, zone, labels, n_clusters, va, spacing.r, fleet)

    vb = (
        reunion_velocity(pos, graph, labels, n_clusters, spacing.reunion_range)
        if n_clusters > 1
        else np.zeros_like(pos)
    )

    # Eq. (18): the combined velocity, saturated at v_max.
    chasing = zone == ZONE_I  # the arrival law acts, even where it asks for no pull
    acting = chasing | (norm(va) > 0.0) | (norm(vb) > 0.0)
    on = acting.astype(np.float64)[:, None] * fleet.lam
    v = on * (fleet.alpha * va + fleet.beta * vb) + (1.0 - on) * vg + fleet.gamma * delta
    if target_mobile:  # v^f inside the individual term: eq. (18) in the target's frame
        v = v + on * chasing[:, None] * target_vel[None, :]
    v = saturate(v, fleet.v_max)

    # Section V-A: the straight-line escape replaces eq. (18) inside r_p.
    escape = (zone == ZONE_IV) if fleet.line_escape else np.zeros(idx.size, bool)
    was = sel(mem.escaping)
    start = escape & ~was
    esc_origin = sel(mem.esc_origin).copy()
    esc_heading = sel(mem.esc_heading).copy()
    esc_step = np.where(escape, sel(mem.esc_step) + 1.0, 0.0)
    if start.any():
        esc_origin[start] = pos[start]
        esc_heading[start] = escape_heading(
            threat.offset[start],
            pred_vel[threat.index[start]],
            fleet.evasion_angle,
            fleet.printed_side,
        )
        esc_step[start] = 1.0

    # Tracking controller (Theorems 1-2) for the social UAVs, Theorem 1 alone on escape lines.
    tracker = mem.tracker
    ref0 = sel(tracker.ref).copy()
    rejoin = was & ~escape  # back from an escape: the reference restarts on the vehicle
    ref0[rejoin] = pos[rejoin]
    sub = Tracker(ref0, sel(tracker.theta_d), sel(tracker.primed))
    u1, u2, new_sub = follow(pose, sub, v, dt, ctl, fleet.speed_max, fleet.yaw_rate_max)
    new_ref = new_sub.ref
    new_theta_d = new_sub.theta_d
    if escape.any():
        e_ref, e_vel = escape_reference(
            esc_origin[escape], esc_heading[escape], esc_step[escape], dt, fleet.evasion_speed
        )
        e_u1, e_u2, e_theta_d = track(
            pose[escape],
            e_ref,
            e_vel,
            sub.theta_d[escape],
            sub.primed[escape],
            dt,
            ctl,
            fleet.speed_max,
            fleet.yaw_rate_max,
        )
        u1[escape], u2[escape] = e_u1, e_u2
        new_theta_d[escape] = e_theta_d
        new_ref[escape] = e_ref
        v[escape] = e_vel

    # Modes of Fig. 2.
    mode_active = np.where(
        zone != ZONE_I,
        FleetMode.EVADING,
        np.where(
            pursuing,
            FleetMode.PURSUING,
            FleetMode.REUNITING if n_clusters > 1 else FleetMode.FORAGING,
        ),
    )

    # Scatter back into fleet-sized arrays; inactive UAVs keep their memory and get (0, 0).
    def put(full: np.ndarray, part: np.ndarray) -> np.ndarray:
        if everyone:
            return part
        out = full.copy()
        out[idx] = part
        return out

    U1 = put(np.zeros(n), u1)
    U2 = put(np.zeros(n), u2)
    mode = put(np.full(n, FleetMode.INACTIVE, dtype=np.int64), mode_active.astype(np.int64))
    cluster = put(np.full(n, -1, dtype=np.int64), labels)
    nearest = put(np.full(n, np.inf), graph.nearest_distance())
    new_mem = FleetMemory(
        tracker=Tracker(
            put(tracker.ref, new_ref),
            put(tracker.theta_d, new_theta_d),
            put(tracker.primed, np.ones(idx.size, bool)),
        ),
        vg=put(mem.vg, vg),
        v_prev=put(mem.v_prev, v),
        mode=mode,
        escaping=put(mem.escaping, escape),
        esc_origin=put(mem.esc_origin, esc_origin),
        esc_heading=put(mem.esc_heading, esc_heading),
        esc_step=put(mem.esc_step, esc_step),
        pred_prev=obs.pred_pos.copy(),
        pred_prev_seen=obs.pred_seen.copy(),
        target_prev=obs.target.copy(),
        target_prev_valid=True,
    )
    info = FleetInfo(
        cluster, n_clusters, nearest, idx[graph.i], idx[graph.j], graph.dist, pred_vel, target_vel
    )
    return U1, U2, new_mem, info
