"""The console's hub never waits on a page: a slow page skips to the newest frame, one far
behind is dropped, and a page that joins late is told what it missed."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import numpy as np

from swarmd.daemon.outlet import FleetView, SwarmFrame
from swarmd.mission import load_mission
from swarmd.mqtt.payloads import Event, MissionStatus
from swarmd.web.hub import EVENTS_KEPT, TEXT_QUEUE, Hub

MISSION = load_mission(Path(__file__).resolve().parents[2] / "missions" / "fig12-close.json")


def frame(t: float) -> SwarmFrame:
    n = 2
    return SwarmFrame(
        t, np.zeros((n, 3)), np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
        np.ones(n, dtype=bool), np.zeros(n, dtype=bool), np.zeros((0, 3)), np.zeros(0, dtype=bool),
        np.zeros(2),
    )  # fmt: skip


def texts(page_queue: asyncio.Queue[str]) -> list[dict[str, object]]:
    out = []
    while not page_queue.empty():
        out.append(json.loads(page_queue.get_nowait()))
    return out


def test_a_slow_page_gets_only_the_newest_frame() -> None:
    async def go() -> None:
        hub = Hub()
        page = hub.join()
        for k in range(50):
            hub.frame(frame(0.1 * k))
        assert page.frame is not None
        assert page.frame.t == 0.1 * 49
        assert hub.encoded(page.frame) is hub.encoded(page.frame)  # encoded once

    asyncio.run(go())


def test_a_page_far_behind_is_dropped_not_waited_for() -> None:
    async def go() -> None:
        hub = Hub()
        page = hub.join()
        for k in range(TEXT_QUEUE + 5):
            hub.publish(Event(kind="mode_change", t=float(k), vehicle=0, detail="x"))
        assert page.dropped
        assert len(hub.events) == EVENTS_KEPT

    asyncio.run(go())


def test_a_late_page_is_told_the_fleet_events_and_the_uploads_fates() -> None:
    async def go() -> None:
        hub = Hub()
        hub.fleet(FleetView("fig12-1", MISSION, [(0, 1), (0, 2)]))
        hub.publish(MissionStatus(id="a", state="queued"))
        hub.publish(MissionStatus(id="b", state="rejected", errors=("fleet.count: bad",)))
        hub.set_mission_state("a", "done")
        hub.publish(Event(kind="cluster_split", t=3.0, detail="1 -> 2 clusters"))
        got = texts(hub.join().texts)
        assert [m["type"] for m in got] == ["fleet", "event", "queue", "status"]
        fleet, queue = got[0], got[2]
        assert fleet["r"] == MISSION.spacing.r
        assert fleet["keys"] == [[0, 1], [0, 2]]
        assert fleet["modes"] == ["foraging", "evading", "reuniting", "pursuing", "inactive"]
        assert queue["items"] == [
            {"id": "b", "state": "rejected", "errors": ["fleet.count: bad"]},
            {"id": "a", "state": "done", "errors": []},
        ]

    asyncio.run(go())
