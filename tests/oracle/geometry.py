"""Small vector helpers shared by the laws: u(v) and v-perp of Section II-A, angle wrapping."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

TINY = 1e-9


def wrap_angle(a: FloatArray | float) -> FloatArray:
    """Wrap angles to (-pi, pi]."""
    out: FloatArray = np.pi - np.mod(np.pi - np.asarray(a, dtype=np.float64), 2.0 * np.pi)
    # mod() can round a tiny negative up to 2 pi, giving exactly -pi: fold it onto +pi.
    return np.where(out <= -np.pi, np.pi, out)


def norm(v: FloatArray) -> FloatArray:
    """Euclidean norm over the last axis."""
    out: FloatArray = np.sqrt(np.einsum("...i,...i->...", v, v))
    return out


def unit(v: FloatArray) -> FloatArray:
    """u(v) = v / ||v|| (Section II-A); the zero vector maps to zero rather than NaN."""
    n = norm(v)
    scale = np.divide(1.0, n, out=np.zeros_like(n), where=n > TINY)
    return v * scale[..., None]


def perp(v: FloatArray) -> FloatArray:
    """v-perp = [-v2, v1] (Section II-A): v rotated by +90 degrees."""
    out = np.empty_like(v)
    out[..., 0] = -v[..., 1]
    out[..., 1] = v[..., 0]
    return out


def cross2(a: FloatArray, b: FloatArray) -> FloatArray:
    """z-component of a x b: positive when b lies counter-clockwise (left) of a."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def saturate(v: FloatArray, v_max: FloatArray | float) -> FloatArray:
    """Scale each row of v down so that ||v|| <= v_max (the v_max of Section V)."""
    n = norm(v)
    scale = np.minimum(1.0, np.divide(v_max, n, out=np.ones_like(n), where=n > TINY))
    return v * scale[..., None]


def heading_vector(theta: FloatArray) -> FloatArray:
    """[cos th, sin th] for each heading."""
    return np.stack((np.cos(theta), np.sin(theta)), axis=-1)
