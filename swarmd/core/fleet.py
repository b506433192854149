"""Fleet guidance: one tick of Algorithm 1, the network (Section IV), eq. (18) and the escape of
Section V-A, ending in (u1, u2) from the tracking controller. Pure: the caller passes in what
the fleet observes (its own poses, the predators it can see, the target) and its memory.

Modes (Fig. 2), in priority order for an active UAV: EVADING when a sensed predator is within
2 r_p (zones II-IV); PURSUING when the target is within pursuit_radius or the disc of its
cluster's gathered lattice (swarmd.core.arrival); REUNITING while the active network is split
into more than one cluster; FORAGING otherwise.

The tick is two compiled calls: `network` (the radius graph of the active UAVs and its clusters)
and `guidance_tick` (every law of the tick, on the active UAVs gathered, scattered back to the
fleet). `fleet_guidance` composes them for the live daemon and the tick-by-tick world step;
DBSCAN with min_samples > 1 relabels the network in between (scikit-learn).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from swarmd.core.arrival import arrival
from swarmd.core.clustering import components, dbscan_labels
from swarmd.core.coherence import body_separation, spacing_potential
from swarmd.core.diffusion import atc_velocity, metropolis_weights
from swarmd.core.estimates import (
    NONE,
    PRIOR,
    Estimates,
    Measurements,
    diffuse,
    memory_ticks,
    sense,
    usable,
    velocities,
)
from swarmd.core.evasion import escape_one, escape_point
from swarmd.core.fish import ZONE_I, ZONE_IV, fish_velocity, nearest_threat, zones
from swarmd.core.geometry import BoolArray, FloatArray, IntArray, saturate2
from swarmd.core.jit import njit
from swarmd.core.modes import FleetMode
from swarmd.core.neighbours import NeighbourGraph, nearest_distance, radius_graph
from swarmd.core.params import WorldParams, record_of
from swarmd.core.reunion import reunion_velocity
from swarmd.core.tracking import Tracker, leash_one, track_one

FORAGING, EVADING = int(FleetMode.FORAGING), int(FleetMode.EVADING)
REUNITING, PURSUING = int(FleetMode.REUNITING), int(FleetMode.PURSUING)
INACTIVE = int(FleetMode.INACTIVE)
NO_NOISE = np.zeros((0, 1, 2))  # sensors without noise (swarmd.core.estimates.sense)
NO_BODIES = np.zeros((0, 2))  # nothing in the air but the active UAVs (offline, always)


class FleetObservation(NamedTuple):
    """What the fleet senses at a tick: its own poses, per UAV its measurements of the
    contacts (swarmd.core.estimates: the predators q < P, the target q = P), and the bodies
    in the air that are not in the network (live: vehicles out of it, where their telemetry
    says they are), which enter only the active UAVs' separation (eq. 16's repulsion): never
    the graph, the diffusion, the clusters or the counts."""

    pose: FloatArray  # (N, 3)
    active: BoolArray  # (N,) flying and part of the network
    meas_pos: FloatArray  # (N, P + 1, 2) measured positions, world frame
    meas_seen: BoolArray  # (N, P + 1) measured this tick
    bodies: FloatArray  # (B, 2) world x, y of the bodies out of the network

    @staticmethod
    def exact(
        pose: FloatArray, active: BoolArray, pred_pos: FloatArray, pred_seen: BoolArray,
        target: FloatArray, sensing_range: float,
    ) -> FleetObservation:  # fmt: skip
        """The observation of noiseless sensors: every active UAV measures the `pred_seen`
        predators within sensing_range where they are, and the target."""
        pose = np.ascontiguousarray(pose, dtype=np.float64)
        active = np.ascontiguousarray(active, dtype=bool)
        truth = np.vstack((np.reshape(pred_pos, (-1, 2)), np.reshape(target, (1, 2))))
        visible = np.append(np.asarray(pred_seen, dtype=bool), True)
        m = sense(
            pose, active, np.ascontiguousarray(truth, dtype=np.float64), visible,
            float(sensing_range), 0.0, 0.0, NO_NOISE,
        )  # fmt: skip
        return FleetObservation(pose, active, m.pos, m.seen, NO_BODIES)


class FleetMemory(NamedTuple):
    """What the fleet's guidance carries from tick to tick."""

    tracker: Tracker
    vg: FloatArray  # (N, 2) group velocity estimate v^g, eq. (17)
    v_prev: FloatArray  # (N, 2) last combined velocity, eq. (18)
    mode: IntArray  # (N,) FleetMode
    escaping: BoolArray  # (N,) flying an escape line
    esc_origin: FloatArray  # (N, 2) x(t0) of eq. (19)
    esc_heading: FloatArray  # (N,) th_d of eq. (21)
    esc_step: FloatArray  # (N,) n of eq. (19)
    estimates: Estimates  # each UAV's own picture of the contacts, Section V-B

    @staticmethod
    def initial(pose: FloatArray, n_predators: int, target: FloatArray) -> FleetMemory:
        """A fleet that knows only where the target is (a priori, Section II)."""
        n = pose.shape[0]
        return FleetMemory(
            tracker=Tracker.at(pose),
            vg=np.zeros((n, 2)),
            v_prev=np.zeros((n, 2)),
            mode=np.full(n, FORAGING, dtype=np.int64),
            escaping=np.zeros(n, dtype=bool),
            esc_origin=np.ascontiguousarray(pose[:, :2], dtype=np.float64),
            esc_heading=np.ascontiguousarray(pose[:, 2], dtype=np.float64),
            esc_step=np.zeros(n),
            estimates=Estimates.initial(n, n_predators, np.asarray(target, dtype=np.float64)),
        )


