"""What MQTT may ask of the daemon, as a state machine that returns what to do: mission uploads
(queued with --serve, refused without) and the operator's commands. It touches no vehicle: it
reads the mission flying (a `View`) and answers with actions, which the daemon carries out.

The machine's own state is the service's: `auto` (fly the next queued mission when one ends;
off after an abort, on again at start) and the queue. The mission's phase moves
starting -> flying <-> held -> landing -> done | aborted, then idle while serving:
- hold, starting or flying: `Pause` (every vehicle to HOLD, the guidance and its clock
  stopped; in bring-up, once the vehicles are up); otherwise nothing to hold (`Warn`);
- resume, held: `Resume` (every vehicle back to OFFBOARD, the mission goes on);
- abort: `End(home=True)` (return to launch and land) and auto off: the queue waits;
- start, serving with a mission queued: auto on, `End(land=False)` of one flying (it is
  superseded, its vehicles held in the air), and `Wake` to fly the next;
- takeover of one vehicle (by network and system id), flying or held: `Take` (swarmd holds it
  in HOLD and flies it no more, until released); release: `Release` (it is swarmd's again,
  flown back to OFFBOARD). Asked of a vehicle that cannot be (none such, not in the fleet,
  terminated, never up, already held, not held, flown by a ground station's setpoints) or
  with no mission in the air, they are refused (`CommandError`, saying why) and change
  nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarmd.daemon.queue import MissionQueue, Queued
from swarmd.daemon.takeover import HELD_NONE, HELD_PINNED
from swarmd.errors import CommandError, MissionError
from swarmd.mission import Mission
from swarmd.mqtt.payloads import CommandName, MissionPhase


@dataclass(frozen=True, slots=True)
class Note:
    """A line in the mission's events (and the log)."""

    text: str


@dataclass(frozen=True, slots=True)
class Warn:
    """A warning in the log; nothing is done."""

    text: str


@dataclass(frozen=True, slots=True)
class Pause:
    """Hold: in the air, every vehicle swarmd flies to HOLD now; in bring-up, once up."""

    in_air: bool


@dataclass(frozen=True, slots=True)
class Resume:
    """Unpause; in the air, fly every vehicle back to OFFBOARD and the mission's clock on."""

    in_air: bool


@dataclass(frozen=True, slots=True)
class End:
    """End the mission flying: hold, then land (`land`), or return to launch (`home`)."""

    reason: str
    land: bool = True
    home: bool = False


@dataclass(frozen=True, slots=True)
class Wake:
    """The idle service looks at the queue again."""


@dataclass(frozen=True, slots=True)
class Take:
    """Hold fleet vehicle `index` for the operator: to HOLD, and out of the swarm until
    released; `via` names who ordered it."""

    index: int
    via: str = "MQTT"


@dataclass(frozen=True, slots=True)
class Release:
    """Fleet vehicle `index` is the swarm's again; `via` names who ordered it."""

    index: int
    via: str = "MQTT"


Action = Note | Warn | Pause | Resume | End | Wake | Take | Release


@dataclass(frozen=True, slots=True)
class Vehicle:
    """What operations read of the vehicle a takeover or release names, heard by swarmd."""

    index: int | None  # its fleet index; None: heard, but not in the fleet flown
    held: int = HELD_NONE  # takeover.HELD_*
    streamed: bool = False  # a ground station streams setpoints to it
    terminated: bool = False
    flying: bool = True  # brought up at least once


@dataclass(frozen=True, slots=True)
class View:
    """What operations read of the mission flying."""

    mission_id: str
    phase: MissionPhase
    paused: bool


