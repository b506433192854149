"""Mission time for the live edges: the daemon and the simulated fleet each read one Clock.

A Clock runs `scale` times faster than the wall clock (1 = real time), so a mission can fly
faster than real time when both ends (the vehicles and swarmd) run the same scale. A lockstep
clock, advancing only when every participant is done, can later replace it behind `now`,
`sleep_until` and `sleep`.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable

MAX_SCALE = 50.0  # beyond this, a fleet's physics ticks come faster than one loop can serve


class Clock:
    """Simulated seconds since the clock was made, running `scale` times the wall clock."""

    def __init__(self, scale: float = 1.0, *, wall: Callable[[], float] = time.monotonic) -> None:
        if not (math.isfinite(scale) and 0.0 < scale <= MAX_SCALE):
            raise ValueError(f"The 'scale' of a Clock must be in (0, {MAX_SCALE:g}]. Got {scale}.")
        self.scale = scale
        self._wall = wall
        self._wall0 = wall()
        self._unix0 = time.time()

    def now(self) -> float:
        """Simulated seconds since the start."""
        return (self._wall() - self._wall0) * self.scale

    def unix(self, t: float) -> float:
        """The Unix time stamp of simulated time `t`: the start's wall time plus `t`, so a log
        stamped with it replays at mission speed."""
        return self._unix0 + t

    async def sleep_until(self, t: float) -> None:
        """Return once simulated time `t` has come (after one yield to the loop if it has)."""
        await asyncio.sleep(max(0.0, (t - self.now()) / self.scale))

    async def sleep(self, seconds: float) -> None:
        """Sleep `seconds` of simulated time."""
        await self.sleep_until(self.now() + seconds)
