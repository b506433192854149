"""Mission time for the live edges: the daemon and the simulated fleet each read one Clock.

A Clock runs `scale` times faster than the wall clock (1 = real time), so a mission can fly
faster than real time when both ends (the vehicles and swarmd) run the same scale.

Under lockstep (`--lockstep` on both ends; the protocol: sim_autopilot.lockstep) time is the
world's: the fleet host's `StepClock` counts its physics steps, and swarmd's `WorldClock` is
the newest world time its vehicles' authenticated telemetry reports (time_boot_ms), so that
swarmd waits exactly as long as the world has moved, however fast the machine runs it. All
three answer `now`, `unix`, `sleep_until` and `sleep`.
"""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import itertools
import math
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np
import numpy.typing as npt

MAX_SCALE = 50.0  # beyond this, a fleet's physics ticks come faster than one loop can serve
# Times within this are one instant: a StepClock's k * dt and a schedule's sum of periods
# differ in the last bits, and a stream or report due "now" must not slip a step for it.
SAME_INSTANT = 1e-6  # s


class Timekeeper(Protocol):
    """What the live parts read time from: a Clock, or under lockstep a StepClock or a
    WorldClock."""

    @property
    def scale(self) -> float: ...
    def now(self) -> float: ...
    def unix(self, t: float) -> float: ...
    async def sleep_until(self, t: float) -> None: ...
    async def sleep(self, seconds: float) -> None: ...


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


class StepClock:
    """The fleet host's clock under lockstep: `steps * dt` simulated seconds, moved on only by
    `advance` (one physics step). `sleep_until` waits for the steps, however long they take."""

    scale = math.inf  # no fixed ratio to the wall clock

    def __init__(self, dt: float) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"The step of a StepClock must be a positive number. Got {dt}.")
        self.dt = dt
        self.steps = 0
        self._unix0 = time.time()
        self._moved = asyncio.Event()

    def now(self) -> float:
        """Simulated seconds since the start: the steps taken times dt (no summed error)."""
        return self.steps * self.dt

    def unix(self, t: float) -> float:
        return self._unix0 + t

    def advance(self) -> float:
        """One step on; the new time."""
        self.steps += 1
        self._moved.set()
        return self.now()

    async def sleep_until(self, t: float) -> None:
        await asyncio.sleep(0)
        while self.now() < t:
            self._moved.clear()
            await self._moved.wait()

    async def sleep(self, seconds: float) -> None:
        await self.sleep_until(self.now() + seconds)


HALF_MS = 0.0005  # s


class WorldClock:
    """swarmd's clock under lockstep: the newest world time heard (`heard`, from the vehicles'
    authenticated telemetry), starting at 0 before any. A report more than `leap` seconds
    ahead of the newest is not believed (counted in `leaps`): one bad or hostile time stamp
    must not make every timeout fire at once. Waiters wake as the heard time passes their
    deadline; `changed` is set at every report (the guidance loop's fleet barrier)."""

    scale = math.inf

    def __init__(self, leap: float = 30.0) -> None:
        self.leap = leap
        self.t = 0.0
        self.leaps = 0
        self._unix0 = time.time()
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []
        self._order = itertools.count()
        self.changed = asyncio.Event()

    def now(self) -> float:
        return self.t

    def unix(self, t: float) -> float:
        return self._unix0 + t

    def heard(self, ms: int) -> None:
        """A vehicle's telemetry stamped `ms` of world time was accepted."""
        self.changed.set()
        t = ms / 1000.0
        if t <= self.t:
            return
        if t - self.t > self.leap and self.t > 0.0:
            self.leaps += 1
            return
        self.t = t
        while self._sleepers and self._sleepers[0][0] <= t:
            _, _, future = heapq.heappop(self._sleepers)
            if not future.done():
                future.set_result(None)

    async def sleep_until(self, t: float) -> None:
        """Return once the world's time heard is within half a millisecond of `t` (after one
        yield to the loop if it is): time_boot_ms counts whole milliseconds, and a deadline
        summed from periods differs from the world's k * dt in the last bits."""
        await asyncio.sleep(0)
        t -= HALF_MS
        if t <= self.t:
            return
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (t, next(self._order), future))
        await future

    async def sleep(self, seconds: float) -> None:
        await self.sleep_until(self.now() + seconds)


async def settle(changed: asyncio.Event, done: Callable[[], bool], timeout: float) -> bool:
    """Wait until `done()`, checked again each time `changed` is set, at most `timeout` wall
    seconds: whether it was done (the lockstep barriers of both ends)."""
    deadline = time.monotonic() + timeout
    while not done():
        left = deadline - time.monotonic()
        if left <= 0.0:
            return False
        changed.clear()
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(changed.wait(), left)
    return True


def whole_ms(seconds: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Durations to the millisecond, time_boot_ms's resolution. A difference of two clock
    times keeps the rounding of their size: under lockstep two flights whose missions started
    at different world times would otherwise compute ages a few 1e-16 s apart, and a flock
    makes metres of that."""
    out: npt.NDArray[np.float64] = np.round(np.asarray(seconds, dtype=np.float64) * 1e3) / 1e3
    return out