class FleetInfo(NamedTuple):
    """Diagnostics of a tick, per UAV (N,), for metrics and telemetry."""

    cluster: IntArray  # canonical cluster label, -1 for inactive UAVs
    n_clusters: int
    nearest: FloatArray  # distance to the nearest active UAV within comm range, inf if none
    edge_i: IntArray  # (E,) fleet indices of the communication links of the tick
    edge_j: IntArray  # (E,)
    edge_dist: FloatArray  # (E,) their lengths
    pred_vel: FloatArray  # (N, P, 2) each UAV's predator velocity estimates, eq. (22)
    target_vel: FloatArray  # (N, 2) each UAV's target velocity estimate, eq. (23)


class Network(NamedTuple):
    """The tick's network of the active UAVs: who they are, their links, their clusters."""

    idx: IntArray  # (n,) fleet index of each active UAV
    graph: NeighbourGraph  # over the active UAVs, intra-cluster links only
    labels: IntArray  # (n,) canonical cluster of each
    n_clusters: int


def restart(mem: FleetMemory, rows: BoolArray, pose: FloatArray) -> FleetMemory:
    """The memory with `rows` started afresh at `pose`, as FleetMemory.initial would: for a
    UAV that rejoins the network after being away (its old reference, group velocity and
    escape line describe a past it did not fly; its estimates are kept, as old as they are)."""
    fresh = FleetMemory.initial(pose, mem.estimates.age.shape[1] - 1, np.zeros(2))
    m = rows[:, None]
    return mem._replace(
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
    )


def forget_threats(mem: FleetMemory) -> FleetMemory:
    """The memory with every estimate made older than any measurement, as after a pause during
    which the contacts moved unseen: kept until a new measurement comes, but no threat to act
    on and no velocity from them (eqs. 22-23)."""
    est = mem.estimates
    age = np.where(est.age == NONE, NONE, PRIOR)
    return mem._replace(estimates=Estimates(est.pos.copy(), age))


@njit
def network(pose: FloatArray, active: BoolArray, comm_range: float) -> Network:
    """The tick's one neighbour search over the active UAVs, then their clusters as the
    connected components of the communication graph (DBSCAN with min_samples = 1)."""
    idx = np.flatnonzero(active)
    graph = radius_graph(np.ascontiguousarray(pose[idx, :2]), comm_range)
    labels, count = components(graph)
    return Network(idx, graph, labels, count)


def fleet_network(obs: FleetObservation, comm_range: float, min_samples: int) -> Network:
    """`network`, relabelled by scikit-learn's DBSCAN when min_samples > 1 (Section IV), whose
    noise and border points make some links cross clusters: those are dropped, so that each
    cluster runs its own diffusion."""
    net = network(obs.pose, obs.active, comm_range)
    if min_samples <= 1:
        return net
    labels = dbscan_labels(net.graph, min_samples)
    g = net.graph
    graph = g.restrict(labels[g.i] == labels[g.j])
    return Network(net.idx, graph, labels, int(labels.max()) + 1 if labels.size else 0)


