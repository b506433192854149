"""The simulated vehicle's state: one immutable value, replaced (never mutated) by the pure
functions of vehicle.py, control.py and telemetry.py."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from sim_autopilot import params
from sim_autopilot.frames import Origin, Pose
from sim_autopilot.px4 import LandedState, Mode

SETPOINT_HISTORY = 3  # timestamps kept to judge the stream rate


@dataclass(frozen=True, slots=True)
class Setpoint:
    """The newest accepted setpoint, already in unicycle terms (u1 m/s, u2 rad/s ccw, climb
    m/s up), clamped to the limits."""

    t: float
    u1: float
    u2: float
    climb: float


@dataclass(frozen=True, slots=True)
class Counters:
    """Things dropped, rejected or ignored; reported in the process's stats."""

    parse_errors: int = 0
    bad_signatures: int = 0  # with signing on: unsigned, wrongly signed or replayed frames
    unknown_messages: int = 0
    other_target: int = 0  # addressed to another system or component
    rejected_setpoints: int = 0  # frame or type_mask PX4 rejects, non-finite values
    clamped_setpoints: int = 0
    lateral_ignored: int = 0  # body-frame vy != 0: a unicycle cannot fly sideways
    ignored_setpoints: int = 0  # while terminated
    rejected_params: int = 0  # unknown name, wrong type or out-of-range value
    unsupported_commands: int = 0
    refused_commands: int = 0  # TEMPORARILY_REJECTED / DENIED


def bump(counters: Counters, name: str, by: int = 1) -> Counters:
    """Counters with `name` increased."""
    return replace(counters, **{name: getattr(counters, name) + by})


@dataclass(frozen=True, slots=True)
class Home:
    """The home position, world frame (x east, y north, metres above the origin)."""

    x: float
    y: float
    alt: float


def _empty() -> Mapping[int, float]:
    return MappingProxyType({})


@dataclass(frozen=True, slots=True)
class VehicleState:
    """One vehicle. `intervals` holds the SET_MESSAGE_INTERVAL overrides (seconds, -1 off),
    `next_due` the streaming schedule; both are read-only mappings, replaced on change."""

    sysid: int
    origin: Origin
    home: Home
    boot_time: float
    params: params.Values
    armed: bool = False
    mode: Mode = Mode.POSCTL
    landed: LandedState = LandedState.ON_GROUND
    landed_since: float | None = None  # when it touched down (auto-disarm clock)
    alt_target: float = 0.0  # takeoff altitude above the origin, metres
    setpoint: Setpoint | None = None
    setpoint_times: tuple[float, ...] = ()
    intervals: Mapping[int, float] = field(default_factory=_empty)
    next_due: Mapping[int, float] = field(default_factory=_empty)
    counters: Counters = Counters()
    unknown_types: frozenset[str] = frozenset()
    terminated: str | None = None  # why, once inactivated


def initial(sysid: int, origin: Origin, pose: Pose, now: float, **overrides: float) -> VehicleState:
    """A disarmed vehicle on the ground at `pose`, home there, booted at `now`."""
    if not 1 <= sysid <= 254:
        raise ValueError(f"The 'sysid' of a vehicle must be an int in [1, 254]. Got {sysid}.")
    values = params.defaults(MAV_SYS_ID=sysid, **overrides)
    landed = LandedState.ON_GROUND if pose.alt <= 0.0 else LandedState.IN_AIR
    return VehicleState(
        sysid=sysid,
        origin=origin,
        home=Home(pose.x, pose.y, 0.0),
        boot_time=now,
        params=values,
        landed=landed,
        alt_target=pose.alt,
        mode=Mode.POSCTL if landed is LandedState.ON_GROUND else Mode.AUTO_LOITER,
        armed=landed is LandedState.IN_AIR,
    )


def param(state: VehicleState, name: str) -> float:
    """The current value of parameter `name`."""
    return params.get(state.params, name)


def with_mapping(m: Mapping[int, float], key: int, value: float) -> Mapping[int, float]:
    """A new read-only mapping with `key` set."""
    return MappingProxyType({**m, key: value})
