"""The vehicle's own inner loops: SET_POSITION_TARGET_LOCAL_NED decoded into the unicycle's
(u1, u2) and climb, and the command each flight mode flies. Pure functions of numbers and state.

Sign convention: MAVLink yaw rate is clockwise seen from above (NED z down); the world heading
is counter-clockwise, so u2 = -yaw_rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from sim_autopilot.frames import Pose
from sim_autopilot.px4 import Frame, LandedState, Mode
from sim_autopilot.state import VehicleState, param
from swarmd.geodesy import heading_of, wrap

K_HEADING = 2.0  # 1/s: yaw rate per radian of heading error (LOCAL_NED velocity, RTL)
K_ALT = 1.0  # 1/s: climb rate per metre of altitude error (takeoff)
ARRIVED = 1.0  # m: horizontal distance at which return-to-launch starts descending

# SET_POSITION_TARGET type_mask bits (POSITION_TARGET_TYPEMASK): 1 = ignore the field.
POS_BITS = 0b111
VEL_BITS = 0b111 << 3
ACC_BITS = 0b111 << 6
YAW_BIT = 1 << 10
YAW_RATE_BIT = 1 << 11
VELOCITY_YAW_RATE = 0x05C7  # 1479: what MAVSDK Offboard.set_velocity_body sends


@dataclass(frozen=True, slots=True)
class Command:
    """What the plant flies this instant: forward speed, turn rate (ccw), climb rate."""

    u1: float
    u2: float
    climb: float


STOP = Command(0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Target:
    """The fields of a SET_POSITION_TARGET_LOCAL_NED that matter here."""

    frame: int
    type_mask: int
    vx: float
    vy: float
    vz: float
    yaw: float
    yaw_rate: float


@dataclass(frozen=True, slots=True)
class Decoded:
    """A setpoint turned into a Command, or the reason it was rejected."""

    command: Command | None
    reason: str = ""
    clamped: bool = False
    lateral: bool = False  # a body-frame vy was dropped


@dataclass(frozen=True, slots=True)
class Limits:
    """The vehicle's limits, from its parameters."""

    speed: float  # MPC_XY_VEL_MAX
    yaw_rate: float  # MC_YAWRATE_MAX, rad/s
    up: float  # MPC_Z_VEL_MAX_UP
    down: float  # MPC_Z_VEL_MAX_DN


def limits(state: VehicleState) -> Limits:
    return Limits(
        param(state, "MPC_XY_VEL_MAX"),
        math.radians(param(state, "MC_YAWRATE_MAX")),
        param(state, "MPC_Z_VEL_MAX_UP"),
        param(state, "MPC_Z_VEL_MAX_DN"),
    )


