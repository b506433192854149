"""Mission time for the live edges: the daemon's loop and its timeouts read one Clock.

A Clock runs `scale` times faster than the wall clock (1 = real time), so a mission can fly
faster than real time when both ends (the vehicles and swarmd) agree on the scale. A lockstep
clock, stepping only when every participant is done, can later replace it behind the same three
methods.
"""

from __future__ import annotations

import asyncio
import time


class Clock:
    """Simulated seconds since the clock was made, `scale` per wall second."""

    def __init__(self, scale: float = 1.0) -> None:
        if not 0.0 < scale <= 50.0:
            raise ValueError(f"time scale must be in (0, 50], got {scale:g}")
        self.scale = scale
        self._wall0 = time.monotonic()
        self._unix0 = time.time()

    def now(self) -> float:
        """Simulated seconds since the start."""
        return (time.monotonic() - self._wall0) * self.scale

    def wall(self, seconds: float) -> float:
        """The wall-clock length of `seconds` of simulated time."""
        return seconds / self.scale

    def unix(self, t: float) -> float:
        """The Unix time stamp of simulated time `t`: the start's wall time plus `t`, so a log
        stamped with it replays at mission speed."""
        return self._unix0 + t

    async def sleep_until(self, t: float) -> None:
        """Return once simulated time `t` has come (at once if it has)."""
        delay = (t - self.now()) / self.scale
        await asyncio.sleep(max(0.0, delay))

    async def sleep(self, seconds: float) -> None:
        """Sleep `seconds` of simulated time."""
        await asyncio.sleep(max(0.0, seconds / self.scale))
