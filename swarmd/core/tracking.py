"""Trajectory generation (eqs. 11, 24, 31, 32) and the robust feedback-linearising tracking
controller of Theorems 1-2, eqs. (33)-(37), shared by the fleet, the predators and the target.

Readings of the paper (NOTES.md), each a deliberate choice:
- The robust term -eta sign(X~) belongs in the virtual input v (eq. 47), not in u1 (eq. 33
  subtracts a vector from a scalar); sign() is replaced by sat(X~/phi), a boundary layer of
  width phi, because sign() chatters at a 10 Hz update.
- G(th~) = cos th~ R(th~) (eq. 37), so det G = cos^2 th~ and G^-1 = R(-th~)/cos th~: singular
  at th~ = 90 deg ("nonsingular if" in the text means "unless"). The inverse is guarded by
  clamping cos th~ at cos_min; past the guard u1 tapers to zero (turn first, then fly).
- th_d is the heading of the corrected velocity w = v_d + A_c X~ - eta sat(X~/phi). Eq. (34)
  takes it from v_d alone, but a unicycle whose heading converges to atan2(v_d) flies parallel
  to its reference and can never remove a lateral offset; with th_d from w the position error
  obeys eq. (48) once the heading has converged.
- th_d' is the wrapped finite difference of th_d between ticks (eq. 32's w_d).
- u1 = ||v|| cos th~ (eq. 33) with v = G^-1 w, clipped to [0, speed_max]; u2 (eq. 35) clipped
  to the yaw-rate limit. A reference moving away faster than the vehicle can follow is dragged
  to within `leash` of it, so the error stays bounded when speed is saturated.

`ctl` is the control record (swarmd.core.params: k1, A_c, eta, boundary_layer, cos_min, leash).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray, wrap
from swarmd.core.jit import njit


class Tracker(NamedTuple):
    """Per-agent controller memory: the reference point X_d and the last desired heading."""

    ref: FloatArray  # (n, 2)
    theta_d: FloatArray  # (n,)
    primed: BoolArray  # theta_d holds a previous value (th_d' can be differenced)

    @staticmethod
    def at(pose: FloatArray) -> Tracker:
        """A tracker whose reference sits on the vehicle, heading as it is."""
        n = pose.shape[0]
        return Tracker(
            np.ascontiguousarray(pose[:, :2], dtype=np.float64),
            np.ascontiguousarray(pose[:, 2], dtype=np.float64),
            np.zeros(n, dtype=bool),
        )


@njit
def leash_one(rx: float, ry: float, x: float, y: float, length: float) -> tuple[float, float]:
    """The reference (rx, ry) pulled to within `length` of the vehicle at (x, y)."""
    ex, ey = rx - x, ry - y
    d = np.sqrt(ex * ex + ey * ey)
    s = min(1.0, length / d) if d > length else 1.0
    return x + ex * s, y + ey * s


@njit
def leash(ref: FloatArray, pos: FloatArray, length: float) -> FloatArray:
    """`leash_one` per row."""
    out = np.empty((ref.shape[0], 2))
    for k in range(ref.shape[0]):
        out[k, 0], out[k, 1] = leash_one(ref[k, 0], ref[k, 1], pos[k, 0], pos[k, 1], length)
    return out


@njit
def track_one(
    x: float, y: float, theta: float, rx: float, ry: float, vx: float, vy: float,
    theta_prev: float, primed: bool, dt: float, ctl: Any, speed_max: float, yaw_max: float,
) -> tuple[float, float, float]:  # fmt: skip
    """(u1, u2, th_d) for one vehicle at (x, y, theta) tracking (rx, ry) moving at (vx, vy)."""
    a = ctl.A_c
    ex, ey = x - rx, y - ry  # X~ = X - X_d
    phi = ctl.boundary_layer
    wx = vx + (ex * a[0, 0] + ey * a[0, 1]) - ctl.eta * min(max(ex / phi, -1.0), 1.0)
    wy = vy + (ex * a[1, 0] + ey * a[1, 1]) - ctl.eta * min(max(ey / phi, -1.0), 1.0)
    speed = np.sqrt(wx * wx + wy * wy)
    theta_d = np.arctan2(wy, wx) if speed > 1e-6 else theta
    theta_dot = wrap(theta_d - theta_prev) / dt if primed else 0.0
    theta_dot = min(max(theta_dot, -yaw_max), yaw_max)
    err = wrap(theta - theta_d)  # th~
    u2 = min(max(-ctl.k1 * err + theta_dot, -yaw_max), yaw_max)
    cos_t = np.cos(err)
    u1 = min(max(speed / max(cos_t, ctl.cos_min) * cos_t, 0.0), speed_max)  # ||G^-1 w|| cos th~
    return u1, u2, theta_d


@njit
def track(
    pose: FloatArray,
    ref: FloatArray,
    v_d: FloatArray,
    theta_d_prev: FloatArray,
    primed: BoolArray,
    dt: float,
    ctl: Any,
    speed_max: FloatArray,
    yaw_rate_max: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """`track_one` per row: (u1, u2, th_d) for (n, 3) poses; speed_max is one per row."""
    n = pose.shape[0]
    u1, u2, theta_d = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        u1[k], u2[k], theta_d[k] = track_one(
            pose[k, 0], pose[k, 1], pose[k, 2], ref[k, 0], ref[k, 1], v_d[k, 0], v_d[k, 1],
            theta_d_prev[k], primed[k], dt, ctl, speed_max[k], yaw_rate_max,
        )  # fmt: skip
    return u1, u2, theta_d


@njit
def follow(
    pose: FloatArray,
    tracker: Tracker,
    v_d: FloatArray,
    dt: float,
    ctl: Any,
    speed_max: FloatArray,
    yaw_rate_max: float,
) -> tuple[FloatArray, FloatArray, Tracker]:
    """One controller tick on a reference integrated from the desired velocity v_d: leash the
    reference, track it, then X_d,k+1 = X_d,k + dt v_d (eqs. 11, 24, 31, 32)."""
    n = pose.shape[0]
    u1, u2, theta_d = np.empty(n), np.empty(n), np.empty(n)
    ref = np.empty((n, 2))
    for k in range(n):
        rx, ry = leash_one(tracker.ref[k, 0], tracker.ref[k, 1], pose[k, 0], pose[k, 1], ctl.leash)
        u1[k], u2[k], theta_d[k] = track_one(
            pose[k, 0], pose[k, 1], pose[k, 2], rx, ry, v_d[k, 0], v_d[k, 1],
            tracker.theta_d[k], tracker.primed[k], dt, ctl, speed_max[k], yaw_rate_max,
        )  # fmt: skip
        ref[k, 0], ref[k, 1] = rx + dt * v_d[k, 0], ry + dt * v_d[k, 1]
    return u1, u2, Tracker(ref, theta_d, np.ones(n, np.bool_))