def _clamp(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


def decode(t: Target, heading: float, lim: Limits) -> Decoded:
    """Velocity setpoints only (PX4's position and acceleration forms are not flown by this
    unicycle and are rejected). If any velocity-ignore bit is set the whole velocity is ignored,
    as in PX4, which leaves at most a yaw or yaw-rate setpoint: invalid on its own.

    BODY_NED: u1 = vx, u2 = -yaw_rate; vy is dropped (counted), never flown sideways.
    LOCAL_NED: u1 = the velocity's projection on the heading; u2 = -yaw_rate if given, else
    K_HEADING times the error to the yaw if given, else to the velocity's direction.
    """
    if t.frame not in (Frame.LOCAL_NED, Frame.BODY_NED):
        return Decoded(None, f"frame {t.frame} not supported")
    if t.type_mask & POS_BITS != POS_BITS or t.type_mask & ACC_BITS != ACC_BITS:
        return Decoded(None, "position and acceleration setpoints not supported")
    if t.type_mask & VEL_BITS:
        return Decoded(None, "no velocity: a yaw or yaw-rate only setpoint is invalid")
    use_rate = not t.type_mask & YAW_RATE_BIT
    use_yaw = not t.type_mask & YAW_BIT and not use_rate
    used = [t.vx, t.vy, t.vz] + [t.yaw_rate] * use_rate + [t.yaw] * use_yaw
    if not all(math.isfinite(v) for v in used):
        return Decoded(None, "non-finite value")
    lateral = False
    if t.frame == Frame.BODY_NED:
        u1 = t.vx
        lateral = abs(t.vy) > 1e-3
        turn = 0.0
    else:  # LOCAL_NED: vx north, vy east
        u1 = t.vy * math.cos(heading) + t.vx * math.sin(heading)
        speed = math.hypot(t.vx, t.vy)
        turn = K_HEADING * wrap(math.atan2(t.vx, t.vy) - heading) if speed > 1e-3 else 0.0
    if use_rate:
        turn = -t.yaw_rate
    elif use_yaw:
        turn = K_HEADING * wrap(heading_of(t.yaw) - heading)
    climb = -t.vz
    cmd = Command(
        _clamp(u1, -lim.speed, lim.speed),
        _clamp(turn, -lim.yaw_rate, lim.yaw_rate),
        _clamp(climb, -lim.down, lim.up),
    )
    clamped = (cmd.u1, cmd.climb) != (u1, climb) or (use_rate and cmd.u2 != turn)
    return Decoded(cmd, clamped=clamped, lateral=lateral)


def _toward(state: VehicleState, pose: Pose, speed: float) -> Command:
    """Fly to home along the heading: turn toward it, slow down while pointing away."""
    dx, dy = state.home.x - pose.x, state.home.y - pose.y
    dist = math.hypot(dx, dy)
    lim = limits(state)
    err = wrap(math.atan2(dy, dx) - pose.heading)
    u1 = min(speed, lim.speed, dist) * max(math.cos(err), 0.0)
    return Command(u1, _clamp(K_HEADING * err, -lim.yaw_rate, lim.yaw_rate), 0.0)


def arrived_home(state: VehicleState, pose: Pose) -> bool:
    return math.hypot(state.home.x - pose.x, state.home.y - pose.y) <= ARRIVED


def _takeoff(state: VehicleState, pose: Pose) -> Command:
    climb = _clamp(K_ALT * (state.alt_target - pose.alt), 0.0, param(state, "MPC_Z_VEL_MAX_UP"))
    return Command(0.0, 0.0, climb)


def _land(state: VehicleState, pose: Pose) -> Command:
    if pose.alt <= 0.0:
        return STOP
    return Command(0.0, 0.0, -param(state, "MPC_LAND_SPEED"))


def _rtl(state: VehicleState, pose: Pose) -> Command:
    """Home at the current altitude, then land there."""
    if state.landed is not LandedState.IN_AIR or arrived_home(state, pose):
        return _land(state, pose)
    return _toward(state, pose, param(state, "MPC_XY_CRUISE"))


def _offboard(state: VehicleState, pose: Pose) -> Command:
    del pose
    sp = state.setpoint
    if sp is None or (state.landed is LandedState.ON_GROUND and sp.climb <= 0.0):
        return STOP
    return Command(sp.u1, sp.u2, sp.climb)


_FLY: dict[Mode, Callable[[VehicleState, Pose], Command]] = {
    Mode.AUTO_TAKEOFF: _takeoff,
    Mode.AUTO_LAND: _land,
    Mode.AUTO_RTL: _rtl,
    Mode.OFFBOARD: _offboard,
}


def command(state: VehicleState, pose: Pose) -> Command:
    """The (u1, u2, climb) the vehicle flies now. Disarmed or terminated: nothing. On the ground
    only a climb (takeoff, offboard up) moves it. The hold modes (POSCTL, ALTCTL, MANUAL with no
    stick input, LOITER) keep position and altitude."""
    if not state.armed or state.terminated is not None:
        return STOP
    fly = _FLY.get(state.mode)
    return STOP if fly is None else fly(state, pose)
