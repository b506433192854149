"""The missions a serving swarmd (`swarmd run --serve`) has accepted and not flown yet, in the
order they were uploaded, bounded so that a flood of uploads cannot grow it; which one flies;
and the verdicts (done, aborted) of those flown. Which upload ids were seen before is the MQTT
bridge's business; this is the waiting line and its fate.

With a `QueueStore` the queue survives a restart of swarmd: every change is written whole to a
temporary file that then replaces the state file (os.replace: a reader, or a swarmd killed
mid-write, sees the old state or the new, never half of one). On start the queue is read back:
what waited waits again, and a mission that was flying when swarmd died is `aborted` ("swarmd
restarted"), not flown again: its vehicles were left where the dead swarmd held them, the
mission half done, and flying it from the start over its old outputs would say something it
did not do; the operator uploads it again if it is still wanted. Its statuses are published
again (`statuses`), so the retained `mission/status` never says `queued` or `flying` for a
mission swarmd has forgotten. A state file that cannot be read (corrupt, hostile, too large, of
another version) is an error naming the file and the problem, logged; it is moved aside
(`<name>.bad`, never destroyed) and the queue starts empty."""

from __future__ import annotations

import json
import logging
import os
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from swarmd.errors import ConfigError, MissionError
from swarmd.mission import Mission
from swarmd.mission.load import problems_of
from swarmd.mqtt.payloads import MissionId, MissionState, MissionUpload

log = logging.getLogger(__name__)

QUEUE_LIMIT = 32
VERDICTS_KEPT = 256  # the newest verdicts kept in the state file
STATE_LIMIT = 64 << 20  # bytes: the largest state file read (32 missions of large fleets)
FORMAT = "swarmd queue"
RESTARTED = "swarmd restarted"
Verdict = Literal["done", "aborted"]


@dataclass(frozen=True, slots=True)
class Queued:
    """An accepted upload: its id and its mission."""

    id: str
    mission: Mission


class QueueState(BaseModel):
    """The state file's content."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    format: Literal["swarmd queue"]
    version: Literal[1]
    waiting: tuple[MissionUpload, ...] = Field(max_length=QUEUE_LIMIT)
    flying: MissionId | None = None
    verdicts: dict[MissionId, Verdict] = Field(default_factory=dict, max_length=VERDICTS_KEPT)


@dataclass(frozen=True, slots=True)
class Status:
    """A mission's status to publish again after a restart."""

    id: str
    state: MissionState
    errors: tuple[str, ...] = ()


class QueueStore:
    """The queue's state file, written atomically (temp file + os.replace)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def load(self) -> QueueState | None:
        """The saved state (None: no file yet); ConfigError naming the file and the problem."""
        where = str(self.path)
        try:
            with self.path.open("rb") as f:
                data = f.read(STATE_LIMIT + 1)
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise ConfigError(f"{where}: cannot read the queue: {exc.strerror}") from None
        if len(data) > STATE_LIMIT:
            raise ConfigError(f"{where}: larger than {STATE_LIMIT} bytes: not a queue state")
        try:
            json.loads(data)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{where}: not valid JSON: {exc}") from None
        try:
            return QueueState.model_validate_json(data, strict=True)
        except ValidationError as exc:
            problems = "; ".join(problems_of(exc)[:5])
            raise ConfigError(f"{where}: not a swarmd queue state: {problems}") from None

    def save(self, state: QueueState) -> None:
        """Write `state` whole, then put it in place of the old one."""
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        with tmp.open("w", encoding="utf-8") as f:
            f.write(state.model_dump_json(indent=1))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)

    def set_aside(self) -> Path:
        """Move an unreadable state file out of the way (never deleted): its new path."""
        bad = self.path.with_name(self.path.name + ".bad")
        n = 1
        while bad.exists():
            n += 1
            bad = self.path.with_name(f"{self.path.name}.bad-{n}")
        os.replace(self.path, bad)
        return bad


@dataclass(slots=True)
class MissionQueue:
    """First in, first out, at most `limit` missions waiting; with a `store`, persisted and
    read back (see the module's docstring)."""

    limit: int = QUEUE_LIMIT
    store: QueueStore | None = None
    _waiting: deque[Queued] = field(default_factory=deque, init=False)
    flying: str | None = field(default=None, init=False)  # taken off the line, not ended yet
    verdicts: dict[str, Verdict] = field(default_factory=dict, init=False)
    _restored: list[Status] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        if self.limit < 1:
            raise ValueError(f"limit: must be >= 1, got {self.limit}")
        if self.store is not None:
            self._restore(self.store)

    def _restore(self, store: QueueStore) -> None:
        problem = ""
        try:
            state = store.load()
        except ConfigError as exc:
            problem, state = str(exc), None
        if problem:
            try:
                moved = f"moved to {store.set_aside()}"
            except OSError as err:
                moved = f"could not be moved aside ({err.strerror})"
            log.error("%s; the queue starts empty (the file %s)", problem, moved)
            return
        if state is None:
            return
        for upload in state.waiting[: self.limit]:
            if upload.id not in self.ids():
                self._waiting.append(Queued(upload.id, upload.mission))
        self.verdicts = dict(state.verdicts)
        self._restored.extend(Status(q.id, "queued") for q in self._waiting)
        if state.flying is not None:
            self.verdicts[state.flying] = "aborted"
            self._restored.append(Status(state.flying, "aborted", (RESTARTED,)))
            log.warning("upload %s was flying when swarmd stopped: aborted", state.flying)
        log.info("%s: %d missions queued again", store.path, len(self._waiting))
        self._save()

    def _save(self) -> None:
        if self.store is None:
            return
        kept = dict(list(self.verdicts.items())[-VERDICTS_KEPT:])
        self.verdicts = kept
        state = QueueState(
            format=FORMAT,
            version=1,
            waiting=tuple(MissionUpload(id=q.id, mission=q.mission) for q in self._waiting),
            flying=self.flying,
            verdicts=kept,
        )
        problem = ""
        try:
            self.store.save(state)
        except OSError as exc:  # the service flies on; the next change tries again
            problem = exc.strerror or type(exc).__name__
        if problem:
            log.error("%s: cannot save the queue: %s", self.store.path, problem)

    def statuses(self) -> list[Status]:
        """What to publish again after a restart: those waiting (queued), then the mission that
        was flying (aborted) last: the broker retains the newest status only, and the stale
        one it holds says that mission is flying."""
        return list(self._restored)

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
        self._save()
        return len(self._waiting)

    def pop(self) -> Queued | None:
        """The next mission to fly, taken off the line (None: nothing waits); it is the one
        flying until `ended`."""
        if not self._waiting:
            return None
        nxt = self._waiting.popleft()
        self.flying = nxt.id
        self._save()
        return nxt

    def ended(self, mission_id: str, phase: str) -> None:
        """The mission flying ended `done` or `aborted` (any other id: not the queue's)."""
        if mission_id != self.flying:
            return
        self.flying = None
        self.verdicts.pop(mission_id, None)  # the newest verdict last
        self.verdicts[mission_id] = "done" if phase == "done" else "aborted"
        self._save()

    def ids(self) -> list[str]:
        return [q.id for q in self._waiting]

    def __len__(self) -> int:
        return len(self._waiting)
