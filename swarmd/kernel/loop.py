"""The offline simulator's whole tick in one numba call: the compiled guidance (gathered on the
active UAVs and scattered back), the compiled world advance and the metric sums, on state held
in flat arrays that the call updates. Same kernels, same order, same numbers as swarmd.kernel's
per-tick `step` (tests/unit/test_kernel_loop.py holds them equal, bit for bit, over a whole
mission); what it saves is the Python between them, most of a small fleet's tick.

Used for fleets the brute-force nearest-other-cluster serves (guidance.BRUTE_FORCE_MAX) with
DBSCAN's min_samples = 1; other missions fly the per-tick step."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from swarmd.core.params import WorldParams
from swarmd.core.world import World
from swarmd.kernel import laws
from swarmd.kernel.graph import NJIT, nearest_distance
from swarmd.kernel.guidance import BRUTE_FORCE_MAX, INACTIVE, _network, _packed, _tick
from swarmd.kernel.metrics import TickSums, tick_sums
from swarmd.kernel.world import _advance


@numba.njit(**NJIT)
def _fleet(
    fleet_pose: Any, active: Any, vg: Any, v_prev: Any, ref: Any, theta_d: Any, primed: Any,
    mode: Any, escaping: Any, esc_origin: Any, esc_heading: Any, esc_step: Any,
    pred_prev: Any, pred_prev_seen: Any, target_prev: Any, target_valid: Any,
    pred_pos: Any, target: Any, dt: float, comm: float, reunion: float, prm: Any, a_c: Any,
) -> tuple[Any, Any, Any, int, Any, Any, Any, Any]:  # fmt: skip
    """guidance.fleet_guidance on the world's observation, its memory updated in place:
    (u1, u2, cluster, n_clusters, nearest, edge i, edge j, edge length)."""
    n = fleet_pose.shape[0]
    p = pred_pos.shape[0]
    pred_seen = np.ones(p, np.bool_)
    pred_vel = np.zeros((p, 2))
    for q in range(p):
        if pred_prev_seen[q]:
            pred_vel[q, 0] = (pred_pos[q, 0] - pred_prev[q, 0]) / dt
            pred_vel[q, 1] = (pred_pos[q, 1] - pred_prev[q, 1]) / dt
    target_vel = np.zeros(2)
    if target_valid[0]:
        target_vel[0] = (target[0] - target_prev[0]) / dt
        target_vel[1] = (target[1] - target_prev[1]) / dt
    idx = np.flatnonzero(active)
    pose = fleet_pose[idx]
    pos = pose[:, :2].copy()
    ei, ej, dist, offset, labels, n_clusters = _network(pos, comm)
    if n_clusters < 2:
        other = np.full(idx.size, -1, np.int64)
    else:
        other, _ = laws.nearest_other_cluster(pos, labels, reunion)
    out = _tick(
        pose, vg[idx], v_prev[idx], ref[idx], theta_d[idx],
        primed[idx], escaping[idx], esc_origin[idx],
        esc_heading[idx], esc_step[idx], pred_vel, pred_pos, pred_seen, target,
        target_vel, ei, ej, dist, offset, n_clusters, other, dt, prm, a_c,
    )  # fmt: skip
    u1s, u2s, vgs, vs, refs, thetas, escape, origins, headings, steps, modes = out
    u1 = np.zeros(n)
    u2 = np.zeros(n)
    cluster = np.full(n, -1, np.int64)
    nearest = np.full(n, np.inf)
    near = nearest_distance(idx.size, ei, ej, dist)
    mode[:] = INACTIVE
    for a in range(idx.size):
        k = idx[a]
        u1[k], u2[k] = u1s[a], u2s[a]
        vg[k], v_prev[k], ref[k], esc_origin[k] = vgs[a], vs[a], refs[a], origins[a]
        theta_d[k], primed[k], escaping[k] = thetas[a], True, escape[a]
        esc_heading[k], esc_step[k], mode[k] = headings[a], steps[a], modes[a]
        cluster[k], nearest[k] = labels[a], near[a]
    pred_prev[:] = pred_pos
    pred_prev_seen[:] = True
    target_prev[:] = target
    target_valid[0] = True
    return u1, u2, cluster, n_clusters, nearest, idx[ei], idx[ej], dist


@dataclass(slots=True)
class FlatWorld:
    """A World as the arrays the fused tick updates."""

    fleet_pose: Any
    active: Any
    vg: Any
    v_prev: Any
    ref: Any
    theta_d: Any
    primed: Any
    mode: Any
    escaping: Any
    esc_origin: Any
    esc_heading: Any
    esc_step: Any
    pred_prev: Any
    pred_prev_seen: Any
    target_prev: Any
    target_valid: Any
    pred_pose: Any
    pred_home: Any
    pred_mode: Any
    pred_prey: Any
    pred_ref: Any
    pred_theta: Any
    pred_primed: Any
    target_pose: Any
    target_mode: int
    target_ref: Any
    target_theta: Any
    target_primed: Any

    @staticmethod
    def of(w: World) -> FlatWorld:
        m, a = w.fleet_memory, w.adversaries

        def c(x: Any) -> Any:
            return np.array(x, copy=True, order="C")

        return FlatWorld(
            c(w.fleet_pose), c(w.fleet_active), c(m.vg), c(m.v_prev), c(m.tracker.ref),
            c(m.tracker.theta_d), c(m.tracker.primed), c(m.mode), c(m.escaping),
            c(m.esc_origin), c(m.esc_heading), c(m.esc_step), c(m.pred_prev),
            c(m.pred_prev_seen), c(m.target_prev), np.array([m.target_prev_valid]),
            c(a.pred_pose), c(a.pred_home), c(a.pred_mode), c(a.pred_prey),
            c(a.pred_tracker.ref), c(a.pred_tracker.theta_d), c(a.pred_tracker.primed),
            c(a.target_pose), a.target_mode, c(a.target_tracker.ref),
            c(a.target_tracker.theta_d), c(a.target_tracker.primed),
        )  # fmt: skip


def supports(params: WorldParams, n: int) -> bool:
    """Whether the fused tick flies this mission (else the per-tick step does)."""
    return params.spacing.min_samples <= 1 and n <= BRUTE_FORCE_MAX


@dataclass(frozen=True, slots=True)
class TickOut:
    """What one fused tick reports: the fleet's decisions and the metric sums."""

    cluster: Any
    n_clusters: int
    sums: TickSums