@njit
def _combined_velocity(
    va: FloatArray, vb: FloatArray, vg: FloatArray, delta: FloatArray, chasing: BoolArray,
    target_vel: FloatArray, f: Any, mobile: bool,
) -> FloatArray:  # fmt: skip
    """Eq. (18): v = lam (alpha v^a + beta v^b) + (1 - lam) v^g + gamma delta while v^a or v^b
    acts or the UAV is chasing the target (zone I, where the arrival law acts even when it
    asks for no pull; else v^g carries the UAV), saturated at v_max.

    A UAV chasing a mobile target adds its estimate of the target's velocity v^f (n, 2) inside
    the individual term, lam (alpha v^a + beta v^b + v^f) (Section III-C: "UAVs are also aware
    of the speed of the target and therefore adapt their velocities accordingly"): the group's
    laws written in the target's frame, where v^g is the consensus of the velocities relative to
    it, so the arrival law closes on a fleeing target as on a standing one. Added outside, as
    v^f, the consensus fed it back every tick and the fleet settled at v^f / lam, four times the
    target's speed (it overran the target of fig12 and packed to 1.39 m < r/2); added for the
    pursuing UAVs only, the others trailed a fleeing target for good (a random mission, 13 m
    behind)."""
    n = va.shape[0]
    v = np.empty((n, 2))
    for k in range(n):
        acting = (
            chasing[k]
            or np.sqrt(va[k, 0] ** 2 + va[k, 1] ** 2) > 0.0
            or np.sqrt(vb[k, 0] ** 2 + vb[k, 1] ** 2) > 0.0
        )
        on = f.lam if acting else 0.0
        for c in range(2):
            v[k, c] = on * (f.alpha * va[k, c] + f.beta * vb[k, c]) + (1.0 - on) * vg[k, c]
            v[k, c] += f.gamma * delta[k, c]
            if mobile and chasing[k]:
                v[k, c] += on * target_vel[k, c]
        v[k, 0], v[k, 1] = saturate2(v[k, 0], v[k, 1], f.v_max)
    return v


