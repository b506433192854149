"""The straight-line escape of Section V-A, eqs. (19)-(21), with Table 2 reconstructed.

Table 2 is missing from the paper. The rule it tabulates per quadrant compares the predator's
approach angle th_p with th_np +/- 180 deg (th_np: the UAV-to-predator angle, so th_np - 180 deg
is the predator-to-UAV angle phi). Written without quadrants: the UAV lies left of the
predator's course when sin(phi - th_p) > 0, and then escapes at th_d = th_p + th_c, otherwise
at th_d = th_p - th_c (eq. 21). Per quadrant of phi - th_p:

    phi - th_p in (0, 90]     ahead-left      th_d = th_p + th_c
    phi - th_p in (90, 180)   behind-left     th_d = th_p + th_c
    phi - th_p in (-180, -90) behind-right    th_d = th_p - th_c
    phi - th_p in [-90, 0)    ahead-right     th_d = th_p - th_c
    phi - th_p in {0, 180}    on the course   th_d = th_p + th_c (a fixed, deterministic side)

For 0 < th_c < 180 deg the escape heading always has a component away from the predator's line
of approach, on the side the UAV is already on: the UAV never crosses the predator's course.
A predator whose velocity is unknown (zero) is taken to approach along the line toward the UAV.

The printed reading (`printed=True`, mission `guidance.evasion_side = "printed"`). Section V-A
prints one case of Table 2: "theta_p >= theta_np - 180 => theta_d = theta_p + theta_c" (eq. 21),
comparing the two angles as atan2 returns them, in (-180, 180]. Taken literally for every
quadrant (theta_np -/+ 180 is phi, brought into (-180, 180]): th_d = th_p + th_c when
th_p >= phi, else th_p - th_c. Where th_p - phi lies in (-180, 180), the common case of a
predator heading roughly at the UAV, this is the opposite side from the rule above: the UAV
turns across the predator's course. Where the raw difference wraps (|th_p - phi| > 180, the
two angles on either side of the +/-180 deg cut), the two readings agree.
"""

from __future__ import annotations

import numpy as np

from swarmd.core.geometry import FloatArray, sign1, wrap
from swarmd.core.jit import njit


@njit
def approach_one(vx: float, vy: float, ox: float, oy: float) -> float:
    """th_p: the predator's heading from its velocity estimate (eq. 22), else toward the UAV
    (offset UAV - predator)."""
    if np.sqrt(vx * vx + vy * vy) > 1e-9:
        return float(np.arctan2(vy, vx))
    return float(np.arctan2(oy, ox))


@njit
def escape_one(
    ox: float, oy: float, vx: float, vy: float, evasion_angle: float, printed: bool
) -> float:
    """th_d = th_p +/- th_c (eq. 21) for one UAV, the sign from the reconstructed Table 2, or
    from the printed case of Section V-A if `printed` (module docstring)."""
    phi = np.arctan2(oy, ox)
    th_p = approach_one(vx, vy, ox, oy)
    printed_side = 1.0 if th_p >= phi else -1.0
    side = printed_side if printed else sign1(np.sign(np.sin(phi - th_p)))
    return float(wrap(th_p + side * evasion_angle))


@njit
def approach_angle(pred_vel: FloatArray, uav_minus_pred: FloatArray) -> FloatArray:
    """`approach_one` per row."""
    out = np.empty(pred_vel.shape[0])
    for k in range(out.shape[0]):
        out[k] = approach_one(
            pred_vel[k, 0], pred_vel[k, 1], uav_minus_pred[k, 0], uav_minus_pred[k, 1]
        )
    return out


@njit
def escape_heading(
    uav_minus_pred: FloatArray, pred_vel: FloatArray, evasion_angle: float, printed: bool = False
) -> FloatArray:
    """`escape_one` per row."""
    out = np.empty(pred_vel.shape[0])
    for k in range(out.shape[0]):
        out[k] = escape_one(
            uav_minus_pred[k, 0], uav_minus_pred[k, 1], pred_vel[k, 0], pred_vel[k, 1],
            evasion_angle, printed,
        )  # fmt: skip
    return out


@njit
def escape_point(
    ox: float, oy: float, heading: float, n: float, dt: float, speed: float
) -> tuple[float, float, float, float]:
    """The line of eq. (19) at iteration n and its velocity: (x, y, vx, vy).

    x_d = x_0 + lambda(n) [cos th_d, sin th_d], lambda(n) = dt + (n - 1) dt = n dt in the
    paper, i.e. a reference moving at 1 m/s; here lambda(n) = speed n dt, so the escape is flown
    at the mission's evasion speed.
    """
    cx, cy = np.cos(heading), np.sin(heading)
    lam_n = speed * dt * n
    return ox + lam_n * cx, oy + lam_n * cy, speed * cx, speed * cy


@njit
def escape_reference(
    origin: FloatArray, heading: FloatArray, n: FloatArray, dt: float, speed: float
) -> tuple[FloatArray, FloatArray]:
    """`escape_point` per row: (references, their velocities)."""
    m = heading.shape[0]
    ref = np.empty((m, 2))
    vel = np.empty((m, 2))
    for k in range(m):
        ref[k, 0], ref[k, 1], vel[k, 0], vel[k, 1] = escape_point(
            origin[k, 0], origin[k, 1], heading[k], n[k], dt, speed
        )
    return ref, vel
