"""Threats and the target as the fleet senses them: ADSB_VEHICLE reports from every vehicle's
traffic receiver, fused into one picture and brought to the tick's time.

Identification is by ICAO address, as sim_autopilot's perception assigns them: predator p is
0xFA0000 + p, the target 0xFB0000 (a block no real aircraft holds); any other traffic is
counted and left out of the guidance.

Each vehicle's own reports are its measurements (Section V-B): at a tick, vehicle k has
measured contact q if its newest report of q is at most one report period old (the interval
between its last two reports of q, plus the reception jitter JITTER_S; at most `timeout`), at
the report's position moved on by the reported velocity for the report's age. The period
follows the stream: a report that is not followed by the next is not measured again and again,
moved on as if current, for the whole timeout (a stream that stopped kept measuring its
contact where it would have flown straight on: the demo's estimates peaked 5.7 m off), and one
report lost or late leaves no tick without a measurement (with the missions' `memory` 0, a
threat not measured at a tick is not acted on: counted once per report, on the tick after it
arrived, the attack mission lost 14 of 25 UAVs live instead of 1). The guidance runs each
vehicle's estimator on them (swarmd.core.estimates), the same as offline. Beside them, the
newest report of each contact from any vehicle makes the fleet's picture, for the flight log
and the metrics; a predator no vehicle has reported for `timeout` is not seen there. The
target's position is known a priori (Section II): the mission's until reported, then the last
report's.

Under lockstep (`stepped`) no report is late or lost: a tick reads its step once every
vehicle's reports of it are in, and the vehicles report every contact they sense, the target
too, at every step (sim_autopilot.fleet). There a vehicle measures a contact at a tick exactly
when it reported it at that step, as the model's sensors do (swarmd.core.estimates.sense): the
real-time window would keep measuring, for a period and the jitter, a predator the vehicle has
just lost, and the lockstep flight would part from the offline run through the wire
(swarmd.sim.wire) at the first predator leaving a vehicle's range.

ADSB_VEHICLE is accepted unsigned (as PX4 does for traffic), so a report must be plausible
to count: its reported speed at most `speed` (the mission's fastest contact, with slack), and
its position within what a contact at that speed covers since the previous report counted
(the same vehicle's, for its own measurements; any vehicle's, for the fleet's picture), plus
the reception jitter and the report's own error. A target does not jump 70 m between reports:
with the attack mission's fastest predator (2.2 m/s) the bound is 4 m a report at 10 Hz, and
a report 70 m off counts only after some 20 s without any. Implausible reports are counted
(`implausible`) and change nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarmd.clock import whole_ms
from swarmd.core.geometry import BoolArray, FloatArray
from swarmd.geodesy import Geodesy, from_e7

ICAO_PREDATOR = 0xFA0000
ICAO_TARGET = 0xFB0000
VALID_COORDS = 1  # ADSB_FLAGS_VALID_COORDS
VALID_VELOCITY = 8  # ADSB_FLAGS_VALID_VELOCITY
VALID_HEADING = 4  # ADSB_FLAGS_VALID_HEADING
SPEED_SLACK = 1.5  # a contact may be reported this much faster than the mission flies it
JITTER_S = 0.5  # s of reception jitter between reports (bunched datagrams, a late tick)
REPORT_ERROR_M = 2.0  # m a report may be off (the reporter's own position error, rounding)
_M_PER_DEG = 111_320.0  # on the sphere: the gate needs metres, not geodesy


def speed_bound(fastest: float) -> float:
    """The fastest a contact may be reported to move, given the mission's fastest (m/s)."""
    return SPEED_SLACK * fastest


@dataclass(frozen=True, slots=True)
class Picture:
    """What the fleet knows at one instant."""

    pred_pos: FloatArray  # (P, 2) world x, y (NaN for a predator never reported)
    pred_seen: BoolArray  # (P,) reported within the timeout
    pred_heading: FloatArray  # (P,) ccw from east, from the reported track
    target: FloatArray  # (2,)
    target_seen: bool  # reported within the timeout (else the last known or a-priori one)
    meas_pos: FloatArray  # (N, P + 1, 2) each vehicle's measurements, world x, y
    meas_seen: BoolArray  # (N, P + 1) measured within the timeout


