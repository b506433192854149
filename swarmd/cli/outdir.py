"""Where a live run's records go, none ever overwritten: the run's folder (`--out DIR`, or
DIR/run-2, run-3, ... when DIR holds an earlier run's files), each mission's tick journal
(swarmd.daemon.ticklog) in it or, serving, in a fresh <mission id>/ of it, and the served
queue's state file (DIR/queue.json or --state FILE) with the statuses it brings back."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from swarmd.daemon.daemon import MqttFactory
from swarmd.daemon.queue import MissionQueue, QueueStore
from swarmd.daemon.ticklog import NAME as TICKS
from swarmd.daemon.ticklog import TickWriter
from swarmd.errors import ConfigError
from swarmd.mission import Mission
from swarmd.mqtt.bridge import MqttBridge, OnCommand, OnUpload
from swarmd.mqtt.payloads import MissionStatus
from swarmd.mqtt.settings import MqttSettings

RUN_FILES = ("flight.tlog", TICKS, "metrics.json", "trajectory.npz")  # a folder run in
STATE = "queue.json"

log = logging.getLogger(__name__)


def _fresh(base: Path, name: str, first: int = 1) -> Path:
    """The first of base/name (n = 1), base/name-2, name-3, ... from n = `first` that does not
    exist, created here so that two swarmds cannot take the same one."""
    n = first
    while True:
        path = base / (name if n == 1 else f"{name}-{n}")
        try:
            path.mkdir(parents=True)
        except FileExistsError:
            n += 1
            continue
        except OSError as exc:
            problem = f"--out: cannot create directory {str(path)!r}: {exc.strerror}"
            raise ConfigError(problem) from None
        return path


def run_dir(base: Path) -> Path:
    """The run's folder: `base`, unless an earlier run's files are in it (then the first free
    base/run-N, N >= 2): a restart never destroys a recorded flight."""
    if not any((base / name).exists() for name in RUN_FILES):
        return base
    return _fresh(base, "run", first=2)


class Journals:
    """Each mission's tick journal, opened in its output folder as the mission begins (the
    run's folder, or with --serve a fresh <mission id>/ in it) and closed with its end line as
    it ends. A journal that cannot be opened is logged; the mission flies without one."""

    def __init__(self, out: Path, per_mission: bool) -> None:
        self.out = out
        self.per_mission = per_mission
        self.current: tuple[TickWriter, Path] | None = None

    def __call__(self, mission_id: str, mission: Mission) -> TickWriter | None:
        self.close()
        problem = ""
        try:
            where = _fresh(self.out, mission_id) if self.per_mission else self.out
            writer = TickWriter(where / TICKS, mission_id, mission).__enter__()
        except (OSError, ConfigError) as exc:
            problem = str(exc)
        if problem:
            log.error("%s: no tick journal: %s", mission_id, problem)
            return None
        self.current = (writer, where)
        return writer

    def end(self, why: str) -> Path | None:
        """The mission ended: its end line written, the journal closed; its folder."""
        if self.current is None:
            return None
        writer, where = self.current
        writer.end(why)
        self.close()
        return where

    def close(self) -> None:
        if self.current is not None:
            self.current[0].close()
            self.current = None


def served_queue(args: argparse.Namespace, base: Path | None) -> MissionQueue:
    """The served queue, persisted in --state FILE or DIR/queue.json (neither: in memory)."""
    path = Path(args.state) if args.state else None if base is None else base / STATE
    return MissionQueue(store=None if path is None else QueueStore(path))


def republishing(settings: MqttSettings, queue: MissionQueue) -> MqttFactory:
    """The MQTT bridge, with the statuses of the queue read back published first (retained:
    `mission/status` says what swarmd knows now, not what the swarmd before it said)."""

    def factory(on_upload: OnUpload, on_command: OnCommand) -> MqttBridge:
        bridge = MqttBridge(settings, on_upload, on_command)
        for status in queue.statuses():
            bridge.publish(MissionStatus(id=status.id, state=status.state, errors=status.errors))
        return bridge

    return factory