def fused_step(
    s: FlatWorld, params: WorldParams, dt: float, disturbance: Any, left_zone: Any, r: float,
    eps: float, r_ft: float,
) -> TickOut:  # fmt: skip
    """One tick of the whole model on `s`, in place; the metric sums of the state the tick
    started from (as the simulator's accumulator takes them)."""
    sp, fl, pp, tp, ctl = (
        params.spacing,
        params.fleet,
        params.predators,
        params.target,
        params.control,
    )
    prm, a_c = _packed(sp, fl, ctl, tp.mobile)
    before_pos = s.fleet_pose[:, :2].copy()
    before_pred = s.pred_pose[:, :2].copy()
    before_target = s.target_pose[:2].copy()
    u1, u2, cluster, n_clusters, nearest, ei, ej, ed = _fleet(
        s.fleet_pose, s.active, s.vg, s.v_prev, s.ref, s.theta_d, s.primed, s.mode, s.escaping,
        s.esc_origin, s.esc_heading, s.esc_step, s.pred_prev, s.pred_prev_seen, s.target_prev,
        s.target_valid, before_pred, before_target, dt, sp.comm_range, sp.reunion_range, prm,
        a_c,
    )  # fmt: skip
    out = _advance(
        s.fleet_pose, s.active, u1, u2, disturbance, s.pred_pose, s.pred_home, s.pred_mode,
        s.pred_ref, s.pred_theta, s.pred_primed, s.target_pose, s.target_ref, s.target_theta,
        s.target_primed, dt, pp.R_ps, pp.territory, pp.r_pp, pp.r_ft + pp.guard, pp.gamma3,
        pp.gamma4, pp.gamma5, pp.v_max, pp.yaw_rate_max, tp.mobile, tp.r_tp, tp.gain,
        tp.v_max, tp.yaw_rate_max, ctl.k1, a_c, ctl.eta, ctl.boundary_layer, ctl.cos_min,
        ctl.leash, fl.r_down,
    )  # fmt: skip
    (s.fleet_pose, s.active, _, s.pred_pose, s.pred_mode, s.pred_prey, s.pred_ref,
     s.pred_theta, target_pose, target_ref, target_mode, target_theta) = out  # fmt: skip
    s.pred_primed = np.ones(s.pred_pose.shape[0], dtype=bool)
    if tp.mobile:
        s.target_ref, s.target_theta = target_ref, target_theta
        s.target_primed = np.ones(1, dtype=bool)
    s.target_pose, s.target_mode = target_pose, int(target_mode)
    sums = tick_sums(
        before_pos, s.mode, nearest, ei, ej, ed, before_pred, s.pred_prey, before_target,
        left_zone, r, eps, r_ft,
    )  # fmt: skip
    return TickOut(cluster, n_clusters, sums)
