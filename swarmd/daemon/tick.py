"""One guidance tick of the live daemon, with no I/O: a snapshot of the fleet and the threats
in, the setpoints of every vehicle and what changed out. Which vehicles fly in the network
(fresh telemetry, brought up, armed in OFFBOARD, no operator's, not terminated); the fleet guidance
on them (the core's compiled laws, those the offline simulator flies) with each rejoining
vehicle's memory restarted at its pose, and the vehicles out of the network but still in the air
kept in their separation as bodies (`bodies`); (u1, u2) as body-frame setpoints, zero velocity
outside the network, the altitude held by the vertical speed; who left or rejoined; whether
the mission ends.

The daemon reads the snapshot, sends the setpoints and tells the world (loop.py, journal.py);
tests call a Tick directly."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from swarmd.core.fleet import (  # the one door to the guidance
    FleetInfo,
    FleetMemory,
    FleetObservation,
    fleet_guidance,
    forget_threats,
    restart,
    warm_up,
)
from swarmd.core.geometry import BoolArray, FloatArray, IntArray, norm, wrap_angle
from swarmd.core.modes import FleetMode
from swarmd.core.params import WorldParams
from swarmd.daemon import gcs
from swarmd.daemon.contacts import Picture
from swarmd.mqtt.payloads import EventKind
from swarmd.record.estimation import warm_up as warm_estimation
from swarmd.record.metrics import warm_up as warm_metrics

ALT_GAIN = 0.5  # 1/s: vertical speed per metre of altitude error
ALT_SPEED = 1.0  # m/s: the most the altitude hold asks for
# A vehicle out of the network is a body in the air while its newest position is at most
# BODY_HORIZON old: long enough for the outages that loss makes (a heartbeat or some positions
# lost: seconds; the vehicle leaves the network only after the 1.5 s pose timeout), short
# enough that one gone for good (crashed, landed away) is not a phantom the fleet avoids for
# the rest of the mission. Its position is moved on by its last velocity for at most
# RECKON_CAP: a vehicle that lost its setpoints holds after COM_OF_LOSS_T (PX4's default, 1 s),
# and one still hearing swarmd is sent zero velocity.
BODY_HORIZON = 10.0  # s
RECKON_CAP = 1.0  # s
ON_GROUND = 0.5  # m above home: below it, a vehicle is on the ground, no body in the air

Guidance = Callable[
    [FleetObservation, FleetMemory, float, WorldParams],
    tuple[FloatArray, FloatArray, FleetMemory, FleetInfo],
]


def prepare() -> None:
    """Load the compiled guidance, metric and estimation sums and the heading conversion
    (compile them, the first time on a machine), so that no tick waits for them."""
    warm_up()
    warm_metrics()
    warm_estimation()
    wrap_angle(np.zeros(1))  # swarmd.geodesy's yaw -> heading, from the first ATTITUDE on


@dataclass(frozen=True, slots=True)
class Snapshot:
    """What one tick reads: the fleet and the threats at the tick's instant."""

    t: float  # mission time of the tick
    elapsed: float  # mission seconds since the last tick: the guidance's dt
    pose: FloatArray  # (N, 3) world x, y, heading
    rel_alt: FloatArray  # (N,) m above home
    fresh: BoolArray  # heartbeat and pose recent enough
    offboard: BoolArray  # armed, in OFFBOARD
    terminated: BoolArray
    free: BoolArray  # no operator holds it
    flying: BoolArray  # brought up at least once
    picture: Picture
    velocity: FloatArray  # (N, 2) world east, north m/s, with the newest position
    pose_age: FloatArray  # (N,) s since the newest position was received (inf: never)
    resumed: bool = False  # the first tick after a hold


@dataclass(frozen=True, slots=True)
class Carry:
    """What one tick hands the next: the guidance's memory and who was in the network."""

    memory: FleetMemory
    was_active: BoolArray  # in the network at the last tick
    ever_active: BoolArray

    @staticmethod
    def initial(pose: FloatArray, n_predators: int, target: FloatArray) -> Carry:
        """Nobody in the network yet; the fleet knows the target a priori (Section II)."""
        n = pose.shape[0]
        none = np.zeros(n, dtype=bool)
        return Carry(FleetMemory.initial(pose, n_predators, target), none, none.copy())

    def out_of_network(self) -> Carry:
        """Everyone counted out (a hold): each rejoins, memory restarted, when flown again."""
        return dataclasses.replace(self, was_active=np.zeros_like(self.was_active))


@dataclass(frozen=True, slots=True)
class Change:
    """A vehicle leaving or rejoining the network, as the world is told it."""

    index: int
    text: str
    kind: EventKind
    severity: int = gcs.INFO


@dataclass(frozen=True, slots=True)
class Setpoints:
    """Per vehicle: forward speed, clockwise yaw rate (MAVLink's) and down speed."""

    forward: FloatArray
    turn_cw: FloatArray
    down: FloatArray


@dataclass(frozen=True, slots=True)
class TickOut:
    """The tick's setpoints and decisions; who left or rejoined and whether the mission ends
    are worked out when asked, so that the daemon can send the setpoints first."""

    active: BoolArray  # flown in the network this tick
    bodies: BoolArray  # out of the network, kept in the separation of those in it
    setpoints: Setpoints
    mode: IntArray  # (N,) FleetMode after the tick
    info: FleetInfo
    _changes: Callable[[], tuple[Change, ...]]
    _end: Callable[[], str | None]

    @property
    def changes(self) -> tuple[Change, ...]:
        """Who left the network this tick (and why) and who rejoined it."""
        return self._changes()

    @property
    def end(self) -> str | None:
        """Why the mission ends with this tick, if it does."""
        return self._end()


