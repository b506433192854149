"""The missions a serving swarmd (`swarmd run --serve`) has accepted and not flown yet, in the
order they were uploaded. Which upload ids were seen before (flown once) is the MQTT bridge's
business; this is only the waiting line, bounded so that a flood of uploads cannot grow it."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from swarmd.errors import MissionError
from swarmd.mission import Mission

QUEUE_LIMIT = 32


@dataclass(frozen=True, slots=True)
class Queued:
    """An accepted upload: its id and its mission."""

    id: str
    mission: Mission


class MissionQueue:
    """First in, first out, at most `limit` missions waiting."""

    def __init__(self, limit: int = QUEUE_LIMIT) -> None:
        if limit < 1:
            raise ValueError(f"limit: must be >= 1, got {limit}")
        self.limit = limit
        self._waiting: deque[Queued] = deque()

    def put(self, mission_id: str, mission: Mission) -> int:
        """Queue a mission; its place in the line (1: flown next). A full queue or an id
        already waiting is refused with a MissionError that says so."""
        if mission_id in self.ids():
            raise MissionError([f"upload {mission_id}: already queued"])
        if len(self._waiting) >= self.limit:
            full = (
                f"upload {mission_id}: the queue is full ({self.limit} missions wait); "
                "upload it again once one has flown"
            )
            raise MissionError([full])
        self._waiting.append(Queued(mission_id, mission))
        return len(self._waiting)

    def pop(self) -> Queued | None:
        """The next mission to fly, taken off the line (None: nothing waits)."""
        return self._waiting.popleft() if self._waiting else None

    def ids(self) -> list[str]:
        return [q.id for q in self._waiting]

    def __len__(self) -> int:
        return len(self._waiting)
