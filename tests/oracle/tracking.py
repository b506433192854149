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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmd.core.params import ControlParams
from tests.oracle.geometry import BoolArray, FloatArray, norm, wrap_angle


@dataclass(frozen=True, slots=True, eq=False)
class Tracker:
    """Per-agent controller memory: the reference point X_d and the last desired heading."""

    ref: FloatArray  # (n, 2)
    theta_d: FloatArray  # (n,)
    primed: BoolArray  # theta_d holds a previous value (th_d' can be differenced)

    @staticmethod
    def at(pose: FloatArray) -> Tracker:
        """A tracker whose reference sits on the vehicle, heading as it is."""
        n = pose.shape[0]
        return Tracker(pose[:, :2].copy(), pose[:, 2].copy(), np.zeros(n, dtype=bool))


def leash(ref: FloatArray, pos: FloatArray, length: float) -> FloatArray:
    """Pull each reference to within `length` of its vehicle."""
    err = ref - pos
    d = norm(err)
    scale = np.minimum(1.0, np.divide(length, d, out=np.ones_like(d), where=d > length))
    return pos + err * scale[:, None]


def track(
    pose: FloatArray,
    ref: FloatArray,
    v_d: FloatArray,
    theta_d_prev: FloatArray,
    primed: BoolArray,
    dt: float,
    ctl: ControlParams,
    speed_max: FloatArray | float,
    yaw_rate_max: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(u1, u2, th_d) for (n, 3) poses tracking reference points `ref` moving at `v_d`."""
    pos = pose[:, :2]
    theta = pose[:, 2]
    err = pos - ref  # X~ = X - X_d
    # A_c X~ written out: a (n, 2) @ (2, 2) product may go through BLAS, whose kernels (and so
    # the last bits of the result) depend on the processor; this keeps runs bit-identical.
    a = ctl.A_c
    feedback = err[:, :1] * a[:, 0] + err[:, 1:] * a[:, 1]
    w = v_d + feedback - ctl.eta * np.clip(err / ctl.boundary_layer, -1.0, 1.0)
    speed = norm(w)
    theta_d = np.where(speed > 1e-6, np.arctan2(w[:, 1], w[:, 0]), theta)
    theta_dot = np.where(primed, wrap_angle(theta_d - theta_d_prev) / dt, 0.0)
    theta_dot = np.clip(theta_dot, -yaw_rate_max, yaw_rate_max)
    err_theta = wrap_angle(theta - theta_d)  # th~
    u2 = np.clip(-ctl.k1 * err_theta + theta_dot, -yaw_rate_max, yaw_rate_max)
    cos_t = np.cos(err_theta)
    v_norm = speed / np.maximum(cos_t, ctl.cos_min)  # ||G(th~)^-1 w||, guarded
    u1 = np.clip(v_norm * cos_t, 0.0, speed_max)
    return u1, u2, theta_d


def advance_reference(ref: FloatArray, v_d: FloatArray, dt: float) -> FloatArray:
    """X_d,k+1 = X_d,k + dt v_d (eqs. 11, 24, 31, 32)."""
    return ref + dt * v_d


def follow(
    pose: FloatArray,
    tracker: Tracker,
    v_d: FloatArray,
    dt: float,
    ctl: ControlParams,
    speed_max: FloatArray | float,
    yaw_rate_max: float,
) -> tuple[FloatArray, FloatArray, Tracker]:
    """Track a reference integrated from the desired velocity v_d: one controller tick."""
    ref = leash(tracker.ref, pose[:, :2], ctl.leash)
    u1, u2, theta_d = track(
        pose, ref, v_d, tracker.theta_d, tracker.primed, dt, ctl, speed_max, yaw_rate_max
    )
    n = pose.shape[0]
    return u1, u2, Tracker(advance_reference(ref, v_d, dt), theta_d, np.ones(n, dtype=bool))
