"""Threats and the target as the fleet senses them: ADSB_VEHICLE reports from every vehicle's
traffic receiver, fused into one picture and brought to the tick's time.

Identification is by ICAO address, as sim_autopilot's perception assigns them: predator p is
0xFA0000 + p, the target 0xFB0000 (a block no real aircraft holds); any other traffic is
counted and left out of the guidance. Fusion keeps, per contact, the newest report from any
vehicle. At a tick each contact's position is its report moved on by the reported velocity for
the report's age (at most `timeout`); the guidance then estimates velocities from successive
positions, eqs. (22)-(23), unchanged. A predator no vehicle has reported for `timeout` is not
seen. The target's position is known a priori (Section II): the mission's until reported, then
the last report's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray
from swarmd.daemon.geo import Geodesy

ICAO_PREDATOR = 0xFA0000
ICAO_TARGET = 0xFB0000
VALID_COORDS = 1  # ADSB_FLAGS_VALID_COORDS
VALID_VELOCITY = 8  # ADSB_FLAGS_VALID_VELOCITY
VALID_HEADING = 4  # ADSB_FLAGS_VALID_HEADING


@dataclass(frozen=True, slots=True)
class Picture:
    """What the fleet knows at one instant."""

    pred_pos: FloatArray  # (P, 2) world x, y (NaN for a predator never reported)
    pred_seen: BoolArray  # (P,) reported within the timeout
    pred_heading: FloatArray  # (P,) ccw from east, from the reported track
    target: FloatArray  # (2,)
    target_seen: bool  # reported within the timeout (else the last known or a-priori one)


class Contacts:
    """The newest report per contact: rows 0..P-1 the predators, row P the target."""

    def __init__(
        self, n_predators: int, target: FloatArray, geodesy: Geodesy, timeout: float = 2.0
    ) -> None:
        rows = n_predators + 1
        self.n_predators = n_predators
        self.geodesy = geodesy
        self.timeout = timeout
        self.target_prior = np.asarray(target, dtype=np.float64).copy()
        self.lat = np.zeros(rows)
        self.lon = np.zeros(rows)
        self.amsl = np.zeros(rows)
        self.vel = np.zeros((rows, 2))  # east, north m/s
        self.t = np.full(rows, -math.inf)
        self.reports = 0
        self.unknown = 0  # traffic that is neither a predator nor the target
        self.invalid = 0  # reports without valid coordinates

    def row(self, icao: int) -> int | None:
        """The row of an ICAO address, or None for traffic that is not part of the mission."""
        if icao == ICAO_TARGET:
            return self.n_predators
        p = icao - ICAO_PREDATOR
        return p if 0 <= p < self.n_predators else None

    def report(
        self,
        icao: int,
        flags: int,
        lat_e7: int,
        lon_e7: int,
        alt_mm: int,
        heading_cdeg: int,
        speed_cms: int,
        now: float,
    ) -> bool:
        """Fold in one ADSB_VEHICLE; False if it was left out (unknown or invalid)."""
        row = self.row(icao)
        if row is None:
            self.unknown += 1
            return False
        lat, lon = lat_e7 * 1e-7, lon_e7 * 1e-7
        if not flags & VALID_COORDS or not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            self.invalid += 1
            return False
        self.reports += 1
        if now < self.t[row]:
            return True  # an older report than the one held
        self.lat[row], self.lon[row], self.amsl[row] = lat, lon, alt_mm * 1e-3
        if flags & VALID_VELOCITY and flags & VALID_HEADING:
            track = math.radians(heading_cdeg * 0.01)  # clockwise from north
            speed = speed_cms * 0.01
            self.vel[row] = speed * math.sin(track), speed * math.cos(track)
        else:
            self.vel[row] = 0.0
        self.t[row] = now
        return True

    def picture(self, now: float) -> Picture:
        """Every contact brought to `now` (one vectorised conversion for all of them)."""
        age = now - self.t
        seen = age <= self.timeout
        known = np.isfinite(self.t)
        pos = np.full((self.n_predators + 1, 2), np.nan)
        if known.any():
            pos[known] = self.geodesy.world(self.lat[known], self.lon[known], self.amsl[known])
            ahead = np.clip(age[known], 0.0, self.timeout)
            pos[known] += self.vel[known] * ahead[:, None]
        heading = np.arctan2(self.vel[:, 1], self.vel[:, 0])
        p = self.n_predators
        target = pos[p] if known[p] else self.target_prior
        return Picture(pos[:p], seen[:p], heading[:p], target.copy(), bool(seen[p]))
