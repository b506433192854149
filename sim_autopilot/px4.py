"""PX4's MAVLink identity: custom-mode encoding, base-mode bits, MAV enums used by the vehicle.

Values are PX4's (`src/modules/commander/px4_custom_mode.h`) and MAVLink common.xml's; they are
spelled out here as typed enums so the pure modules never touch the untyped pymavlink dialect
(a unit test checks them against pymavlink).
"""

from __future__ import annotations

from enum import IntEnum, IntFlag


class MainMode(IntEnum):
    """PX4_CUSTOM_MAIN_MODE_*."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO_*."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


def encode(main: int, sub: int = 0) -> int:
    """PX4 custom_mode: main_mode in byte 2, sub_mode in byte 3."""
    return (main & 0xFF) << 16 | (sub & 0xFF) << 24


def decode(custom_mode: int) -> tuple[int, int]:
    """(main_mode, sub_mode) of a PX4 custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


class Mode(IntEnum):
    """The flight modes this vehicle flies, valued as their PX4 custom_mode."""

    MANUAL = encode(MainMode.MANUAL)
    ALTCTL = encode(MainMode.ALTCTL)
    POSCTL = encode(MainMode.POSCTL)  # 196608
    OFFBOARD = encode(MainMode.OFFBOARD)  # 393216
    AUTO_TAKEOFF = encode(MainMode.AUTO, AutoSubMode.TAKEOFF)  # 33816576
    AUTO_LOITER = encode(MainMode.AUTO, AutoSubMode.LOITER)  # 50593792
    AUTO_RTL = encode(MainMode.AUTO, AutoSubMode.RTL)  # 84148224
    AUTO_LAND = encode(MainMode.AUTO, AutoSubMode.LAND)  # 100925440


def mode_of(main: int, sub: int) -> Mode | None:
    """The Mode a (main, sub) pair names, or None if this vehicle does not fly it."""
    if main != MainMode.AUTO:
        sub = 0  # PX4 ignores the sub mode outside AUTO
    try:
        return Mode(encode(main, sub))
    except ValueError:
        return None


class ModeFlag(IntFlag):
    """MAV_MODE_FLAG (HEARTBEAT.base_mode)."""

    CUSTOM_MODE_ENABLED = 1
    TEST_ENABLED = 2
    AUTO_ENABLED = 4
    GUIDED_ENABLED = 8
    STABILIZE_ENABLED = 16
    HIL_ENABLED = 32
    MANUAL_INPUT_ENABLED = 64
    SAFETY_ARMED = 128


_MANUAL_FLAGS = ModeFlag.MANUAL_INPUT_ENABLED | ModeFlag.STABILIZE_ENABLED
_AUTO_FLAGS = ModeFlag.AUTO_ENABLED | ModeFlag.GUIDED_ENABLED | ModeFlag.STABILIZE_ENABLED


def base_mode(mode: Mode, armed: bool) -> int:
    """HEARTBEAT.base_mode as PX4 fills it (`get_mavlink_mode_state`, multicopter)."""
    flags = ModeFlag.CUSTOM_MODE_ENABLED
    flags |= _MANUAL_FLAGS if mode in (Mode.MANUAL, Mode.ALTCTL, Mode.POSCTL) else _AUTO_FLAGS
    if armed:
        flags |= ModeFlag.SAFETY_ARMED
    return int(flags)


MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
MAV_COMP_ID_AUTOPILOT1 = 1
MAVLINK_VERSION = 3  # HEARTBEAT.mavlink_version as every MAVLink 2 stack sends it


class MavState(IntEnum):
    """MAV_STATE (HEARTBEAT.system_status)."""

    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5
    FLIGHT_TERMINATION = 8


class LandedState(IntEnum):
    """MAV_LANDED_STATE (EXTENDED_SYS_STATE.landed_state)."""

    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class Result(IntEnum):
    """MAV_RESULT (COMMAND_ACK.result)."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class Cmd(IntEnum):
    """The MAV_CMD ids this vehicle implements."""

    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_SET_MODE = 176
    COMPONENT_ARM_DISARM = 400
    GET_MESSAGE_INTERVAL = 510
    SET_MESSAGE_INTERVAL = 511
    REQUEST_MESSAGE = 512
    REQUEST_AUTOPILOT_CAPABILITIES = 520


FORCE_DISARM_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: disarm even in the air


class Frame(IntEnum):
    """MAV_FRAME values PX4 accepts for SET_POSITION_TARGET_LOCAL_NED."""

    LOCAL_NED = 1
    BODY_NED = 8


class Severity(IntEnum):
    """MAV_SEVERITY (STATUSTEXT.severity); 0-3 pop up in QGC."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


class Capability(IntFlag):
    """MAV_PROTOCOL_CAPABILITY bits this vehicle declares in AUTOPILOT_VERSION."""

    MISSION_INT = 4
    COMMAND_INT = 8
    PARAM_ENCODE_BYTEWISE = 16
    SET_POSITION_TARGET_LOCAL_NED = 128
    MAVLINK2 = 8192


CAPABILITIES = int(
    Capability.MISSION_INT
    | Capability.COMMAND_INT
    | Capability.PARAM_ENCODE_BYTEWISE
    | Capability.SET_POSITION_TARGET_LOCAL_NED
    | Capability.MAVLINK2
)

# PX4 version word: major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_OFFICIAL (255).
FLIGHT_SW_VERSION = 1 << 24 | 15 << 16 | 0 << 8 | 255


class Sensor(IntFlag):
    """MAV_SYS_STATUS_SENSOR bits reported in SYS_STATUS."""

    GYRO = 1
    ACCEL = 2
    MAG = 4
    ABSOLUTE_PRESSURE = 8
    GPS = 32
    ANGULAR_RATE_CONTROL = 1024
    ATTITUDE_STABILIZATION = 2048
    YAW_POSITION = 4096
    Z_ALTITUDE_CONTROL = 8192
    XY_POSITION_CONTROL = 16384
    MOTOR_OUTPUTS = 32768
    AHRS = 2097152
    BATTERY = 33554432
    PREARM_CHECK = 268435456


SENSORS = int(
    Sensor.GYRO
    | Sensor.ACCEL
    | Sensor.MAG
    | Sensor.ABSOLUTE_PRESSURE
    | Sensor.GPS
    | Sensor.ANGULAR_RATE_CONTROL
    | Sensor.ATTITUDE_STABILIZATION
    | Sensor.YAW_POSITION
    | Sensor.Z_ALTITUDE_CONTROL
    | Sensor.XY_POSITION_CONTROL
    | Sensor.MOTOR_OUTPUTS
    | Sensor.AHRS
    | Sensor.BATTERY
    | Sensor.PREARM_CHECK
)

MISSION_TYPES = (0, 1, 2)  # MAV_MISSION_TYPE: MISSION, FENCE, RALLY
MAV_MISSION_ACCEPTED = 0
MAV_MISSION_UNSUPPORTED = 3
