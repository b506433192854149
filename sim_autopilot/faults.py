"""A mission's link faults as a pure schedule: which fleet vehicles' links are silent at a
mission time. The fleet host applies the answer to the vehicles' sockets each physics tick.

Mission time counts from the moment the first vehicle of the fleet enters OFFBOARD; before that
(`None`) no link is silent. A window is half-open, [start, end): silent from its start, talking
again at its end.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from swarmd.mission import Mission


@dataclass(frozen=True, slots=True)
class Silence:
    """Fleet vehicle `vehicle` hears and says nothing from `start` to `end` (mission seconds;
    `end` = inf: never again)."""

    vehicle: int
    start: float
    end: float


def schedule(mission: Mission) -> tuple[Silence, ...]:
    """The mission's link faults, null ends made infinite."""
    return tuple(
        Silence(f.vehicle, f.start_s, math.inf if f.end_s is None else f.end_s)
        for f in mission.faults
    )


def silent(faults: Iterable[Silence], t: float | None) -> frozenset[int]:
    """The fleet indices whose link is silent at mission time `t` (None: not started)."""
    if t is None:
        return frozenset()
    return frozenset(f.vehicle for f in faults if f.start <= t < f.end)
