"""Velocity estimates of the predators and the target by finite differences, eqs. (22)-(23)."""

from __future__ import annotations

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray
from swarmd.core.jit import njit


@njit
def finite_difference(
    now: FloatArray, before: FloatArray, valid: BoolArray, dt: float
) -> FloatArray:
    """v = (w_k - w_{k-1}) / dt for each (P, 2) row where both samples exist (`valid`), zero
    elsewhere."""
    out = np.zeros(now.shape)
    for p in range(now.shape[0]):
        if valid[p]:
            out[p, 0] = (now[p, 0] - before[p, 0]) / dt
            out[p, 1] = (now[p, 1] - before[p, 1]) / dt
    return out
