"""World frame <-> MAVLink frames. World: x east, y north, heading counter-clockwise from east
(swarmd.core); MAVLink: local NED (north = y, east = x, down = -alt), yaw clockwise from north,
and WGS-84 lat/lon/alt through pymap3d from the mission's geodetic origin."""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def geodetic(origin: Origin, x: float, y: float, alt: float) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m AMSL) of a world point."""
    n, e, d = ned(x, y, alt)
    lat, lon, h = pymap3d.ned2geodetic(n, e, d, origin.lat, origin.lon, origin.alt)
    return float(lat), float(lon), float(h)