class Operations:
    """Uploads and commands in, actions out."""

    def __init__(
        self, serve: bool, networks: int, ids_per_network: int, queue: MissionQueue | None = None
    ) -> None:
        self.serve = serve
        self.networks = networks
        self.ids_per_network = ids_per_network
        self.queue = queue if queue is not None else MissionQueue()
        self.auto = True

    def upload(self, mission_id: str, mission: Mission, view: View) -> tuple[str, list[Action]]:
        """Queue an upload to fly after the current mission: "flying" when nothing was and it
        flies now, else "queued". Without --serve swarmd flies only the mission it was started
        with; a fleet larger than the links can hear or a full queue: MissionError."""
        if not self.serve:
            refused = (
                f"upload {mission_id}: this swarmd flies only the mission it was started with "
                f"({view.mission_id}); run it with --serve to fly uploads"
            )
            raise MissionError([refused])
        count, most = mission.fleet.count, self.networks * self.ids_per_network
        if count > most:
            too_many = (
                f"fleet.count: must be <= {most}, got {count} (this swarmd "
                f"hears {self.networks} networks of {self.ids_per_network} system ids)"
            )
            raise MissionError([too_many])
        place = self.queue.put(mission_id, mission)
        now = view.phase == "idle" and self.auto and place == 1
        how = "flying it now" if now else f"queued, number {place} in line"
        return ("flying" if now else "queued"), [
            Wake(),
            Note(f"upload {mission_id} ({mission.name}): {how}"),
        ]

    def command(self, name: CommandName, view: View, via: str = "MQTT") -> list[Action]:
        """What `hold`, `resume`, `abort` and `start` do to the mission in `view`; `via` names
        who sent it (MQTT, or the console and its user). CommandError, saying why, for one
        that can do nothing now (hold with nothing flying, resume with nothing held, start
        with nothing queued)."""
        said: list[Action] = [Note(f"{via} command: {name}")]
        if name == "hold":
            return said + self._hold(view)
        if name == "resume":
            return said + self._resume(view)
        if name == "abort":
            self.auto = False
            idle = view.phase == "idle"
            warn: list[Action] = [Warn("abort: no mission flying; the queue waits for start")]
            return said + (warn if idle else []) + [End("command abort", home=True)]
        return said + self._start(view)

    def vehicle(
        self,
        name: CommandName,
        network: int,
        sysid: int,
        view: View,
        found: Vehicle | None,
        via: str = "MQTT",
    ) -> list[Action]:
        """What `takeover` and `release` of vehicle (network, sysid) do; `found` is what swarmd
        knows of it (None: never heard). CommandError, saying why, if they cannot."""
        who = f"{name} sysid {sysid} (network {network})"
        if network >= self.networks:
            raise CommandError(f"{who}: this swarmd hears networks 0..{self.networks - 1}")
        if view.phase not in ("flying", "held"):
            raise CommandError(f"{who}: no mission in the air ({view.phase})")
        if found is None:
            raise CommandError(f"{who}: no such vehicle heard")
        if found.index is None:
            raise CommandError(f"{who}: not in the fleet flown ({view.mission_id})")
        if found.terminated:
            raise CommandError(f"{who}: its flight is terminated")
        if not found.flying:
            raise CommandError(f"{who}: not flying (never brought up)")
        said = Note(f"{via} command: {who}")
        if name == "takeover":
            if found.held == HELD_PINNED:
                raise CommandError(f"{who}: already held over MQTT")
            if found.held != HELD_NONE:
                raise CommandError(f"{who}: already held by an operator at a ground station")
            return [said, Take(found.index, via)]
        if found.held == HELD_NONE:
            raise CommandError(f"{who}: not held (the swarm flies it)")
        if found.streamed:
            raise CommandError(f"{who}: a ground station still streams setpoints to it")
        return [said, Release(found.index, via)]

    def next(self) -> Queued | None:
        """The next mission to fly, if one may fly now."""
        return self.queue.pop() if self.auto else None

    # A command that can do nothing here is refused (CommandError), saying why, rather than
    # answered "accepted" with only a warning in the log.

    @staticmethod
    def _hold(view: View) -> list[Action]:
        if view.paused or view.phase not in ("starting", "flying"):
            raise CommandError(f"hold: no mission flying ({'held' if view.paused else view.phase})")
        if view.phase == "starting":
            return [Pause(in_air=False), Note("hold: the vehicles hold once brought up")]
        return [Pause(in_air=True)]

    @staticmethod
    def _resume(view: View) -> list[Action]:
        if not view.paused:
            raise CommandError(f"resume: nothing held ({view.phase})")
        return [Resume(in_air=view.phase == "held")]

    def _start(self, view: View) -> list[Action]:
        if not self.serve:
            raise CommandError("start: this swarmd flies one mission; run it with --serve to queue")
        if not self.queue:
            raise CommandError("start: no mission queued")
        self.auto = True
        end: list[Action] = [] if view.phase == "idle" else [End("superseded by start", False)]
        return [*end, Wake()]
