"""Vector helpers of Section II-A shared by the laws: u(v), saturation, angle wrapping.

The scalar forms (`wrap`, `unit2`, `saturate2`, `sign1`) are what the compiled laws call; the
array forms run the same scalar code over rows, for the edges and the tests.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from swarmd.core.jit import njit

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

TINY = 1e-9  # below this a vector has no direction: u(v) = 0
TWO_PI = 2.0 * np.pi


@njit
def wrap(a: float) -> float:
    """An angle wrapped to (-pi, pi]."""
    out = np.pi - np.mod(np.pi - a, TWO_PI)
    # mod() can round a tiny negative up to 2 pi, giving exactly -pi: fold it onto +pi.
    return np.pi if out <= -np.pi else out


@njit
def unit2(x: float, y: float) -> tuple[float, float]:
    """u(v) = v / ||v|| (Section II-A); the zero vector maps to zero rather than NaN."""
    d = np.sqrt(x * x + y * y)
    if d > TINY:
        s = 1.0 / d
        return x * s, y * s
    return 0.0, 0.0


@njit
def saturate2(x: float, y: float, v_max: float) -> tuple[float, float]:
    """v scaled down so that ||v|| <= v_max (the v_max of Section V)."""
    d = np.sqrt(x * x + y * y)
    s = min(1.0, v_max / d) if d > TINY else 1.0
    return x * s, y * s


@njit
def sign1(x: float) -> float:
    """sign(x), with 0 counted as +1: a fixed, deterministic side where the paper's sign is 0."""
    return -1.0 if x < 0.0 else 1.0


@njit
def _wrap_all(a: FloatArray) -> FloatArray:
    out = np.empty_like(a)
    for k in range(a.shape[0]):
        out[k] = wrap(a[k])
    return out


@njit
def _unit_rows(v: FloatArray) -> FloatArray:
    out = np.empty_like(v)
    for k in range(v.shape[0]):
        out[k, 0], out[k, 1] = unit2(v[k, 0], v[k, 1])
    return out


@njit
def _saturate_rows(v: FloatArray, v_max: FloatArray) -> FloatArray:
    out = np.empty_like(v)
    for k in range(v.shape[0]):
        out[k, 0], out[k, 1] = saturate2(v[k, 0], v[k, 1], v_max[k])
    return out


def wrap_angle(a: FloatArray | float) -> FloatArray:
    """Angles (any shape) wrapped to (-pi, pi]."""
    arr = np.asarray(a, dtype=np.float64)
    out: FloatArray = _wrap_all(arr.reshape(-1)).reshape(arr.shape)
    return out


def unit(v: FloatArray) -> FloatArray:
    """u(v) of each row of an (n, 2) array."""
    out: FloatArray = _unit_rows(np.ascontiguousarray(v, dtype=np.float64))
    return out


def saturate(v: FloatArray, v_max: FloatArray | float) -> FloatArray:
    """Each row of an (n, 2) array scaled down to at most v_max (a scalar or one per row)."""
    v = np.ascontiguousarray(v, dtype=np.float64)
    limit = np.broadcast_to(np.asarray(v_max, dtype=np.float64), v.shape[:1])
    out: FloatArray = _saturate_rows(v, np.ascontiguousarray(limit))
    return out


def norm(v: FloatArray) -> FloatArray:
    """Euclidean norm over the last axis."""
    out: FloatArray = np.sqrt(np.einsum("...i,...i->...", v, v))
    return out
