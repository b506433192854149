"""What swarmd says to a PX4 flight controller, as data: pure builders of the messages it sends
and the PX4 flight-mode encoding it reads back from HEARTBEAT.custom_mode."""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarmd import mavlink as mav

AUTOPILOT = 1  # MAV_COMP_ID_AUTOPILOT1: the component that flies
GCS_TYPE = mav.const("MAV_TYPE_GCS")
NO_AUTOPILOT = mav.const("MAV_AUTOPILOT_INVALID")
ARMED_FLAG = mav.const("MAV_MODE_FLAG_SAFETY_ARMED")
CUSTOM_MODE_FLAG = mav.const("MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
FLIGHT_TERMINATION = mav.const("MAV_STATE_FLIGHT_TERMINATION")
ON_GROUND = mav.const("MAV_LANDED_STATE_ON_GROUND")
BODY_NED = mav.BODY_NED

CMD_ARM = mav.const("MAV_CMD_COMPONENT_ARM_DISARM")
CMD_TAKEOFF = mav.const("MAV_CMD_NAV_TAKEOFF")
CMD_LAND = mav.const("MAV_CMD_NAV_LAND")
CMD_SET_MODE = mav.const("MAV_CMD_DO_SET_MODE")
CMD_SET_INTERVAL = mav.const("MAV_CMD_SET_MESSAGE_INTERVAL")

RESULT_ACCEPTED = mav.const("MAV_RESULT_ACCEPTED")
RESULT_TEMPORARILY_REJECTED = mav.const("MAV_RESULT_TEMPORARILY_REJECTED")
RESULT_IN_PROGRESS = mav.const("MAV_RESULT_IN_PROGRESS")

# SET_POSITION_TARGET type_mask: ignore position, acceleration and yaw; use velocity and yaw
# rate (what MAVSDK's Offboard.set_velocity_body sends).
VELOCITY_YAW_RATE = mav.VELOCITY_YAW_RATE


def px4_mode(main: int, sub: int = 0) -> int:
    """PX4's custom_mode: main mode in byte 2, sub mode in byte 3 (px4_custom_mode.h)."""
    return (main << 16) | (sub << 24)


OFFBOARD = px4_mode(6)
POSCTL = px4_mode(3)
HOLD = px4_mode(4, 3)  # AUTO.LOITER: PX4's "Hold"
LAND = px4_mode(4, 6)  # AUTO.LAND
MODE_NAMES = {
    px4_mode(1): "MANUAL",
    px4_mode(2): "ALTCTL",
    POSCTL: "POSCTL",
    px4_mode(4, 2): "TAKEOFF",
    HOLD: "HOLD",
    px4_mode(4, 4): "MISSION",
    px4_mode(4, 5): "RTL",
    LAND: "LAND",
    OFFBOARD: "OFFBOARD",
    px4_mode(7): "STABILIZED",
}


def mode_name(custom_mode: int) -> str:
    """A PX4 custom_mode as the name QGroundControl shows, or its hex value."""
    return MODE_NAMES.get(custom_mode, f"0x{custom_mode:08x}")


@dataclass(frozen=True, slots=True)
class Command:
    """A COMMAND_LONG to send and await: its id and params 1-7, and what to call it."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    label: str


def _command(command: int, label: str, *params: float) -> Command:
    p = (*params, *([0.0] * (7 - len(params))))
    return Command(command, (p[0], p[1], p[2], p[3], p[4], p[5], p[6]), label)


def arm() -> Command:
    return _command(CMD_ARM, "ARM", 1.0)


def takeoff(altitude_amsl: float) -> Command:
    """Take off to `altitude_amsl` (param 7); pitch, yaw and position left to the vehicle."""
    nan = math.nan
    return _command(CMD_TAKEOFF, "TAKEOFF", nan, 0.0, 0.0, nan, nan, nan, altitude_amsl)


def return_to_launch() -> Command:
    return _command(mav.const("MAV_CMD_NAV_RETURN_TO_LAUNCH"), "RETURN_TO_LAUNCH")


def land() -> Command:
    nan = math.nan
    return _command(CMD_LAND, "LAND", 0.0, 0.0, 0.0, nan, nan, nan, nan)


def set_mode(custom_mode: int) -> Command:
    """DO_SET_MODE with PX4's main and sub mode in params 2 and 3."""
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    return _command(CMD_SET_MODE, f"set mode {mode_name(custom_mode)}", CUSTOM_MODE_FLAG, main, sub)


def message_interval(msgid: int, hz: float) -> Command:
    return _command(CMD_SET_INTERVAL, f"SET_MESSAGE_INTERVAL {msgid}", msgid, 1e6 / hz)


def command_long(cmd: Command, sysid: int, confirmation: int) -> mav.Message:
    """The COMMAND_LONG of `cmd` to the autopilot of `sysid`; `confirmation` counts retries."""
    p = cmd.params
    return mav.build(
        "COMMAND_LONG",
        target_system=sysid,
        target_component=AUTOPILOT,
        command=cmd.command,
        confirmation=confirmation,
        param1=p[0],
        param2=p[1],
        param3=p[2],
        param4=p[3],
        param5=p[4],
        param6=p[5],
        param7=p[6],
    )


velocity_setpoint = mav.velocity_setpoint  # the frame the tick batches (Codec)


def heartbeat(flying: bool = False) -> mav.Message:
    """swarmd's own HEARTBEAT: an onboard-computer-like controller, not an autopilot;
    MAV_STATE_ACTIVE while its mission flies (from the first tick), MAV_STATE_STANDBY else.
    Under lockstep the world's mission clock starts with it (sim_autopilot.lockstep)."""
    status = mav.const("MAV_STATE_ACTIVE" if flying else "MAV_STATE_STANDBY")
    return mav.build(
        "HEARTBEAT",
        type=mav.const("MAV_TYPE_ONBOARD_CONTROLLER"),
        autopilot=NO_AUTOPILOT,
        base_mode=0,
        custom_mode=0,
        system_status=status,
        mavlink_version=3,
    )
