"""Everything that lives for one mission flown live, in one object built fresh for each
mission: what is flown (mission, parameters, the tick), the picture of the threats, the
mission's phase and clock, hold and abort flags, the end, who flies and streams, operators'
takeovers, the flight log (trajectory, metrics, timing, events) and what MQTT and the ground
stations were last told. Nothing of it carries over to the next mission; what does (links,
roster, queue) is the daemon's."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field

import numpy as np

from swarmd.core.geometry import BoolArray, IntArray
from swarmd.daemon.contacts import Contacts, speed_bound
from swarmd.daemon.flightlog import Recorder, Timing
from swarmd.daemon.gcs import GcsReporter
from swarmd.daemon.publish import Publisher
from swarmd.daemon.takeover import Takeovers
from swarmd.daemon.tick import Carry, Tick
from swarmd.daemon.ticklog import TickWriter
from swarmd.geodesy import Geodesy
from swarmd.mission import Mission, target_pose, world_params
from swarmd.mqtt.payloads import MissionPhase
from swarmd.record.estimation import EstimationAccumulator
from swarmd.record.metrics import MetricsAccumulator


def _none() -> BoolArray:
    return np.zeros(0, dtype=bool)


def _ids() -> IntArray:
    return np.zeros(0, dtype=np.int64)


@dataclass(slots=True, eq=False)
class Sortie:
    """One mission's state. `Sortie.of(mission, id)` at its start; `fleet(...)` once the
    vehicles that fly it are known."""

    mission: Mission
    mission_id: str
    tick: Tick
    geodesy: Geodesy
    contacts: Contacts
    n_pred: int
    phase: MissionPhase = "starting"
    paused: bool = False  # `hold`: every vehicle in HOLD, the guidance and its clock stopped
    resumed: bool = False  # `resume` came: the next tick goes on from the last one
    return_home: bool = False  # `abort`: the end is return to launch, not hold and land
    end: asyncio.Event = field(default_factory=asyncio.Event)
    ended: str = ""  # why
    land: bool = True  # land after the end's hold (not after a signal or a start)
    mission_t0: float | None = None  # the clock's time at the first tick
    k0: int = 0  # the setpoint loop's slot of mission time 0
    k_last: int = -1  # the newest tick's number
    wall0: float = field(default_factory=time.perf_counter)
    timing: Timing = field(default_factory=Timing)
    events: list[str] = field(default_factory=list)
    failures: dict[str, str] = field(default_factory=dict)  # vehicle label -> why it never flew
    unfit: dict[str, str] = field(default_factory=dict)  # vehicle label -> why not chosen
    recovering: set[int] = field(default_factory=set)  # a recovery or bring-up try under way
    retry_at: dict[int, float] = field(default_factory=dict)  # clock time of its next try
    bring_up_tries: dict[int, int] = field(default_factory=dict)  # of a vehicle not up yet
    tasks: set[asyncio.Task[None]] = field(default_factory=set)  # procedures beside the loop
    carry: Carry | None = None  # the guidance's memory, from the first tick on
    verdict: tuple[MissionPhase, tuple[str, ...]] | None = None  # once ended (finish.py)
    landed: int | None = None  # vehicles that reported landing at the end, if any landed
    gone: BoolArray = field(default_factory=_none)  # at the end: nothing heard for long (tick.py)
    recorder: Recorder | None = None
    acc: MetricsAccumulator | None = None
    est: EstimationAccumulator | None = None
    ticklog: TickWriter | None = None  # the per-tick journal on disk (ticklog.py), if any
    # Per fleet index, once the fleet is known:
    streaming: BoolArray = field(default_factory=_none)  # gets a setpoint every dt
    flying: BoolArray = field(default_factory=_none)  # brought up at least once
    takeovers: Takeovers = field(default_factory=lambda: Takeovers(0))
    network_of: IntArray = field(default_factory=_ids)
    sysid_of: IntArray = field(default_factory=_ids)
    reporter: GcsReporter | None = None
    publisher: Publisher | None = None

    @staticmethod
    def of(mission: Mission, mission_id: str, stepped: bool = False) -> Sortie:
        p = world_params(mission)
        geodesy = Geodesy.of(mission)
        n_pred = len(mission.predators.agents)
        fastest = max([mission.target.v_max, *(a.v_max for a in mission.predators.agents)])
        return Sortie(
            mission=mission,
            mission_id=mission_id,
            tick=Tick(p, mission.fleet.altitude, mission.duration, mission.dt),
            geodesy=geodesy,
            contacts=Contacts(
                n_pred,
                target_pose(mission)[:2],
                geodesy,
                speed=speed_bound(fastest),
                stepped=stepped,
            ),
            n_pred=n_pred,
        )

    def fleet(
        self, keys: list[tuple[int, int]], reporter: GcsReporter, publisher: Publisher | None
    ) -> None:
        """The vehicles that fly this mission, by (network, system id)."""
        n = len(keys)
        self.streaming = np.zeros(n, dtype=bool)
        self.flying = np.zeros(n, dtype=bool)
        self.takeovers = Takeovers(n)
        self.network_of = np.array([k[0] for k in keys], dtype=np.int64)
        self.sysid_of = np.array([k[1] for k in keys], dtype=np.int64)
        self.reporter, self.publisher = reporter, publisher

    def flying_clock(self) -> bool:
        """Whether the mission's clock runs: a tick has flown and the mission has not ended."""
        return self.mission_t0 is not None and self.k_last >= 0 and not self.end.is_set()

    def start_clock(self, now: float) -> None:
        """The mission flies: its clock starts with the next tick."""
        self.mission_t0 = now
        self.k_last = -1
        self.k0 = 0

    def advance(self, due: float) -> tuple[int, float, bool]:
        """The tick due at clock time `due`: its number, the mission seconds since the last
        one, and whether it is the first after a hold (whose time does not count)."""
        assert self.mission_t0 is not None
        dt = self.mission.dt
        slot = round((due - self.mission_t0) / dt)
        if self.k_last < 0:
            self.k0 = slot  # the first tick is mission time 0
        k = slot - self.k0
        resumed, self.resumed = self.resumed, False
        if resumed:  # the mission's clock stood still while held
            self.k0 += k - self.k_last - 1
            k = self.k_last + 1
        elapsed = (k - self.k_last) * dt if self.k_last >= 0 else dt
        self.k_last = k
        return k, elapsed, resumed

    def wall_time(self) -> float:
        """Wall seconds since the mission began."""
        return time.perf_counter() - self.wall0

    @property
    def t(self) -> float:
        """The newest tick's mission time (a hold stops the mission's clock)."""
        return max(0, self.k_last) * self.mission.dt
