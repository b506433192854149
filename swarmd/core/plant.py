"""The nonholonomic unicycle, eqs. (1), (6)-(7), with the bounded disturbance of eq. (38)."""

from __future__ import annotations

import numpy as np

from swarmd.core.geometry import FloatArray, wrap
from swarmd.core.jit import njit

NO_DISTURBANCE = np.zeros((0, 2))


@njit
def move(
    pose: FloatArray, k: int, u1: float, u2: float, dt: float, disturbance: FloatArray, row: int
) -> None:
    """Advance pose row k in place by one Euler step, eqs. (6)-(7), with disturbance row `row`
    (none when `disturbance` is empty or `row` is negative).

    x_{k+1} = x_k + dt [cos th_k, sin th_k] u1 (+ dt Delta, eq. 38), th_{k+1} = th_k + dt u2.
    Without a disturbance the displacement is along the heading: zero lateral velocity, the
    Pfaffian constraint D(q) q' = 0.
    """
    theta = pose[k, 2]
    x = pose[k, 0] + dt * u1 * np.cos(theta)
    y = pose[k, 1] + dt * u1 * np.sin(theta)
    if disturbance.shape[0] > 0 and row >= 0:
        x += dt * disturbance[row, 0]
        y += dt * disturbance[row, 1]
    pose[k, 0], pose[k, 1] = x, y
    pose[k, 2] = wrap(theta + dt * u2)


@njit
def _step_all(
    pose: FloatArray, u1: FloatArray, u2: FloatArray, dt: float, disturbance: FloatArray
) -> FloatArray:
    out = pose.copy()
    for k in range(pose.shape[0]):
        move(out, k, u1[k], u2[k], dt, disturbance, k)
    return out


def unicycle_step(
    pose: FloatArray,
    u1: FloatArray,
    u2: FloatArray,
    dt: float,
    disturbance: FloatArray | None = None,
) -> FloatArray:
    """(n, 3) poses [x, y, th] advanced by `move`, each by its own (u1, u2) and disturbance row."""
    n = pose.shape[0]
    out: FloatArray = _step_all(
        np.ascontiguousarray(pose, dtype=np.float64),
        np.ascontiguousarray(np.broadcast_to(u1, (n,)), dtype=np.float64),
        np.ascontiguousarray(np.broadcast_to(u2, (n,)), dtype=np.float64),
        dt,
        NO_DISTURBANCE if disturbance is None else np.ascontiguousarray(disturbance, np.float64),
    )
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
