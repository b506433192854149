"""What MQTT asks, carried out: uploads and commands go to the operations state machine
(operations.py), which decides on what it sees of the mission flying (a `View`, and for a
takeover or release the `Vehicle` named) and answers with actions; this does them to the
current Sortie (hold, resume, end, take a vehicle over or release it), the events and the log,
and wakes the idle service. The decisions stay pure and tested alone; the doing is here."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from swarmd.daemon import gcs
from swarmd.daemon.journal import Current, Journal, log
from swarmd.daemon.operations import (
    Action,
    End,
    Note,
    Operations,
    Pause,
    Release,
    Resume,
    Take,
    Vehicle,
    View,
    Warn,
)
from swarmd.mission import Mission
from swarmd.mqtt.payloads import VEHICLE_COMMANDS, Command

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
        hold: Callable[[int], None],
        stop: Stop,
        wake: asyncio.Event,
    ) -> None:
        self.ops = ops
        self.journal = journal
        self.current = current
        self.pause = pause  # every vehicle in the air to HOLD (supervisor.py)
        self.hold = hold  # one vehicle to HOLD, beside the loop (flight.py)
        self.stop = stop
        self.wake = wake  # the idle service looks at the queue again

    def view(self) -> View:
        s = self.current()
        return View(s.mission_id, s.phase, s.paused)

    def on_upload(self, mission_id: str, mission: Mission) -> str:
        verdict, actions = self.ops.upload(mission_id, mission, self.view())
        self.carry_out(actions)
        return verdict

    def vehicle(self, network: int, sysid: int) -> Vehicle | None:
        """What swarmd knows of vehicle (network, sysid); None: never heard."""
        r, s = self.journal.roster, self.current()
        if (network, sysid) not in r.candidates:
            return None
        i = r.index.get((network, sysid))
        if i is None or i >= s.takeovers.state.size:
            return Vehicle(None)
        streamed = bool(s.takeovers.streamed(self.journal.clock.now())[i])
        held, terminated, flying = int(s.takeovers.state[i]), bool(r.terminated[i]), s.flying[i]
        return Vehicle(i, held, streamed, terminated, bool(flying))

    def on_command(self, command: Command, via: str = "MQTT") -> None:
        """Carry out `command` sent `via` MQTT (or the console, naming its user); CommandError
        (nothing done) if it cannot be."""
        name, view = command.command, self.view()
        if name in VEHICLE_COMMANDS and command.sysid is not None:
            network = command.network or 0
            found = self.vehicle(network, command.sysid)
            self.carry_out(self.ops.vehicle(name, network, command.sysid, view, found, via))
        else:
            self.carry_out(self.ops.command(name, view, via))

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
                case Take(i, via):
                    s.takeovers.pin(i)
                    self.hold(i)
                    text = f"taken over by an operator over {via}: to HOLD, held until released"
                    self.journal.vehicle_event(i, text, gcs.WARNING, "taken_over")
                case Release(i, via):
                    s.takeovers.release(i)
                    text = f"released by an operator over {via}: handed back to the swarm"
                    self.journal.vehicle_event(i, text, gcs.INFO, "handed_back")
                case _:
                    self.wake.set()
