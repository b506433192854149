"""The pilot's waits: a thousand vehicles waiting on their telemetry at once (a bring-up) are
checked by one loop, each wait answered when its check holds or its time is up. Each vehicle
polling on its own woke the event loop 50,000 times a second at N = 1,000, starving the
telemetry the waits were waiting for: the mission never started."""

from __future__ import annotations

import asyncio

import pytest

from swarmd.clock import Clock
from swarmd.daemon import flight
from swarmd.daemon.flight import Watch


def test_many_waits_are_answered_each_by_its_check_or_its_timeout(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """On a clock that moves by the polls alone: on the wall clock, a loaded machine took more
    than the 0.1 s allowed to start the thousand waits, and a wait that should have timed out
    saw its check hold first."""
    t = [0.0]
    real = asyncio.sleep

    async def poll(delay: float, *args: object) -> None:
        t[0] += delay
        await real(0)

    monkeypatch.setattr(flight.asyncio, "sleep", poll)

    async def go() -> list[bool]:
        clock = Clock(wall=lambda: t[0])
        watch = Watch(clock)
        start = clock.now()
        ready = [0.05 * (i % 5) for i in range(1000)]  # when each check starts to hold

        def check(i: int) -> bool:
            return clock.now() - start >= ready[i]

        # the last fifth never holds in time: 0.2 s to hold, 0.1 s allowed
        timeouts = [0.1 if i % 5 == 4 else 1.0 for i in range(1000)]
        return await asyncio.gather(
            *(watch.until(lambda i=i: check(i), timeouts[i]) for i in range(1000))
        )

    got = asyncio.run(go())
    assert got == [i % 5 != 4 for i in range(1000)]


def test_a_thousand_waits_cost_one_timer_a_poll_not_one_each(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sleeps = [0]
    real = asyncio.sleep

    async def counted(delay: float, *args: object) -> None:
        sleeps[0] += 1
        await real(delay)

    monkeypatch.setattr(flight.asyncio, "sleep", counted)

    async def go() -> None:
        clock = Clock(1.0)
        watch = Watch(clock)
        end = clock.now() + 0.2
        await asyncio.gather(*(watch.until(lambda: clock.now() >= end, 5.0) for _ in range(1000)))

    asyncio.run(go())
    polls = 0.2 / flight.POLL
    assert sleeps[0] <= 3 * polls  # one loop: ~10 timers; one each: ~10,000


def test_a_cancelled_wait_is_dropped_and_the_others_go_on() -> None:
    async def go() -> bool:
        clock = Clock(1.0)
        watch = Watch(clock)
        doomed = asyncio.create_task(watch.until(lambda: False, 10.0))
        end = clock.now() + 0.1
        kept = asyncio.create_task(watch.until(lambda: clock.now() >= end, 10.0))
        await asyncio.sleep(0.03)
        doomed.cancel()
        return await kept

    assert asyncio.run(go())
