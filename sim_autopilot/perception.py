"""What a fleet vehicle's traffic receiver reports: the threats it senses, as ADSB_VEHICLE.

Each vehicle reports, under its own system id, every predator within the fleet's sensing range
and the target at any range ("its position is known to all", Section II). swarmd sees threats
this way, as it would from a real vehicle's ADS-B receiver, and QGroundControl draws them as
traffic (it keys entries on the ICAO address and expires them after 120 s). Pure builders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim_autopilot.frames import Origin, geodetic
from swarmd import mavlink as mav
from swarmd.geodesy import to_e7, yaw_of

ICAO_PREDATOR = 0xFA0000  # + predator index: addresses in a block no real aircraft holds
ICAO_TARGET = 0xFB0000
EMITTER_UAV = 14  # ADSB_EMITTER_TYPE_UAV
ALTITUDE_GEOMETRIC = 1  # ADSB_ALTITUDE_TYPE_GEOMETRIC
FLAGS = 1 | 2 | 4 | 8 | 16  # VALID_COORDS | ALTITUDE | HEADING | VELOCITY | CALLSIGN


@dataclass(frozen=True, slots=True)
class Contact:
    """A threat in the world frame: x east, y north (m), velocity east/north (m/s), alt (m)."""

    icao: int
    callsign: str
    x: float
    y: float
    vx: float
    vy: float
    alt: float
    geo: tuple[float, float, float] | None = None  # (lat, lon, alt AMSL) once computed


def predator_callsign(index: int) -> str:
    """'PRED1', 'PRED2', ...: a callsign that tells a predator from the target."""
    return f"PRED{index + 1}"


TARGET_CALLSIGN = "TARGET"


def callsign_kind(callsign: str) -> tuple[str, int]:
    """('predator', index) or ('target', 0) from a callsign this module wrote."""
    if callsign.startswith("PRED") and callsign[4:].isdigit():
        return "predator", int(callsign[4:]) - 1
    if callsign == TARGET_CALLSIGN:
        return "target", 0
    raise ValueError(f"unknown threat callsign {callsign!r}")


def sensed(
    own: tuple[float, float], contacts: list[Contact], sensing_range: float
) -> list[Contact]:
    """The contacts this vehicle reports: predators within range, the target always."""
    return [
        c
        for c in contacts
        if c.icao == ICAO_TARGET or math.hypot(c.x - own[0], c.y - own[1]) <= sensing_range
    ]


def adsb_vehicle(origin: Origin, c: Contact) -> mav.Message:
    """ADSB_VEHICLE for one contact: position, heading, speed, callsign, seen this instant."""
    lat, lon, alt = c.geo if c.geo is not None else geodetic(origin, c.x, c.y, c.alt)
    speed = math.hypot(c.vx, c.vy)
    heading = math.atan2(c.vy, c.vx) if speed > 1e-6 else math.pi / 2.0
    cdeg = round(math.degrees(yaw_of(heading)) * 100.0) % 36000
    return mav.build(
        "ADSB_VEHICLE",
        ICAO_address=c.icao,
        lat=to_e7(lat),
        lon=to_e7(lon),
        altitude_type=ALTITUDE_GEOMETRIC,
        altitude=round(alt * 1000.0),
        heading=cdeg,
        hor_velocity=min(round(speed * 100.0), 65535),
        ver_velocity=0,
        callsign=c.callsign,
        emitter_type=EMITTER_UAV,
        tslc=0,
        flags=FLAGS,
        squawk=0,
    )
