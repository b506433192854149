"""The serving daemon's MissionQueue: first in, first out, bounded, one place per id; persisted,
it comes back after a restart with its verdicts, and a bad state file is named, kept, skipped."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmd.daemon.queue import RESTARTED, STATE_LIMIT, MissionQueue, QueueStore, Status
from swarmd.errors import MissionError
from swarmd.mission import mission_from_data

TINY = mission_from_data(
    {"name": "tiny", "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 90]]}}}
)


def test_missions_fly_in_upload_order() -> None:
    q = MissionQueue()
    other = TINY.model_copy(update={"name": "other"})
    assert q.put("a", TINY) == 1
    assert q.put("b", other) == 2
    assert q.ids() == ["a", "b"]
    first = q.pop()
    assert first is not None
    assert (first.id, first.mission) == ("a", TINY)
    second = q.pop()
    assert second is not None
    assert (second.id, second.mission.name) == ("b", "other")
    assert q.pop() is None
    assert len(q) == 0


@given(st.lists(st.text("abc", min_size=1, max_size=3), max_size=12), st.integers(1, 6))
def test_the_queue_never_holds_more_than_its_limit_nor_an_id_twice(
    ids: list[str], limit: int
) -> None:
    q = MissionQueue(limit)
    taken: list[str] = []
    for i in ids:
        try:
            q.put(i, TINY)
        except MissionError as exc:
            (line,) = exc.problems
            assert line.startswith(f"upload {i}: ")
            assert i in taken or len(taken) == limit
        else:
            taken.append(i)
    assert q.ids() == taken
    assert len(q) <= limit
    assert len(set(taken)) == len(taken)


def test_a_full_queue_says_so_and_keeps_what_it_holds() -> None:
    q = MissionQueue(2)
    q.put("a", TINY)
    q.put("b", TINY)
    with pytest.raises(MissionError, match="the queue is full"):
        q.put("c", TINY)
    assert q.ids() == ["a", "b"]
    q.pop()
    assert q.put("c", TINY) == 2


def test_an_id_may_come_back_once_it_left_the_queue() -> None:
    """Flown once per id is the bridge's rule (it remembers every id); the queue only
    refuses one that is waiting already."""
    q = MissionQueue()
    q.put("a", TINY)
    with pytest.raises(MissionError, match="already queued"):
        q.put("a", TINY)
    q.pop()
    assert q.put("a", TINY) == 1


def test_the_limit_is_at_least_one() -> None:
    with pytest.raises(ValueError, match="limit"):
        MissionQueue(0)


# Persisted: the queue survives a restart of swarmd -------------------------------------------


def _state(path: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(path.read_text())
    return data


def test_a_persisted_queue_comes_back_in_order_with_its_missions(tmp_path: Path) -> None:
    path = tmp_path / "queue.json"
    q = MissionQueue(store=QueueStore(path))
    q.put("a", TINY)
    q.put("b", TINY.model_copy(update={"name": "other"}))
    assert [u["id"] for u in _state(path)["waiting"]] == ["a", "b"]
    assert [p.name for p in tmp_path.iterdir()] == ["queue.json"]  # no temporary file left
    again = MissionQueue(store=QueueStore(path))  # swarmd restarted
    assert again.ids() == ["a", "b"]
    nxt = again.pop()
    assert nxt is not None
    assert nxt.mission == TINY
    assert again.statuses() == [Status("a", "queued"), Status("b", "queued")]


def test_the_mission_flying_when_swarmd_died_is_aborted_not_flown_again(tmp_path: Path) -> None:
    path = tmp_path / "queue.json"
    q = MissionQueue(store=QueueStore(path))
    q.put("a", TINY)
    q.put("b", TINY)
    q.pop()  # a flies ... and swarmd is killed
    assert _state(path)["flying"] == "a"
    again = MissionQueue(store=QueueStore(path))
    assert again.ids() == ["b"]
    assert again.statuses() == [Status("b", "queued"), Status("a", "aborted", (RESTARTED,))]
    assert again.verdicts == {"a": "aborted"}
    assert _state(path)["flying"] is None  # said once: a third start says nothing of it
    assert MissionQueue(store=QueueStore(path)).statuses() == [Status("b", "queued")]


def test_a_mission_that_ended_keeps_its_verdict_and_is_not_aborted_by_a_restart(
    tmp_path: Path,
) -> None:
    path = tmp_path / "queue.json"
    q = MissionQueue(store=QueueStore(path))
    q.put("a", TINY)
    q.pop()
    q.ended("first-mission", "done")  # not the queue's: changes nothing
    assert q.flying == "a"
    q.ended("a", "done")
    again = MissionQueue(store=QueueStore(path))
    assert again.statuses() == []
    assert again.verdicts == {"a": "done"}
    assert len(again) == 0


@pytest.mark.parametrize(
    ("content", "says"),
    [
        (b"\x00\xff garbage", "not valid JSON"),
        (b'{"format": "swarmd queue", "version": 2, "waiting": []}', "version"),
        (b'{"format": "other", "version": 1, "waiting": []}', "format"),
        (b'{"format": "swarmd queue", "version": 1, "waiting": [], "evil": 1}', "evil"),
        (b'{"format": "swarmd queue", "version": 1, "waiting": [{"id": "../x", "mission": '
         b'{"name": "t", "fleet": {"count": 1}}}]}', "waiting[0].id"),
        (b'{"format": "swarmd queue", "version": 1, "waiting": [{"id": "a", "mission": '
         b'{"name": "t", "fleet": {"count": -3}}}]}', "fleet.count"),
        (b'{"format": "swarmd queue", "version": 1, "waiting": [], "verdicts": {"a": "maybe"}}',
         "verdicts"),
        (b"[" * (STATE_LIMIT + 1), "larger than"),
    ],
)  # fmt: skip
def test_a_corrupt_or_hostile_state_file_is_named_set_aside_and_the_queue_starts_empty(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, content: bytes, says: str
) -> None:
    path = tmp_path / "queue.json"
    path.write_bytes(content)
    with caplog.at_level(logging.ERROR, logger="swarmd.daemon.queue"):
        q = MissionQueue(store=QueueStore(path))
    assert len(q) == 0
    assert q.statuses() == []
    (record,) = [r for r in caplog.records if r.levelno == logging.ERROR]
    assert str(path) in record.getMessage()
    assert says in record.getMessage()
    assert "starts empty" in record.getMessage()
    assert (tmp_path / "queue.json.bad").read_bytes() == content  # kept, never destroyed
    q.put("a", TINY)  # and the service goes on, persisting anew
    assert _state(path)["waiting"][0]["id"] == "a"
