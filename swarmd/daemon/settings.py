"""What the live daemon is told and what it hands back: its settings (built once at the edge),
a tick's status line, a mission's result."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from swarmd.cli.types import IDS_PER_NETWORK
from swarmd.daemon.forwarding import Forwarding, Vehicles, defaults
from swarmd.daemon.queue import MissionQueue
from swarmd.daemon.router import LEARNED_LIMIT, LEARNED_TIMEOUT
from swarmd.daemon.ticklog import TickWriter
from swarmd.daemon.tlog import Tlog
from swarmd.daemon.transport import Addr
from swarmd.mission import Mission
from swarmd.mqtt.settings import MqttSettings
from swarmd.record.trajectory import Trajectory

READ_PAUSE = 0.003  # wall s: one packed datagram's handling, with margin (daemon.loop)

TickLogs = Callable[[str, Mission], TickWriter | None]
"""(mission id, mission) -> the mission's tick journal, opened (None: none), as each begins."""


@dataclass(frozen=True, slots=True)
class Settings:
    """Everything `swarmd run` is told, built once at the edge."""

    mission: Mission
    listen: Addr = ("127.0.0.1", 14540)
    mqtt: MqttSettings | None = None  # publish state and take commands over MQTT
    ids_per_network: int = IDS_PER_NETWORK
    time_scale: float = 1.0
    lockstep: bool = False  # time is the world's, each tick on the whole step (loop.py)
    discovery_timeout: float = 30.0  # mission seconds to wait for the whole fleet
    signing_key: bytes | None = None
    link_timeout: float = 1.5  # mission seconds with no frame from a vehicle: out (roster.linked)
    pose_timeout: float = 1.5  # mission seconds without position or attitude: same
    read_pause: float = READ_PAUSE  # wall s before each deadline with no datagram read
    hold_s: float = 2.0  # mission seconds of hold before landing at the end
    tlog: Tlog | None = None
    gcs: tuple[Addr, ...] = ()  # ground stations to forward the fleet to (network k: port + k)
    learn_gcs: bool = False  # take a GCS heartbeat at swarmd's port as a new ground station
    gcs_limit: int = LEARNED_LIMIT  # learned ground stations per network, at most
    gcs_timeout: float = LEARNED_TIMEOUT  # wall seconds of silence before one is forgotten
    gcs_vehicles: Vehicles | None = None  # the vehicles they are shown (None: by fleet size)
    gcs_rate: float | None = None  # Hz per vehicle and type, inf: no cap (None: by fleet size)
    serve: bool = False  # after the mission, fly MQTT uploads as they come, until a signal
    ticklog: TickLogs | None = None  # each mission's tick journal (ticklog.py), if any
    queue: MissionQueue | None = None  # the served queue (persisted, queue.py), if handed in

    @property
    def networks(self) -> int:
        return max(1, math.ceil(self.mission.fleet.count / self.ids_per_network))

    def forwarding(self) -> Forwarding:
        """What the ground stations are shown: as told, else the default for the fleet's
        size (forwarding.defaults)."""
        vehicles, rate = defaults(self.mission.fleet.count, self.ids_per_network)
        return Forwarding(
            vehicles if self.gcs_vehicles is None else self.gcs_vehicles,
            rate if self.gcs_rate is None else self.gcs_rate,
        )

    @property
    def capacity(self) -> int:
        """The most vehicles the links can hear: every system id of every network."""
        return self.networks * self.ids_per_network


@dataclass(frozen=True, slots=True)
class Status:
    """A tick's one-line view, for progress displays."""

    t: float
    modes: dict[str, int]
    clusters: int
    survivors: int
    fleet: int


@dataclass(slots=True)
class LiveResult:
    metrics: dict[str, Any]
    trajectory: Trajectory
    events: list[str] = field(default_factory=list)


def mission_id_of(mission: Mission) -> str:
    """A mission file's id on MQTT: its name, made a valid upload id."""
    return re.sub(r"[^A-Za-z0-9_.:@-]", "-", mission.name)[:128] or "mission"


OnMissionDone = Callable[[LiveResult, Mission, str], None]
"""(result, mission, mission id), called as each mission ends."""
