"""The nonholonomic unicycle, eqs. (1), (6)-(7), with the bounded disturbance of eq. (38)."""

from __future__ import annotations

import numpy as np

from tests.oracle.geometry import FloatArray, wrap_angle


def unicycle_step(
    pose: FloatArray,
    u1: FloatArray,
    u2: FloatArray,
    dt: float,
    disturbance: FloatArray | None = None,
) -> FloatArray:
    """Advance (n, 3) poses [x, y, th] by one Euler step, eqs. (6)-(7).

    x_{k+1} = x_k + dt [cos th_k, sin th_k] u1 (+ dt Delta, eq. 38), th_{k+1} = th_k + dt u2.
    Without a disturbance the displacement is along the heading: zero lateral velocity, the
    Pfaffian constraint D(q) q' = 0.
    """
    theta = pose[:, 2]
    out = np.empty_like(pose)
    out[:, 0] = pose[:, 0] + dt * u1 * np.cos(theta)
    out[:, 1] = pose[:, 1] + dt * u1 * np.sin(theta)
    if disturbance is not None:
        out[:, :2] += dt * disturbance
    out[:, 2] = wrap_angle(theta + dt * u2)
    return out


def disc_disturbance(rng: np.random.Generator, n: int, bound: float) -> FloatArray:
    """n draws of Delta uniform in the disc ||Delta|| <= bound (eq. 38)."""
    one: FloatArray = disc_disturbances(rng, 1, n, bound)[0]
    return one


def disc_disturbances(rng: np.random.Generator, ticks: int, n: int, bound: float) -> FloatArray:
    """(ticks, n, 2): `ticks` successive calls of disc_disturbance in one draw, the same numbers
    (the generator fills the (ticks, 2, n) block in the order the calls would draw it)."""
    if bound <= 0.0 or n == 0:
        return np.zeros((ticks, n, 2))
    u = rng.random((ticks, 2, n))
    radius = bound * np.sqrt(u[:, 0])
    angle = u[:, 1] * (2.0 * np.pi)
    return np.stack((radius * np.cos(angle), radius * np.sin(angle)), axis=2)
