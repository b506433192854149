"""What MQTT asks, carried out: uploads and commands go to the operations state machine
(operations.py), which decides on what it sees of the mission flying (a `View`) and answers
with actions; this does them to the current Sortie (hold, resume, end), the events and the
log, and wakes the idle service. The decisions stay pure and tested alone; the doing is here."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from swarmd.daemon.journal import Current, Journal, log
from swarmd.daemon.operations import Action, End, Note, Operations, Pause, Resume, View, Warn
from swarmd.mission import Mission
from swarmd.mqtt.payloads import CommandName

Stop = Callable[[str, bool], None]  # (reason, land): end the mission flying


class Orders:
    """The MQTT bridge's two callbacks: `on_upload` (its verdict) and `on_command`."""

    def __init__(
        self,
        ops: Operations,
        journal: Journal,
        current: Current,
        *,
        pause: Callable[[], None],
        stop: Stop,
        wake: asyncio.Event,
    ) -> None:
        self.ops = ops
        self.journal = journal
        self.current = current
        self.pause = pause  # every vehicle in the air to HOLD (supervisor.py)
        self.stop = stop
        self.wake = wake  # the idle service looks at the queue again

    def view(self) -> View:
        s = self.current()
        return View(s.mission_id, s.phase, s.paused)

    def on_upload(self, mission_id: str, mission: Mission) -> str:
        verdict, actions = self.ops.upload(mission_id, mission, self.view())
        self.carry_out(actions)
        return verdict

    def on_command(self, name: CommandName) -> None:
        self.carry_out(self.ops.command(name, self.view()))

    def carry_out(self, actions: list[Action]) -> None:
        s = self.current()
        for action in actions:
            match action:
                case Note(text):
                    self.journal.event(text)
                case Warn(text):
                    log.warning("%s", text)
                case Pause(in_air):
                    s.paused = True
                    if in_air:
                        self.pause()
                case Resume(in_air):
                    s.paused = False
                    if in_air:
                        s.resumed = True
                        self.journal.event("resumed: flying every vehicle back to OFFBOARD")
                        self.journal.phase("flying")
                case End(reason, land, home):
                    if home and not s.end.is_set():
                        s.return_home = True
                    self.stop(reason, land)
                case _:
                    self.wake.set()
