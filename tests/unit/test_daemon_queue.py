"""The serving daemon's MissionQueue: first in, first out, bounded, one place per id."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmd.daemon.queue import MissionQueue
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
