"""World frame <-> MAVLink frames. World: x east, y north, heading counter-clockwise from east
(swarmd.core); MAVLink: local NED (north = y, east = x, down = -alt), yaw clockwise from north,
and WGS-84 lat/lon/alt from the mission's geodetic origin (swarmd.geodesy, which swarmd reads
them back with)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from swarmd.geodesy import Geodesy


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
    lat, lon = Geodesy(origin.lat, origin.lon, origin.alt).geodetic(x, y)
    return [
        Pose(p.x, p.y, p.heading, p.alt, (float(a), float(o), origin.alt + p.alt))
        for p, a, o in zip(poses, lat, lon, strict=True)
    ]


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
    where a vehicle is must not depend on how high it flies (swarmd.geodesy reads it the
    same way)."""
    lat, lon = Geodesy(origin.lat, origin.lon, origin.alt).geodetic(np.array([x]), np.array([y]))
    return float(lat[0]), float(lon[0]), origin.alt + alt
