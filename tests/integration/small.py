"""The small mission the daemon's integration tests fly: four UAVs on a 4 m grid, 3 m up, and
a target far enough off that only the test's own duration or command ends the flight."""

from __future__ import annotations

from typing import Any

from swarmd.mission import Mission, mission_from_data

FLEET = 4


def small_mission_data(
    name: str, duration: float, count: int = FLEET, dt: float = 0.1
) -> dict[str, Any]:
    return {
        "name": name,
        "duration": duration,
        "dt": dt,
        "fleet": {
            "count": count,
            "altitude": 3.0,
            "layout": {"kind": "grid", "center": [0, 0], "spacing": 4, "heading_deg": 45},
        },
        "target": {"position": [200, 200]},
    }


def small_mission(name: str, duration: float, count: int = FLEET, dt: float = 0.1) -> Mission:
    return mission_from_data(small_mission_data(name, duration, count, dt))
