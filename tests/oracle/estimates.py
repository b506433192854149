"""Velocity estimates of the predators and the target by finite differences, eqs. (22)-(23)."""

from __future__ import annotations

import numpy as np

from tests.oracle.geometry import BoolArray, FloatArray


def finite_difference(
    now: FloatArray, before: FloatArray, valid: BoolArray, dt: float
) -> FloatArray:
    """v = (w_k - w_{k-1}) / dt where both samples exist (`valid`), zero elsewhere."""
    return np.where(valid[..., None], (now - before) / dt, 0.0)