@njit
def guidance_tick(
    obs: FleetObservation, mem: FleetMemory, net: Network, dt: float, prm: Any
) -> tuple[FloatArray, FloatArray, FleetMemory, FleetInfo]:
    """One guidance and control tick on `net`: (u1, u2) per UAV, the new memory, diagnostics.
    `prm` is the world's parameter record (swarmd.core.params.record_of). Inactive UAVs keep
    their memory and get (0, 0)."""
    s, f, ctl, mobile = prm.spacing, prm.fleet, prm.control, prm.target.mobile
    n_all = obs.pose.shape[0]
    idx, graph, labels, n_clusters = net.idx, net.graph, net.labels, net.n_clusters
    n = idx.shape[0]
    pose = obs.pose[idx]
    pos = np.ascontiguousarray(pose[:, :2])
    tr = mem.tracker
    edge_w, self_w = metropolis_weights(graph)

    # Section V-B: each UAV's estimates of the contacts by ATC diffusion (eqs. 2-5), their
    # velocities by differences (eqs. 22-23); the laws below act on these, never on the truth.
    remembered = memory_ticks(prm.estimation.memory, dt)
    est = diffuse(
        graph, edge_w, self_w, idx, mem.estimates, Measurements(obs.meas_pos, obs.meas_seen),
        prm.estimation.mu, remembered,
    )  # fmt: skip
    vel = velocities(mem.estimates, est, idx, dt)
    known = usable(est, idx, remembered)
    n_pred = est.pos.shape[1] - 1
    pred_est = np.empty((n, n_pred, 2))
    target = np.empty((n, 2))
    target_vel = np.empty((n, 2))
    for k in range(n):
        pred_est[k] = est.pos[idx[k], :n_pred]
        target[k, 0], target[k, 1] = est.pos[idx[k], n_pred, 0], est.pos[idx[k], n_pred, 1]
        target_vel[k, 0], target_vel[k, 1] = vel[k, n_pred, 0], vel[k, n_pred, 1]

    # Coherent motion (eq. 16) and diffusion of v^g (eq. 17), per cluster by construction;
    # the bodies out of the network repel as neighbours do within r.
    delta = spacing_potential(graph, s.r, s.social_range, s.cohesion)
    if obs.bodies.shape[0] > 0:
        delta = delta + body_separation(pos, obs.bodies, s.r)
    vg = atc_velocity(graph, edge_w, self_w, mem.vg[idx], mem.v_prev[idx], f.mu)

    # Algorithm 1 by zone, then pursuit of the target: the pull stops inside the disc the
    # gathered lattice of the UAV's cluster needs, and tapers outside it (swarmd.core.arrival).
    threat = nearest_threat(pos, pred_est, known[:, :n_pred], f.sensing_range)
    threat_vel = np.zeros((n, 2))
    for k in range(n):
        if threat.index[k] >= 0:
            threat_vel[k, 0] = vel[k, threat.index[k], 0]
            threat_vel[k, 1] = vel[k, threat.index[k], 1]
    zone = zones(threat, f.r_p)
    va = fish_velocity(pos, target, threat, threat_vel, f.r_p)
    va, pursuing = arrival(pos, target, zone, labels, n_clusters, va, s.r, f)
    if n_clusters > 1:
        vb = reunion_velocity(pos, graph, labels, n_clusters, s.reunion_range)
    else:
        vb = np.zeros((n, 2))
    v = _combined_velocity(va, vb, vg, delta, zone == ZONE_I, target_vel, f, mobile)

    # Section V-A: the straight-line escape replaces eq. (18) inside r_p; then Theorem 1 for all.
    escaping = mem.escaping[idx]
    escape = np.zeros(n, np.bool_)
    esc_origin = mem.esc_origin[idx]
    esc_heading = mem.esc_heading[idx]
    esc_step = np.zeros(n)
    u1, u2 = np.empty(n), np.empty(n)
    new_ref, new_theta = np.empty((n, 2)), np.empty(n)
    for k in range(n):
        x, y, theta = pose[k, 0], pose[k, 1], pose[k, 2]
        escape[k] = f.line_escape and zone[k] == ZONE_IV
        if escape[k]:
            esc_step[k] = mem.esc_step[idx[k]] + 1.0
            if not escaping[k]:  # eq. (19)'s x(t0) and eq. (21)'s heading, once per escape
                esc_origin[k, 0], esc_origin[k, 1] = x, y
                esc_heading[k] = escape_one(
                    threat.offset[k, 0], threat.offset[k, 1], threat_vel[k, 0], threat_vel[k, 1],
                    f.evasion_angle, f.printed_side,
                )  # fmt: skip
                esc_step[k] = 1.0
            rx, ry, v[k, 0], v[k, 1] = escape_point(
                esc_origin[k, 0], esc_origin[k, 1], esc_heading[k], esc_step[k], dt,
                f.evasion_speed,
            )  # fmt: skip
            new_ref[k, 0], new_ref[k, 1] = rx, ry
        else:
            rx, ry = tr.ref[idx[k], 0], tr.ref[idx[k], 1]
            if escaping[k]:  # back from an escape: the reference restarts on the vehicle
                rx, ry = x, y
            rx, ry = leash_one(rx, ry, x, y, ctl.leash)
            new_ref[k, 0], new_ref[k, 1] = rx + dt * v[k, 0], ry + dt * v[k, 1]
        u1[k], u2[k], new_theta[k] = track_one(
            x, y, theta, rx, ry, v[k, 0], v[k, 1], tr.theta_d[idx[k]], tr.primed[idx[k]], dt,
            ctl, f.speed_max, f.yaw_rate_max,
        )  # fmt: skip

    # Modes of Fig. 2, then everything scattered back into fleet-sized arrays.
    U1, U2 = np.zeros(n_all), np.zeros(n_all)
    mode = np.full(n_all, INACTIVE, np.int64)
    cluster = np.full(n_all, -1, np.int64)
    nearest = np.full(n_all, np.inf)
    near = nearest_distance(graph)
    ref, theta_d, primed = tr.ref.copy(), tr.theta_d.copy(), tr.primed.copy()
    vg_all, v_all = mem.vg.copy(), mem.v_prev.copy()
    escaping_all, origin_all = mem.escaping.copy(), mem.esc_origin.copy()
    heading_all, step_all = mem.esc_heading.copy(), mem.esc_step.copy()
    pred_vel_all = np.zeros((n_all, n_pred, 2))
    target_vel_all = np.zeros((n_all, 2))
    for k in range(n):
        a = idx[k]
        if zone[k] != ZONE_I:
            mode[a] = EVADING
        elif pursuing[k]:
            mode[a] = PURSUING
        else:
            mode[a] = REUNITING if n_clusters > 1 else FORAGING
        U1[a], U2[a] = u1[k], u2[k]
        cluster[a], nearest[a] = labels[k], near[k]
        ref[a, 0], ref[a, 1], theta_d[a], primed[a] = (
            new_ref[k, 0],
            new_ref[k, 1],
            new_theta[k],
            True,
        )
        vg_all[a, 0], vg_all[a, 1], v_all[a, 0], v_all[a, 1] = vg[k, 0], vg[k, 1], v[k, 0], v[k, 1]
        escaping_all[a], heading_all[a], step_all[a] = escape[k], esc_heading[k], esc_step[k]
        origin_all[a, 0], origin_all[a, 1] = esc_origin[k, 0], esc_origin[k, 1]
        pred_vel_all[a] = vel[k, :n_pred]
        target_vel_all[a, 0], target_vel_all[a, 1] = target_vel[k, 0], target_vel[k, 1]
    new_mem = FleetMemory(
        Tracker(ref, theta_d, primed), vg_all, v_all, mode, escaping_all, origin_all,
        heading_all, step_all, est,
    )  # fmt: skip
    info = FleetInfo(
        cluster, n_clusters, nearest, idx[graph.i], idx[graph.j], graph.dist, pred_vel_all,
        target_vel_all,
    )  # fmt: skip
    return U1, U2, new_mem, info


