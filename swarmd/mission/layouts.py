"""Initial fleet poses as plain numpy: grids, groups of grids, jitter. Poses are (N, 3) rows of
[x, y, heading] in metres and radians (x east, y north, heading counter-clockwise from east)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swarmd.core.geometry import FloatArray


def grid_positions(count: int, center: Sequence[float], spacing: float) -> FloatArray:
    """(count, 2) points on a near-square grid: ceil(sqrt(count)) columns filled row by row
    (rows stacked northwards), translated so that the points' centroid is ``center``.

    Centring on the centroid (not the bounding box) keeps a partly filled last row's group
    centred on ``center`` too.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    columns = math.ceil(math.sqrt(count))
    index = np.arange(count)
    points = np.stack((index % columns, index // columns), axis=-1).astype(np.float64) * spacing
    centred: FloatArray = points - points.mean(axis=0) + np.asarray(center, dtype=np.float64)
    return centred


def with_heading(positions: FloatArray, heading: float) -> FloatArray:
    """(N, 3) poses: the positions with one heading (radians) for all."""
    headings = np.full((positions.shape[0], 1), heading, dtype=np.float64)
    return np.hstack((positions, headings))


def grid_poses(count: int, center: Sequence[float], spacing: float, heading: float) -> FloatArray:
    """(count, 3) poses of a grid (see ``grid_positions``), all at ``heading`` radians."""
    return with_heading(grid_positions(count, center, spacing), heading)


def cluster_poses(
    clusters: Sequence[tuple[int, Sequence[float], float]], heading: float
) -> FloatArray:
    """(sum of counts, 3) poses: one grid per (count, center, spacing), stacked in order."""
    positions = [grid_positions(count, center, spacing) for count, center, spacing in clusters]
    return with_heading(np.vstack(positions), heading)


def jitter(poses: FloatArray, amount: float, rng: np.random.Generator) -> FloatArray:
    """Poses with a uniform offset in [-amount, amount] added to x and y (headings unchanged).

    Always draws (N, 2) numbers, so the stream consumed does not depend on ``amount``.
    """
    offsets = rng.uniform(-amount, amount, size=(poses.shape[0], 2))
    out = poses.copy()
    out[:, :2] += offsets
    return out


def poses_from_degrees(rows: Sequence[Sequence[float]]) -> FloatArray:
    """(N, 3) poses from [x, y, heading_deg] rows."""
    poses = np.asarray(rows, dtype=np.float64).reshape(-1, 3).copy()
    poses[:, 2] = np.radians(poses[:, 2])
    return poses
