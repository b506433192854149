"""What MQTT may ask of the daemon: mission uploads (queued with --serve, refused without) and
the operator's commands: hold (pause: every vehicle in HOLD, the guidance and its clock
stopped), resume, abort (return and land; the queue then waits for start), start (the next
queued mission now). Mixed into Daemon, whose state it reads and changes."""

from __future__ import annotations

import abc
import asyncio
import logging
from collections.abc import Coroutine
from typing import Any

import numpy as np

from swarmd.core.geometry import BoolArray
from swarmd.daemon.flight import Pilot
from swarmd.daemon.queue import MissionQueue
from swarmd.daemon.roster import Roster
from swarmd.daemon.settings import Settings
from swarmd.daemon.takeover import Takeovers
from swarmd.errors import MissionError
from swarmd.mission import Mission
from swarmd.mqtt.payloads import CommandName, MissionPhase

log = logging.getLogger(__name__)


class Operations(abc.ABC):
    """The MQTT callbacks (`_on_upload`, `_on_command`) and what they do."""

    s: Settings
    mission_id: str
    queue: MissionQueue
    wake: asyncio.Event
    phase: MissionPhase
    auto: bool
    return_home: bool
    paused: bool
    resumed: bool
    flying: BoolArray
    was_active: BoolArray
    roster: Roster
    takeovers: Takeovers
    pilot: Pilot

    @abc.abstractmethod
    def stop(self, reason: str, land: bool = True) -> None: ...

    @abc.abstractmethod
    def _event(self, text: str) -> None: ...

    @abc.abstractmethod
    def _phase(self, phase: MissionPhase) -> None: ...

    @abc.abstractmethod
    def _spawn(self, step: Coroutine[Any, Any, None]) -> None: ...

    @abc.abstractmethod
    async def _try(self, i: int, step: Any) -> None: ...

    def _on_upload(self, mission_id: str, mission: Mission) -> str:
        """Queue an upload to fly after the current mission ("flying": nothing was, it starts
        now). Without --serve swarmd flies only the mission it was started with: refused."""
        if not self.s.serve:
            refused = (
                f"upload {mission_id}: this swarmd flies only the mission it was started with "
                f"({self.mission_id}); run it with --serve to fly uploads"
            )
            raise MissionError([refused])
        count, most = mission.fleet.count, self.s.capacity
        if count > most:
            too_many = (
                f"fleet.count: must be <= {most}, got {count} (this swarmd "
                f"hears {self.s.networks} networks of {self.s.ids_per_network} system ids)"
            )
            raise MissionError([too_many])
        place = self.queue.put(mission_id, mission)
        self.wake.set()
        now = self.phase == "idle" and self.auto and place == 1
        self._event(f"upload {mission_id} ({mission.name}): " + (
            "flying it now" if now else f"queued, number {place} in line"))  # fmt: skip
        return "flying" if now else "queued"

    def _on_command(self, name: CommandName) -> None:
        """hold: every vehicle holds where it is, the guidance and its clock stop; resume: they
        fly back to OFFBOARD and the mission goes on; abort: every vehicle returns to its launch
        point and lands, and the queue waits for start; start: the next queued mission flies
        now (one flying is ended holding, and the next takes the vehicles from there)."""
        self._event(f"MQTT command: {name}")
        if name == "hold":
            self._hold()
        elif name == "resume":
            self._resume()
        elif name == "abort":
            self.auto = False
            if self.phase == "idle":
                log.warning("abort: no mission flying; the queue waits for start")
            self.return_home = True
            self.stop("command abort")
        else:
            self._start()

    def _hold(self) -> None:
        if self.paused or self.phase not in ("starting", "flying"):
            log.warning("hold: no mission flying (%s)", "held" if self.paused else self.phase)
            return
        self.paused = True
        if self.phase == "starting":
            self._event("hold: the vehicles hold once brought up")
        else:
            self._pause()

    def _pause(self) -> None:
        """Every vehicle swarmd flies to HOLD where it is; each rejoins on resume."""
        up = self.flying & ~self.roster.terminated & self.takeovers.free
        for i in np.flatnonzero(up).tolist():
            self._spawn(self._try(i, self.pilot.hold(i)))
        self.was_active[:] = False
        self._event(f"held: {int(up.sum())} vehicles hold where they are until resume")
        self._phase("held")

    def _resume(self) -> None:
        if not self.paused:
            log.warning("resume: nothing held (%s)", self.phase)
            return
        self.paused = False
        if self.phase == "held":
            self.resumed = True
            self._event("resumed: flying every vehicle back to OFFBOARD")
            self._phase("flying")

    def _start(self) -> None:
        if not self.s.serve:
            log.warning("start: this swarmd flies one mission; run it with --serve to queue")
            return
        if not self.queue:
            log.warning("start: no mission queued")
            return
        self.auto = True
        if self.phase != "idle":
            self.stop("superseded by start", land=False)
        self.wake.set()
