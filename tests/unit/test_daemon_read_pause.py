"""A tick's deadline before the fleet's telemetry (loop.py): in real time no datagram is read
in the last `read_pause` before a tick's deadline until the tick's setpoints are out, so the
tick's timer does not wait behind a turn of datagram callbacks; what arrives meanwhile is held,
in order, and read right after, none lost. Under lockstep nothing pauses: reading the reports
is what moves its clock."""

from __future__ import annotations

import asyncio
import math
import time
from typing import Any

import pytest

from swarmd.daemon.daemon import Daemon
from swarmd.daemon.settings import Settings
from swarmd.daemon.transport import Addr, MemoryTransport, Receive
from tests.fakes import Harness
from tests.integration.small import small_mission


def test_no_datagram_is_read_between_a_ticks_hold_and_its_setpoints(
    daemon_harness: type[Harness],
) -> None:
    h = daemon_harness(small_mission("pause", 120.0))
    events: list[tuple[str, float, Any]] = []  # (kind, time.monotonic(), datagram or when)
    link, transport = h.daemon.link, h.transport
    opened, inject = transport.open, transport.inject
    hold_from, release, setpoints = link.hold_from, link.release, link.send_setpoints

    def now() -> float:
        return time.monotonic()

    async def open_recorded(networks: int, receive: Receive, on_error: Any) -> None:
        def delivered(network: int, datagrams: list[tuple[bytes, Addr]]) -> None:
            events.extend(("in", now(), data) for data, _ in datagrams)
            receive(network, datagrams)

        await opened(networks, delivered, on_error)

    def arrived(network: int, addr: Addr, data: bytes) -> None:
        # Whether the transport kept it, as it decided: its clock is read after this one, so
        # a datagram stamped here just before a hold's start may still be kept.
        held = len(transport._hold.held)
        at = now()
        inject(network, addr, data)
        events.append(("arrive", at, (data, len(transport._hold.held) > held)))

    def held(when: float) -> None:
        events.append(("hold", now(), when))
        hold_from(when)

    def released() -> None:
        events.append(("release", now(), None))
        release()

    def sent(*args: Any) -> None:
        events.append(("out", now(), None))
        setpoints(*args)

    transport.open = open_recorded  # type: ignore[method-assign]
    transport.inject = arrived  # type: ignore[method-assign]
    link.hold_from, link.release = held, released  # type: ignore[method-assign]
    link.send_setpoints = sent  # type: ignore[method-assign]

    async def script(h: Harness) -> None:
        await h.sleep(4.0)

    h.fly(script)
    assert [k for k, _, _ in events].count("hold") >= 30
    when, kept, checked = None, [], 0  # when: the hold's start, None while not held
    arrived_at = -math.inf  # the newest datagram's arrival, just before the transport's look
    for i, (kind, t, what) in enumerate(events):
        if kind == "hold":
            assert when is None, f"event {i}: a hold before the last was released"
            when, kept = what, []
        elif kind == "arrive":
            arrived_at = t
            data, was_kept = what
            if was_kept:
                assert when is not None, f"event {i}: kept with no hold"
                kept.append(data)
            else:
                assert when is None or t < when, f"event {i}: read {t - when:.4f} s into a hold"
        elif kind == "in" and when is not None:
            assert arrived_at < when, f"event {i}: read {arrived_at - when:.4f} s into a hold"
        elif kind == "out" and i > 0:
            assert when is not None, f"event {i}: setpoints out not in a hold"
            assert t >= when, f"event {i}: setpoints out before their hold started"
        elif kind == "release":
            when = None
            # What came in the hold is read first thing after it, in the order it came.
            after = [d for k, _, d in events[i + 1 : i + 1 + len(kept)] if k == "in"]
            assert after == kept
            checked += len(kept)
    assert checked > 20  # the fleet's telemetry did arrive in the holds: they were tested


@pytest.mark.parametrize(
    ("scale", "lockstep", "pause"),
    [(1.0, False, 0.003), (10.0, False, 0.01), (1.0, True, 0.0)],
)
def test_the_hold_is_wall_time_at_most_a_tenth_of_a_period_and_none_under_lockstep(
    scale: float, lockstep: bool, pause: float
) -> None:
    mission = small_mission("pause", 60.0)
    settings = Settings(mission, time_scale=scale, lockstep=lockstep)
    daemon = Daemon(settings, transport=MemoryTransport())
    assert daemon.loop.pause_before(mission.dt) == pytest.approx(pause)


def test_the_memory_transport_holds_what_comes_from_the_holds_start_in_order() -> None:
    got: list[bytes] = []
    transport = MemoryTransport()

    async def open_it() -> None:
        await transport.open(1, lambda net, d: got.extend(x for x, _ in d), lambda: None)

    asyncio.run(open_it())
    transport.hold_from(time.monotonic() + 3600.0)
    transport.inject(0, ("10.0.0.1", 1), b"a")  # before the hold starts
    transport.hold_from(time.monotonic())
    transport.inject(0, ("10.0.0.1", 1), b"b")
    transport.inject(0, ("10.0.0.2", 1), b"c")
    assert got == [b"a"]
    transport.release()
    transport.inject(0, ("10.0.0.1", 1), b"d")
    assert got == [b"a", b"b", b"c", b"d"]
