"""COMMAND_LONG / COMMAND_INT: one handler per MAV_CMD, each returning the new state, the
MAV_RESULT for the COMMAND_ACK and any message to send after it. Mode switches live here too:
DO_SET_MODE, the SET_MODE message and the failsafe share them."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

from sim_autopilot import px4, telemetry
from sim_autopilot.frames import Pose
from sim_autopilot.px4 import Cmd, LandedState, Mode, Result
from sim_autopilot.state import Home, VehicleState, param
from swarmd import mavlink as mav

STREAM_RATE_HZ = 2.0  # OFFBOARD needs setpoints faster than this (PX4 docs)
GLOBAL_RELATIVE_FRAMES = (3, 6)  # MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT): z above home
NOT_REQUESTABLE = (435, 397, 300)  # AVAILABLE_MODES, COMPONENT_METADATA, PROTOCOL_VERSION


@dataclass(frozen=True, slots=True)
class CommandIn:
    """A COMMAND_LONG or COMMAND_INT, reduced to the command id and params 1-7."""

    command: int
    p: tuple[float, float, float, float, float, float, float]


def as_int(v: float) -> int:
    """A command param as an int; -1 for NaN or infinity (never a valid id or mode)."""
    return int(v) if math.isfinite(v) else -1


Outcome = tuple[VehicleState, Result, list[mav.Message]]
CommandHandler = Callable[[VehicleState, CommandIn, float, Pose], Outcome]


def streaming(state: VehicleState, now: float) -> bool:
    """Setpoints are streaming: the newest within COM_OF_LOSS_T and, once there are several,
    the recent ones > 2 Hz. One fresh setpoint is enough to enter OFFBOARD, as in PX4, whose
    commander checks only the freshness of the offboard setpoint: MAVSDK's Offboard.start()
    sends one setpoint and switches mode at once, then keeps the stream going."""
    times = state.setpoint_times
    if not times or now - times[-1] > param(state, "COM_OF_LOSS_T"):
        return False
    if len(times) == 1:
        return True
    return (times[-1] - times[0]) / (len(times) - 1) < 1.0 / STREAM_RATE_HZ


def enter(state: VehicleState, mode: Mode) -> VehicleState:
    """The vehicle in `mode`, no questions asked (checks are switch_mode's)."""
    landed = state.landed
    if mode is Mode.AUTO_TAKEOFF:
        if landed is LandedState.ON_GROUND:
            landed = LandedState.TAKEOFF
    elif mode is Mode.AUTO_LAND:
        if landed is not LandedState.ON_GROUND:
            landed = LandedState.LANDING
    elif mode is not Mode.AUTO_RTL and landed in (LandedState.TAKEOFF, LandedState.LANDING):
        landed = LandedState.IN_AIR  # hold where it is
    return replace(state, mode=mode, landed=landed)


def switch_mode(state: VehicleState, mode: Mode, now: float) -> VehicleState | None:
    """The vehicle in `mode`, or None if PX4 would refuse the switch now. Takeoff by mode
    switch climbs MIS_TAKEOFF_ALT above home."""
    if state.terminated is not None:
        return None
    if mode is Mode.OFFBOARD and not streaming(state, now):
        return None
    if mode is Mode.AUTO_TAKEOFF:
        if not state.armed:
            return None
        state = replace(state, alt_target=state.home.alt + param(state, "MIS_TAKEOFF_ALT"))
    return enter(state, mode)


def _arm(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
    del now
    if c.p[0] == 1.0:
        if state.terminated is not None:
            return state, Result.DENIED, []
        if state.armed:
            return state, Result.ACCEPTED, []
        ground = state.landed is LandedState.ON_GROUND
        home = Home(pose.x, pose.y, 0.0 if ground else state.home.alt)
        return replace(state, armed=True, home=home, landed_since=None), Result.ACCEPTED, []
    if c.p[0] == 0.0:
        ground = state.landed is LandedState.ON_GROUND
        if state.armed and not ground and c.p[1] != px4.FORCE_DISARM_MAGIC:
            return state, Result.TEMPORARILY_REJECTED, []
        return replace(state, armed=False), Result.ACCEPTED, []
    return state, Result.DENIED, []


def _takeoff(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
    """To param7 (AMSL); NaN, or not above home, means MIS_TAKEOFF_ALT above home."""
    if not state.armed or state.terminated is not None:
        return state, Result.TEMPORARILY_REJECTED, []
    target = c.p[6] - state.origin.alt
    if math.isnan(target) or target <= state.home.alt:
        target = state.home.alt + param(state, "MIS_TAKEOFF_ALT")
    del now, pose
    return enter(replace(state, alt_target=target), Mode.AUTO_TAKEOFF), Result.ACCEPTED, []


def _to_mode(mode: Mode) -> CommandHandler:
    def handler(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
        del c, pose
        new = switch_mode(state, mode, now)
        if new is None:
            return state, Result.TEMPORARILY_REJECTED, []
        return new, Result.ACCEPTED, []

    return handler


def _set_mode(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
    """DO_SET_MODE: p1 base mode (custom bit required), p2 PX4 main mode, p3 sub mode."""
    if not as_int(c.p[0]) & px4.ModeFlag.CUSTOM_MODE_ENABLED:
        return state, Result.UNSUPPORTED, []
    del pose
    mode = px4.mode_of(as_int(c.p[1]), as_int(c.p[2]))
    new = None if mode is None else switch_mode(state, mode, now)
    if new is None:
        return state, Result.TEMPORARILY_REJECTED, []
    return new, Result.ACCEPTED, []


def _set_interval(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
    """SET_MESSAGE_INTERVAL: p1 message id, p2 interval in us (-1 off, 0 default)."""
    del pose
    msgid, us = as_int(c.p[0]), c.p[1]
    if msgid not in telemetry.BUILDERS or msgid == telemetry.AUTOPILOT_VERSION:
        return state, Result.UNSUPPORTED, []
    if not math.isfinite(us) or us < -1.0:
        return state, Result.DENIED, []
    seconds = -1.0 if us == -1.0 else us / 1e6
    return telemetry.reschedule(state, msgid, seconds, now), Result.ACCEPTED, []


def _get_interval(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
    """GET_MESSAGE_INTERVAL: MESSAGE_INTERVAL in us, -1 off, 0 not available."""
    del now, pose
    msgid = as_int(c.p[0])
    period = telemetry.interval(state, msgid)
    if msgid not in telemetry.BUILDERS or msgid == telemetry.AUTOPILOT_VERSION:
        us = 0
    else:
        us = -1 if period <= 0.0 else round(period * 1e6)
    reply = mav.build("MESSAGE_INTERVAL", message_id=msgid, interval_us=us)
    return state, Result.ACCEPTED, [reply]


def _request_message(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
    """REQUEST_MESSAGE: anything this vehicle builds is sent once after the ack."""
    msgid = as_int(c.p[0])
    if msgid in NOT_REQUESTABLE or msgid not in telemetry.BUILDERS:
        return state, Result.UNSUPPORTED, []
    return state, Result.ACCEPTED, [telemetry.build(msgid, state, pose, now)]


def _capabilities(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
    """The legacy REQUEST_AUTOPILOT_CAPABILITIES (MAVSDK): AUTOPILOT_VERSION after the ack."""
    del c
    return state, Result.ACCEPTED, [telemetry.autopilot_version(state, pose, now)]


COMMANDS: Mapping[int, CommandHandler] = MappingProxyType(
    {
        Cmd.COMPONENT_ARM_DISARM: _arm,
        Cmd.NAV_TAKEOFF: _takeoff,
        Cmd.NAV_LAND: _to_mode(Mode.AUTO_LAND),
        Cmd.NAV_RETURN_TO_LAUNCH: _to_mode(Mode.AUTO_RTL),
        Cmd.DO_SET_MODE: _set_mode,
        Cmd.SET_MESSAGE_INTERVAL: _set_interval,
        Cmd.GET_MESSAGE_INTERVAL: _get_interval,
        Cmd.REQUEST_MESSAGE: _request_message,
        Cmd.REQUEST_AUTOPILOT_CAPABILITIES: _capabilities,
    }
)


def run(state: VehicleState, c: CommandIn, now: float, pose: Pose) -> Outcome:
    """The outcome of command `c`; UNSUPPORTED for any command not in COMMANDS."""
    handler = COMMANDS.get(c.command)
    if handler is None:
        return state, Result.UNSUPPORTED, []
    return handler(state, c, now, pose)
