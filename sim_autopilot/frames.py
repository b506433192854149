"""World frame <-> MAVLink frames. World: x east, y north, heading counter-clockwise from east
(swarmd.core); MAVLink: local NED (north = y, east = x, down = -alt), yaw clockwise from north,
and WGS-84 lat/lon/alt through pymap3d from the mission's geodetic origin."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pymap3d  # type: ignore[import-untyped]


@dataclass(frozen=True, slots=True)
class Origin:
    """The geodetic point at world (0, 0, 0): degrees, degrees, metres AMSL."""

    lat: float
    lon: float
    alt: float


@dataclass(frozen=True, slots=True)
class Pose:
    """A vehicle in the world frame: metres east, metres north, heading (rad, ccw from east),
    metres above the origin's altitude."""

    x: float
    y: float
    heading: float
    alt: float
    geo: tuple[float, float, float] | None = None  # (lat, lon, alt AMSL) if already computed


def with_geodetic(origin: Origin, poses: list[Pose]) -> list[Pose]:
    """The poses with their geodetic coordinates, converted in one vectorised pymap3d call
    (one call per pose costs ~100x more: ecef2geodetic iterates per call)."""
    if not poses:
        return []
    x = np.array([p.x for p in poses])
    y = np.array([p.y for p in poses])
    lat, lon, _ = pymap3d.ned2geodetic(y, x, np.zeros_like(x), origin.lat, origin.lon, origin.alt)
    return [
        Pose(p.x, p.y, p.heading, p.alt, (float(a), float(o), origin.alt + p.alt))
        for p, a, o in zip(poses, np.atleast_1d(lat), np.atleast_1d(lon), strict=True)
    ]


def wrap(a: float) -> float:
    """An angle wrapped to (-pi, pi]."""
    out = math.pi - math.fmod(math.pi - a, 2.0 * math.pi)
    if out > math.pi:
        out -= 2.0 * math.pi
    elif out <= -math.pi:
        out += 2.0 * math.pi
    return out


def yaw_of(heading: float) -> float:
    """NED yaw (clockwise from north) of a world heading (counter-clockwise from east)."""
    return wrap(math.pi / 2.0 - heading)


def heading_of(yaw: float) -> float:
    """World heading of a NED yaw; the inverse of yaw_of."""
    return wrap(math.pi / 2.0 - yaw)


def ned(x: float, y: float, alt: float) -> tuple[float, float, float]:
    """Local NED of a world point."""
    return y, x, -alt


def geodetic_of(origin: Origin, pose: Pose) -> tuple[float, float, float]:
    """(lat, lon, alt AMSL) of a pose, reusing what with_geodetic computed."""
    return pose.geo if pose.geo is not None else geodetic(origin, pose.x, pose.y, pose.alt)


@functools.lru_cache(maxsize=4096)  # homes and other fixed points are converted once
def geodetic(origin: Origin, x: float, y: float, alt: float) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m AMSL) of a world point: its latitude and longitude those of
    (x, y) on the origin's level, its altitude `alt` above that level. The model is planar:
    where a vehicle is must not depend on how high it flies (swarmd.daemon.geo reads it the
    same way)."""
    lat, lon, _ = pymap3d.ned2geodetic(y, x, 0.0, origin.lat, origin.lon, origin.alt)
    return float(lat), float(lon), origin.alt + alt