def fleet_guidance(
    obs: FleetObservation, mem: FleetMemory, dt: float, params: WorldParams
) -> tuple[FloatArray, FloatArray, FleetMemory, FleetInfo]:
    """One guidance and control tick: (u1, u2) per UAV, the new memory and diagnostics."""
    obs = FleetObservation(
        np.ascontiguousarray(obs.pose, dtype=np.float64),
        np.ascontiguousarray(obs.active, dtype=bool),
        np.ascontiguousarray(obs.meas_pos, dtype=np.float64),
        np.ascontiguousarray(obs.meas_seen, dtype=bool),
        np.ascontiguousarray(np.reshape(obs.bodies, (-1, 2)), dtype=np.float64),
    )
    prm = record_of(params)[0]
    if params.spacing.min_samples <= 1:
        out: tuple[FloatArray, FloatArray, FleetMemory, FleetInfo] = guidance_step(
            obs, mem, dt, prm
        )
        return out
    net = fleet_network(obs, params.spacing.comm_range, params.spacing.min_samples)
    return guidance_tick(obs, mem, net, dt, prm)


@njit
def guidance_step(
    obs: FleetObservation, mem: FleetMemory, dt: float, prm: Any
) -> tuple[FloatArray, FloatArray, FleetMemory, FleetInfo]:
    """`network` then `guidance_tick` in one compiled call: clusters as the communication
    graph's components (DBSCAN min_samples = 1)."""
    net = network(obs.pose, obs.active, prm.spacing.comm_range)
    return guidance_tick(obs, mem, net, dt, prm)


def warm_up() -> None:
    """Compile (or load from the disk cache) every law a live tick may call, on a tiny split
    fleet with a predator near, so that no real tick pays for it (a first compile takes tens
    of seconds)."""
    from swarmd.core.params import (  # noqa: PLC0415  # only the warm-up needs a stand-in
        ControlParams,
        FleetParams,
        PredatorParams,
        SpacingParams,
        TargetParams,
    )

    pose = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.5], [50.0, 0.0, 1.0]])
    obs = FleetObservation.exact(
        pose, np.ones(3, dtype=bool), np.array([[0.5, 0.5]]), np.ones(1, dtype=bool), np.zeros(2),
        10.0,
    )  # fmt: skip
    params = WorldParams(
        spacing=SpacingParams(r=1.0, eps=0.1, social_range=1.1, comm_range=2.0),
        fleet=FleetParams(
            alpha=1.0,
            beta=1.0,
            gamma=1.0,
            lam=0.5,
            mu=0.5,
            v_max=1.0,
            speed_max=1.0,
            yaw_rate_max=1.0,
            r_p=1.0,
            r_down=0.1,
            sensing_range=10.0,
            evasion_angle=0.5,
            evasion_speed=1.0,
            line_escape=True,
            pursuit_radius=1.0,
            arrival_radius=1.0,
        ),
        predators=PredatorParams(
            R_ps=1.0, r_pp=1.0, r_ft=1.0, guard=0.0, gamma3=1.0, gamma4=1.0, gamma5=1.0
        ),
        target=TargetParams(mobile=False, r_tp=1.0, gain=1.0, v_max=1.0, yaw_rate_max=1.0),
        control=ControlParams(
            k1=1.0, A_c=-np.eye(2), eta=0.1, boundary_layer=0.5, cos_min=0.1, leash=1.0
        ),
    )
    fleet_guidance(obs, FleetMemory.initial(pose, 1, np.zeros(2)), 0.1, params)