def setpoints(
    active: BoolArray, u1: FloatArray, u2: FloatArray, rel_alt: FloatArray, altitude: float
) -> Setpoints:
    """The guidance's command in the network, zero velocity outside it; the altitude held by
    the vertical speed. MAVLink's yaw rate is clockwise: -u2."""
    err = altitude - rel_alt
    down = -np.clip(ALT_GAIN * err, -ALT_SPEED, ALT_SPEED)
    return Setpoints(np.where(active, u1, 0.0), np.where(active, -u2, 0.0), down)


def bodies(s: Snapshot, active: BoolArray) -> BoolArray:
    """The vehicles out of the network still in the air: not terminated, off the ground
    (brought up or not: one whose bring-up is still being tried hovers where it took off),
    their newest position at most BODY_HORIZON old."""
    return ~s.terminated & ~active & (s.rel_alt >= ON_GROUND) & (s.pose_age <= BODY_HORIZON)


def reckoned(s: Snapshot, rows: BoolArray) -> FloatArray:
    """(B, 2) where the vehicles `rows` are: the newest position moved on by the velocity
    reported with it, for its age (at most RECKON_CAP)."""
    ahead = np.clip(s.pose_age[rows], 0.0, RECKON_CAP)
    out: FloatArray = s.pose[rows, :2] + s.velocity[rows] * ahead[:, None]
    return out


def hold_setpoints(rel_alt: FloatArray, altitude: float) -> Setpoints:
    """Zero velocity for everyone (no tick flies), the altitude held."""
    zero = np.zeros(rel_alt.size)
    return setpoints(np.zeros(rel_alt.size, dtype=bool), zero, zero, rel_alt, altitude)


class Tick:
    """The tick of one mission: its parameters fixed, `tick(snapshot, carry)` each dt."""

    def __init__(
        self,
        params: WorldParams,
        altitude: float,
        duration: float,
        dt: float,
        guidance: Guidance = fleet_guidance,
    ) -> None:
        self.params = params
        self.altitude = altitude
        self.duration = duration
        self.dt = dt
        self.guidance = guidance

    def __call__(self, s: Snapshot, carry: Carry) -> tuple[TickOut, Carry]:
        p = self.params
        active = s.fresh & s.flying & s.offboard & s.free & ~s.terminated
        memory = forget_threats(carry.memory) if s.resumed else carry.memory
        back = active & ~carry.was_active & carry.ever_active
        if back.any():
            memory = restart(memory, back, s.pose)
        # Each vehicle's measurements of the contacts are its own ADSB_VEHICLE reports; the
        # vehicles out of the network but in the air are bodies, where they are reckoned to be.
        body = bodies(s, active)
        obs = FleetObservation(
            s.pose, active, s.picture.meas_pos, s.picture.meas_seen, reckoned(s, body)
        )
        u1, u2, memory, info = self.guidance(obs, memory, s.elapsed, p)
        out = TickOut(
            active,
            body,
            setpoints(active, u1, u2, s.rel_alt, self.altitude),
            memory.mode,
            info,
            partial(changes, s, carry.was_active, active, carry.ever_active),
            partial(self._end, s, active, memory.mode, info),
        )
        return out, Carry(memory, active, carry.ever_active | active)

    def _end(self, s: Snapshot, active: BoolArray, mode: IntArray, info: FleetInfo) -> str | None:
        if s.t + self.dt >= self.duration - 1e-9:
            return "duration"
        if not active.any() and not (s.flying & ~s.terminated).any():
            return "fleet lost"
        if self._gathered(s, active, mode, info):
            return "gathered on the target"
        return None

    def _gathered(self, s: Snapshot, active: BoolArray, mode: IntArray, info: FleetInfo) -> bool:
        """The survivors are on the target: every vehicle that can fly in the network is in
        it (none away on a lost link, a recovery or a bring-up still being tried), their
        centroid within r of the target, one cluster, no one evading. Operators' vehicles do
        not count, nor one not heard of for more than BODY_HORIZON (gone: a dead process, a
        link lost for good), brought up or not."""
        could = ~s.terminated & s.free & (s.pose_age <= BODY_HORIZON)
        if not active.any() or (could & ~active).any() or info.n_clusters != 1:
            return False
        if (mode[active] == FleetMode.EVADING).any():
            return False
        centroid = s.pose[active, :2].mean(axis=0)
        return float(norm(centroid - s.picture.target)) <= self.params.spacing.r


def changes(
    s: Snapshot, was_active: BoolArray, active: BoolArray, ever_active: BoolArray
) -> tuple[Change, ...]:
    """Who left the network this tick (and why) and who rejoined it."""
    out: list[Change] = []
    for i in np.flatnonzero(was_active & ~active).tolist():
        if s.terminated[i]:
            why = "flight terminated"
        elif not s.free[i]:
            why = "operator"
        else:
            why = "link, OFFBOARD or arming lost"
        kind: EventKind = "inactivated" if s.terminated[i] else "left_network"
        out.append(Change(i, f"left the network ({why})", kind, gcs.WARNING))
    joined = np.flatnonzero(active & ~was_active & ever_active).tolist()
    out.extend(Change(i, "rejoined the network", "rejoined_network") for i in joined)
    return tuple(out)
