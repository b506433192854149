"""Geodetic <-> the mission's world frame (x east, y north, metres from the mission's origin),
vectorised with pymap3d, and a world heading <-> a NED yaw. Vehicles report WGS-84 positions;
each real flight controller has its own local (EKF) origin, so swarmd never trusts
LOCAL_POSITION_NED across vehicles. One definition for the simulated vehicles, which write
positions and yaws with it (sim_autopilot.frames), for swarmd, which reads them back with it,
and for the offline run through the wire (swarmd.sim.wire), which does both."""

from __future__ import annotations

import math

import numpy as np
import pymap3d  # type: ignore[import-untyped]

from swarmd.core.geometry import FloatArray, wrap_angle
from swarmd.mission import Mission

E7 = 1e7  # MAVLink's latitudes and longitudes are integers of 1e-7 degree


def to_e7(degrees: float) -> int:
    """A latitude or longitude as MAVLink carries it (GLOBAL_POSITION_INT, ADSB_VEHICLE, ...)."""
    return round(degrees * E7)


def from_e7(value: int) -> float:
    """Degrees of a MAVLink latitude or longitude."""
    return value * 1e-7


class Geodesy:
    """The mission's geodetic origin and the conversions around it."""

    def __init__(self, lat: float, lon: float, alt: float) -> None:
        self.lat, self.lon, self.alt = lat, lon, alt

    @staticmethod
    def of(mission: Mission) -> Geodesy:
        o = mission.origin
        return Geodesy(o.lat, o.lon, o.alt)

    def world(self, lat: FloatArray, lon: FloatArray) -> FloatArray:
        """(n, 2) world x, y of latitudes and longitudes in degrees, on the origin's level:
        the model is planar, and a vehicle's horizontal position must not move with its
        altitude (at 100 m from the origin, 1e-7 m per metre of height: enough for a
        flock's dynamics to tell two flights apart that only took off differently)."""
        level = np.full(np.shape(lat), self.alt)
        n, e, _ = pymap3d.geodetic2ned(lat, lon, level, self.lat, self.lon, self.alt)
        return np.stack((np.atleast_1d(e), np.atleast_1d(n)), axis=1).astype(np.float64)

    def geodetic(self, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Latitudes and longitudes, degrees, of world points on the origin's level."""
        lat, lon, _ = pymap3d.enu2geodetic(x, y, np.zeros_like(x), self.lat, self.lon, self.alt)
        return np.atleast_1d(lat).astype(np.float64), np.atleast_1d(lon).astype(np.float64)


def heading_of_yaw(yaw: FloatArray) -> FloatArray:
    """World heading (ccw from east) of a NED yaw (cw from north), wrapped to (-pi, pi]."""
    return wrap_angle(np.pi / 2.0 - yaw)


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