class _Reports:
    """The newest report per row (and per vehicle, for a vehicle's own)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.lat = np.zeros(shape)
        self.lon = np.zeros(shape)
        self.vel = np.zeros((*shape, 2))  # east, north m/s
        self.t = np.full(shape, -math.inf)
        self.period = np.zeros(shape)  # s between the newest report and the one before

    def grown(self, vehicles: int) -> _Reports:
        """The same reports with room for `vehicles` rows (the first axis)."""
        out = _Reports((vehicles, *self.t.shape[1:]))
        k = self.t.shape[0]
        for name in ("lat", "lon", "vel", "t", "period"):
            getattr(out, name)[:k] = getattr(self, name)
        return out

    def put(
        self, at: tuple[int, ...], lat: float, lon: float, vel: tuple[float, float], now: float
    ) -> None:
        if now < self.t[at]:
            return  # an older report than the one held
        if np.isfinite(self.t[at]):
            self.period[at] = whole_ms(now - self.t[at])
        self.lat[at], self.lon[at], self.t[at] = lat, lon, now
        self.vel[at] = vel

    def positions(
        self, geodesy: Geodesy, now: float, timeout: float
    ) -> tuple[FloatArray, BoolArray]:
        """Every report brought to `now` (NaN where none), and which are within the timeout."""
        return self.brought(geodesy, now, timeout, np.full(self.t.shape, timeout))

    def current(
        self, geodesy: Geodesy, now: float, timeout: float, stepped: bool = False
    ) -> tuple[FloatArray, BoolArray]:
        """`positions`, and which are at most one report period (plus JITTER_S) old; on a
        stepped clock, which were reported at `now` (see the module's docstring)."""
        if stepped:
            return self.brought(geodesy, now, timeout, np.zeros(self.t.shape))
        window = np.minimum(self.period + JITTER_S, timeout)
        return self.brought(geodesy, now, timeout, window)

    def brought(
        self, geodesy: Geodesy, now: float, timeout: float, window: FloatArray
    ) -> tuple[FloatArray, BoolArray]:
        """Every report brought to `now` (moved on for at most `timeout`), and which are at
        most `window` old."""
        age = whole_ms(now - self.t)
        known = np.isfinite(self.t)
        pos = np.full((*self.t.shape, 2), np.nan)
        if known.any():
            pos[known] = geodesy.world(self.lat[known], self.lon[known])
            ahead = np.clip(age[known], 0.0, timeout)
            pos[known] += self.vel[known] * ahead[:, None]
        return pos, age <= window


class Contacts:
    """The newest report per contact (rows 0..P-1 the predators, row P the target), from any
    vehicle and from each."""

    def __init__(
        self,
        n_predators: int,
        target: FloatArray,
        geodesy: Geodesy,
        timeout: float = 2.0,
        speed: float = math.inf,
        stepped: bool = False,  # lockstep: measured only at the step reported
    ) -> None:
        if not speed >= 0.0:
            raise ValueError(f"The 'speed' of Contacts must be >= 0. Got {speed!r} instead.")
        rows = n_predators + 1
        self.speed = speed  # m/s: the plausibility bound (see the module's docstring)
        self.n_predators = n_predators
        self.geodesy = geodesy
        self.timeout = timeout
        self.stepped = stepped
        self.target_prior = np.asarray(target, dtype=np.float64).copy()
        self.newest = _Reports((rows,))
        self.own = _Reports((0, rows))  # per vehicle, grown as vehicles report
        self.reports = 0
        self.unknown = 0  # traffic that is neither a predator nor the target
        self.invalid = 0  # reports without valid coordinates
        self.implausible = 0  # reports too fast or too far from the previous one counted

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
        heading_cdeg: int,
        speed_cms: int,
        now: float,
        vehicle: int = -1,
    ) -> bool:
        """Fold in one ADSB_VEHICLE, received from fleet vehicle `vehicle` (its measurement;
        -1 for traffic from elsewhere, which counts only in the fleet's picture); False if it
        was left out (unknown or invalid). Its altitude is not read: the model is planar."""
        row = self.row(icao)
        if row is None:
            self.unknown += 1
            return False
        lat, lon = from_e7(lat_e7), from_e7(lon_e7)
        if not flags & VALID_COORDS or not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            self.invalid += 1
            return False
        vel = (0.0, 0.0)
        if flags & VALID_VELOCITY and flags & VALID_HEADING:
            track = math.radians(heading_cdeg * 0.01)  # clockwise from north
            speed = speed_cms * 0.01
            if speed > self.speed:
                self.implausible += 1
                return False
            vel = (speed * math.sin(track), speed * math.cos(track))
        if vehicle >= 0 and vehicle >= self.own.t.shape[0]:
            self.own = self.own.grown(vehicle + 1)
        own = (vehicle, row)
        if not self._plausible(self.own if vehicle >= 0 else self.newest,
                               own if vehicle >= 0 else (row,), lat, lon, now):  # fmt: skip
            self.implausible += 1
            return False
        self.reports += 1
        if self._plausible(self.newest, (row,), lat, lon, now):
            self.newest.put((row,), lat, lon, vel, now)
        if vehicle >= 0:
            self.own.put(own, lat, lon, vel, now)
        return True

    def _plausible(
        self, held: _Reports, at: tuple[int, ...], lat: float, lon: float, now: float
    ) -> bool:
        """Whether a contact reported at (lat, lon) at `now` can be the one `held` last put
        there: no farther than the bound speed covers in between, plus jitter and error."""
        t = float(held.t[at])
        if not math.isfinite(t):
            return True  # the first report: nothing to hold it to
        north = (lat - float(held.lat[at])) * _M_PER_DEG
        east = (lon - float(held.lon[at])) * _M_PER_DEG * math.cos(math.radians(lat))
        reach = self.speed * (abs(now - t) + JITTER_S) + REPORT_ERROR_M
        return math.hypot(north, east) <= reach

    def picture(self, now: float, vehicles: int = 0) -> Picture:
        """Every contact brought to `now` (one vectorised conversion for all of them): the
        fleet's picture, and the measurements of vehicles 0 .. vehicles - 1."""
        pos, seen = self.newest.positions(self.geodesy, now, self.timeout)
        vel = self.newest.vel
        heading = np.arctan2(vel[:, 1], vel[:, 0])
        p = self.n_predators
        target = pos[p] if np.isfinite(self.newest.t[p]) else self.target_prior
        if self.own.t.shape[0] < vehicles:
            self.own = self.own.grown(vehicles)
        meas, measured = self.own.current(self.geodesy, now, self.timeout, self.stepped)
        meas, measured = meas[:vehicles], measured[:vehicles]
        return Picture(
            pos[:p], seen[:p], heading[:p], target.copy(), bool(seen[p]),
            np.nan_to_num(meas), measured,
        )  # fmt: skip
