"""Compiled twins of the per-UAV laws of swarmd.core, row by row: the spacing potential
(eq. 16), adapt-then-combine diffusion (eqs. 3, 17), the nearest threat and fish velocity
(Algorithm 1, eqs. 8-10), the reunion pull (eqs. 13-14), the straight-line escape (eqs. 19-21)
and the tracking controller (Theorem 1, eqs. 33-37). Each mirrors the reference function named
in its docstring; read that one for the reasoning."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from swarmd.kernel.graph import NJIT

TINY = 1e-9
ZONE_I, ZONE_II_III, ZONE_IV = 1, 2, 4  # swarmd.core.fish
FRONT_COS = 0.5  # swarmd.core.reunion._FRONT_COS
TWO_PI = 2.0 * np.pi


@numba.njit(**NJIT)
def wrap(a: float) -> float:
    """swarmd.core.geometry.wrap_angle: to (-pi, pi]."""
    out = np.pi - np.mod(np.pi - a, TWO_PI)
    return np.pi if out <= -np.pi else out


@numba.njit(**NJIT)
def sign1(x: float) -> float:
    """sign(x), with 0 counted as +1 (the reference's `c[c == 0] = 1`)."""
    return -1.0 if x < 0.0 else 1.0


@numba.njit(**NJIT)
def spacing_potential(
    n: int, ei: Any, ej: Any, dist: Any, offset: Any, r: float, social: float, cohesion: float
) -> Any:
    """swarmd.core.coherence.spacing_potential over the edges within `social`."""
    total = np.zeros((n, 2))
    count = np.zeros(n)
    for e in range(ei.shape[0]):
        d = dist[e]
        if d > social:
            continue
        gain = 1.0 - r / max(d, 1e-9) if d > 1e-9 else 0.0
        if gain > 0.0:
            gain *= cohesion
        i, j = ei[e], ej[e]
        total[i, 0] += gain * offset[e, 0]
        total[i, 1] += gain * offset[e, 1]
        total[j, 0] -= gain * offset[e, 0]
        total[j, 1] -= gain * offset[e, 1]
        count[i] += 1.0
        count[j] += 1.0
    for k in range(n):
        c = max(count[k], 1.0)
        total[k, 0] /= c
        total[k, 1] /= c
    return total


@numba.njit(**NJIT)
def atc_group_velocity(n: int, ei: Any, ej: Any, vg_prev: Any, v: Any, mu: float) -> Any:
    """swarmd.core.diffusion.atc_group_velocity with Metropolis weights."""
    deg = np.zeros(n)
    for e in range(ei.shape[0]):
        deg[ei[e]] += 1.0
        deg[ej[e]] += 1.0
    psi = (1.0 - mu) * vg_prev + mu * v
    self_w = np.ones(n)
    out = np.zeros((n, 2))
    for e in range(ei.shape[0]):
        i, j = ei[e], ej[e]
        a = 1.0 / (1.0 + max(deg[i], deg[j]))
        self_w[i] -= a
        self_w[j] -= a
        out[i, 0] += a * psi[j, 0]
        out[i, 1] += a * psi[j, 1]
        out[j, 0] += a * psi[i, 0]
        out[j, 1] += a * psi[i, 1]
    for k in range(n):
        out[k, 0] += self_w[k] * psi[k, 0]
        out[k, 1] += self_w[k] * psi[k, 1]
    return out


@numba.njit(**NJIT)
def nearest_threat(
    pos: Any, pred_pos: Any, pred_seen: Any, sensing_range: float
) -> tuple[Any, Any, Any]:
    """swarmd.core.fish.nearest_threat: (index or -1, offset X - w^p, distance or inf)."""
    n = pos.shape[0]
    idx = np.full(n, -1, np.int64)
    off = np.zeros((n, 2))
    dist = np.full(n, np.inf)
    for k in range(n):
        best, best_d2, bx, by = -1, np.inf, 0.0, 0.0
        for p in range(pred_pos.shape[0]):
            if not pred_seen[p]:
                continue
            dx = pos[k, 0] - pred_pos[p, 0]
            dy = pos[k, 1] - pred_pos[p, 1]
            d2 = dx * dx + dy * dy
            if best < 0 or d2 < best_d2:
                best, best_d2, bx, by = p, d2, dx, dy
        if best >= 0:
            d = np.sqrt(best_d2)
            if d <= sensing_range:
                idx[k], dist[k] = best, d
                off[k, 0], off[k, 1] = bx, by
    return idx, off, dist


@numba.njit(**NJIT)
def zone_of(d: float, r_p: float) -> int:
    """swarmd.core.fish.zones."""
    if d <= r_p:
        return ZONE_IV
    return ZONE_II_III if d <= 2.0 * r_p else ZONE_I


@numba.njit(**NJIT)
def unit_into(out: Any, k: int, x: float, y: float, scale: float) -> None:
    """out[k] = u([x, y]) * scale (swarmd.core.geometry.unit: zero for a tiny vector)."""
    d = np.sqrt(x * x + y * y)
    if d > TINY:
        s = 1.0 / d  # as the reference: v * (1 / ||v||)
        out[k, 0] = x * s * scale
        out[k, 1] = y * s * scale
    else:
        out[k, 0] = 0.0
        out[k, 1] = 0.0


@numba.njit(**NJIT)
def fish_velocity(
    pos: Any, target: Any, zone: Any, t_idx: Any, t_off: Any, t_dist: Any, pred_vel: Any,
    r_p: float,
) -> Any:  # fmt: skip
    """swarmd.core.fish.fish_velocity: v^a by zone, eqs. (8)-(10)."""
    n = pos.shape[0]
    va = np.zeros((n, 2))
    for k in range(n):
        z = zone[k]
        if z == ZONE_II_III:
            sx, sy = pred_vel[t_idx[k], 0], pred_vel[t_idx[k], 1]
            c1 = sign1(np.sign(sx * t_off[k, 1] - sy * t_off[k, 0]))
            unit_into(va, k, -t_off[k, 1], t_off[k, 0], 1.0)
            va[k, 0] *= c1
            va[k, 1] *= c1
        elif z == ZONE_IV:
            unit_into(va, k, t_off[k, 0], t_off[k, 1], r_p - t_dist[k])
        else:
            unit_into(va, k, target[0] - pos[k, 0], target[1] - pos[k, 1], 1.0)
    return va


@numba.njit(**NJIT)
def nearest_other_cluster(pos: Any, labels: Any, reunion_range: float) -> tuple[Any, Any]:
    """swarmd.core.reunion.nearest_other_cluster by brute force (for fleets small enough):
    the nearest UAV of another cluster within the reunion range, -1 and inf if none. Each pair
    is measured once, for both ends; on a tie the lower index wins."""
    n = pos.shape[0]
    best_i = np.full(n, -1, np.int64)
    best_d2 = np.full(n, np.inf)
    for k in range(n):
        xk, yk, lk = pos[k, 0], pos[k, 1], labels[k]
        for m in range(k + 1, n):
            if labels[m] == lk:
                continue
            dx = pos[m, 0] - xk
            dy = pos[m, 1] - yk
            d2 = dx * dx + dy * dy
            if d2 < best_d2[k]:
                best_d2[k] = d2
                best_i[k] = m
            if d2 < best_d2[m]:
                best_d2[m] = d2
                best_i[m] = k
    best_d = np.full(n, np.inf)
    for k in range(n):
        if best_i[k] >= 0:
            d = np.sqrt(best_d2[k])
            if d <= reunion_range:
                best_d[k] = d
            else:
                best_i[k] = -1
    return best_i, best_d


@numba.njit(**NJIT)
def reunion_velocity(pos: Any, ei: Any, ej: Any, dist: Any, offset: Any, other: Any) -> Any:
    """swarmd.core.reunion.reunion_velocity given each UAV's nearest outsider `other`: edge
    UAVs (no cluster-mate in front, Table 1 on eq. 13) pull toward it, eq. (14)."""
    n = pos.shape[0]
    toward = np.zeros((n, 2))
    for k in range(n):
        if other[k] >= 0:
            unit_into(toward, k, pos[other[k], 0] - pos[k, 0], pos[other[k], 1] - pos[k, 1], 1.0)
    blocked = np.zeros(n, np.bool_)
    for e in range(ei.shape[0]):
        i, j = ei[e], ej[e]
        d = max(dist[e], 1e-9)
        if toward[i, 0] * offset[e, 0] + toward[i, 1] * offset[e, 1] > FRONT_COS * d:
            blocked[i] = True
        if -(toward[j, 0] * offset[e, 0] + toward[j, 1] * offset[e, 1]) > FRONT_COS * d:
            blocked[j] = True
    vb = np.zeros((n, 2))
    for k in range(n):
        if other[k] >= 0 and not blocked[k]:
            vb[k, 0], vb[k, 1] = toward[k, 0], toward[k, 1]
    return vb


@numba.njit(**NJIT)
def escape_heading(ox: float, oy: float, vx: float, vy: float, angle: float) -> float:
    """swarmd.core.evasion.escape_heading for one UAV (offset UAV - predator, its velocity)."""
    phi = np.arctan2(oy, ox)
    th_p = np.arctan2(vy, vx) if np.sqrt(vx * vx + vy * vy) > 1e-9 else phi
    side = sign1(np.sign(np.sin(phi - th_p)))
    return float(wrap(th_p + side * angle))


@numba.njit(**NJIT)
def track_one(
    x: float, y: float, theta: float, rx: float, ry: float, vx: float, vy: float,
    theta_prev: float, primed: bool, dt: float, k1: float, a: Any, eta: float, phi: float,
    cos_min: float, speed_max: float, yaw_max: float,
) -> tuple[float, float, float]:  # fmt: skip
    """swarmd.core.tracking.track for one vehicle: (u1, u2, th_d)."""
    ex, ey = x - rx, y - ry
    wx = vx + (ex * a[0, 0] + ey * a[0, 1]) - eta * min(max(ex / phi, -1.0), 1.0)
    wy = vy + (ex * a[1, 0] + ey * a[1, 1]) - eta * min(max(ey / phi, -1.0), 1.0)
    speed = np.sqrt(wx * wx + wy * wy)
    theta_d = np.arctan2(wy, wx) if speed > 1e-6 else theta
    theta_dot = wrap(theta_d - theta_prev) / dt if primed else 0.0
    theta_dot = min(max(theta_dot, -yaw_max), yaw_max)
    err = wrap(theta - theta_d)
    u2 = min(max(-k1 * err + theta_dot, -yaw_max), yaw_max)
    cos_t = np.cos(err)
    u1 = min(max(speed / max(cos_t, cos_min) * cos_t, 0.0), speed_max)
    return u1, u2, theta_d
