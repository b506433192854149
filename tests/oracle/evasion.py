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
"""

from __future__ import annotations

import numpy as np

from tests.oracle.geometry import FloatArray, norm, wrap_angle


def approach_angle(pred_vel: FloatArray, uav_minus_pred: FloatArray) -> FloatArray:
    """th_p: the predator's heading from its velocity estimate (eq. 22), else toward the UAV."""
    moving = norm(pred_vel) > 1e-9
    from_vel = np.arctan2(pred_vel[:, 1], pred_vel[:, 0])
    toward = np.arctan2(uav_minus_pred[:, 1], uav_minus_pred[:, 0])
    return np.where(moving, from_vel, toward)


def escape_heading(
    uav_minus_pred: FloatArray,
    pred_vel: FloatArray,
    evasion_angle: float,
    printed: bool = False,
) -> FloatArray:
    """th_d = th_p +/- th_c (eq. 21), the sign from the reconstructed Table 2 above, or, if
    `printed`, from Section V-A's one printed case taken literally: + when th_p >= th_np - 180
    (that angle brought into (-pi, pi], i.e. the predator-to-UAV bearing), else -."""
    th_p = approach_angle(pred_vel, uav_minus_pred)
    phi = np.arctan2(uav_minus_pred[:, 1], uav_minus_pred[:, 0])
    if printed:
        side = np.where(th_p >= phi, 1.0, -1.0)
    else:
        side = np.sign(np.sin(phi - th_p))
        side[side == 0] = 1.0
    return wrap_angle(th_p + side * evasion_angle)


def escape_reference(
    origin: FloatArray, heading: FloatArray, n: FloatArray, dt: float, speed: float
) -> tuple[FloatArray, FloatArray]:
    """The line of eq. (19) at iteration n and its velocity.

    x_d = x_0 + lambda(n) [cos th_d, sin th_d], lambda(n) = dt + (n - 1) dt = n dt in the
    paper, i.e. a reference moving at 1 m/s; here lambda(n) = speed n dt, so the escape is flown
    at the mission's evasion speed.
    """
    direction = np.stack((np.cos(heading), np.sin(heading)), axis=1)
    ref = origin + (speed * dt * n)[:, None] * direction
    return ref, speed * direction
