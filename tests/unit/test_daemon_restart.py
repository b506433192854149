"""A serving swarmd killed and started again: its queue comes back from the state file (what a
SIGKILL leaves on disk is the state file as it was), what waited flies, the mission that was
flying is aborted ("swarmd restarted") and not flown again, and the statuses are published again
so that the retained `mission/status` says what this swarmd knows. The daemon flies a
ScriptedFleet in memory (tests/fakes.py)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from swarmd.cli.outdir import republishing
from swarmd.daemon.queue import RESTARTED, MissionQueue, QueueStore
from swarmd.mqtt.settings import MqttSettings
from tests.fakes import Harness
from tests.integration.small import small_mission, small_mission_data


def test_a_restarted_swarmd_flies_what_was_queued_and_aborts_what_was_flying(
    tmp_path: Path,
) -> None:
    state, left = tmp_path / "queue.json", tmp_path / "killed.json"

    async def first(h: Harness) -> None:
        d = h.daemon
        h.mqtt.upload("q-1", small_mission_data("one", 120.0))
        h.mqtt.upload("q-2", small_mission_data("two", 2.0))
        h.mqtt.command("start")
        await h.until(lambda: (d.sortie.mission_id, d.sortie.phase) == ("q-1", "flying"), "q-1")
        shutil.copy(state, left)  # swarmd killed now: this is what it leaves on disk

    one = Harness(
        small_mission("first", 120.0), serve=True, queue=MissionQueue(store=QueueStore(state))
    ).fly(first)
    assert one.mqtt.verdicts("q-1")[:2] == ["queued", "flying"]

    restored = MissionQueue(store=QueueStore(left))
    assert restored.ids() == ["q-2"]

    async def second(h: Harness) -> None:
        await h.until(lambda: len(h.done) == 2, "the queued mission flies and ends")

    two = Harness(small_mission("again", 2.0), serve=True, queue=restored).fly(second)
    assert [mission_id for mission_id, _ in two.done] == ["again", "q-2"]
    assert two.done[1][1].metrics["ended"] == "duration"
    assert two.mqtt.verdicts("q-2") == ["flying", "done"]
    assert two.mqtt.verdicts("q-1") == []  # never flown again
    saved: dict[str, Any] = json.loads(left.read_text())
    assert saved["waiting"] == []
    assert saved["flying"] is None
    assert saved["verdicts"] == {"q-1": "aborted", "q-2": "done"}


def test_the_statuses_read_back_are_published_first_the_interrupted_one_retained(
    tmp_path: Path,
) -> None:
    state = tmp_path / "queue.json"
    q = MissionQueue(store=QueueStore(state))
    q.put("q-1", small_mission("one", 10.0))
    q.put("q-2", small_mission("two", 10.0))
    q.pop()  # q-1 flies; swarmd is killed
    restored = MissionQueue(store=QueueStore(state))
    settings = MqttSettings.of("mqtt://127.0.0.1:1", swarm_id="test")
    bridge = republishing(settings, restored)(lambda *_: "queued", lambda _: None)
    retained = json.loads(bridge.retained()["swarmd/test/mission/status"])
    # The broker keeps the newest only: the one that corrects its stale "flying".
    assert retained == {"id": "q-1", "state": "aborted", "errors": [RESTARTED]}
