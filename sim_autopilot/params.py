"""A small PX4-named parameter set: the vehicle's limits, offboard-loss timeout and action, and
the few parameters QGroundControl's PX4 pages read. Kept small on purpose (QGC downloads every
parameter of every vehicle on connect, qgroundcontrol #10060)."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum


class ParamType(IntEnum):
    """MAV_PARAM_TYPE values used by PX4."""

    INT32 = 6
    REAL32 = 9


class OffboardLossAction(IntEnum):
    """COM_OBL_RC_ACT, as PX4 documents it."""

    POSITION = 0
    ALTITUDE = 1
    MANUAL = 2
    RETURN = 3
    LAND = 4
    HOLD = 5
    TERMINATE = 6
    DISARM = 7


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter: name (<= 16 chars), type, PX4 default, inclusive bounds."""

    name: str
    type: ParamType
    default: float
    lo: float
    hi: float


_I, _F = ParamType.INT32, ParamType.REAL32

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("MAV_SYS_ID", _I, 1, 1, 254),  # takes effect on reboot, as in PX4
    ParamSpec("MAV_TYPE", _I, 2, 0, 43),  # MAV_TYPE_QUADROTOR
    ParamSpec("SYS_AUTOSTART", _I, 10015, 0, 9999999),  # PX4 SITL airframe id
    ParamSpec("COM_RC_IN_MODE", _I, 4, 0, 4),  # 4: stick input disabled (no RC on a sim)
    ParamSpec("COM_OF_LOSS_T", _F, 1.0, 0.0, 60.0),  # s without setpoints -> offboard lost
    ParamSpec("COM_OBL_RC_ACT", _I, 0, 0, 7),  # OffboardLossAction
    ParamSpec("COM_DL_LOSS_T", _I, 10, 5, 300),  # s, data-link loss timeout
    ParamSpec("NAV_DLL_ACT", _I, 0, 0, 6),  # 0: data-link loss failsafe disabled
    ParamSpec("COM_DISARM_LAND", _F, 2.0, -1.0, 20.0),  # s on the ground before auto-disarm
    ParamSpec("MIS_TAKEOFF_ALT", _F, 2.5, 0.0, 80.0),  # m above home when takeoff has no alt
    ParamSpec("MPC_XY_VEL_MAX", _F, 12.0, 0.0, 20.0),  # m/s, the unicycle's |u1| limit
    ParamSpec("MPC_XY_CRUISE", _F, 5.0, 0.0, 20.0),  # m/s, return-to-launch speed
    ParamSpec("MC_YAWRATE_MAX", _F, 200.0, 0.0, 1800.0),  # deg/s, the unicycle's |u2| limit
    ParamSpec("MPC_Z_VEL_MAX_UP", _F, 3.0, 0.5, 8.0),  # m/s climb limit (takeoff, offboard)
    ParamSpec("MPC_Z_VEL_MAX_DN", _F, 1.5, 0.5, 4.0),  # m/s descent limit (offboard)
    ParamSpec("MPC_LAND_SPEED", _F, 0.7, 0.6, 4.0),  # m/s descent when landing
    ParamSpec("RTL_RETURN_ALT", _F, 30.0, 0.0, 150.0),  # m, reported; RTL keeps its altitude
    ParamSpec("BAT1_N_CELLS", _I, 4, 1, 16),
)

INDEX: dict[str, int] = {spec.name: i for i, spec in enumerate(SPECS)}

Values = tuple[float, ...]


def defaults(**overrides: float) -> Values:
    """The parameter values in index order, PX4 defaults unless overridden by name."""
    unknown = set(overrides) - set(INDEX)
    if unknown:
        raise KeyError(f"unknown parameters {sorted(unknown)}")
    return tuple(float(overrides.get(s.name, s.default)) for s in SPECS)


def get(values: Values, name: str) -> float:
    """The value of parameter `name`."""
    return values[INDEX[name]]


def accepts(spec: ParamSpec, value: float) -> bool:
    """Whether `value` is legal for `spec`: finite, in bounds, integral for INT32."""
    if not math.isfinite(value) or not spec.lo <= value <= spec.hi:
        return False
    return spec.type is ParamType.REAL32 or value == int(value)


def with_value(values: Values, name: str, value: float) -> Values:
    """Values with `name` set (the caller has checked `accepts`)."""
    i = INDEX[name]
    return (*values[:i], float(value), *values[i + 1 :])


def to_wire(spec: ParamSpec, value: float) -> float:
    """PARAM_VALUE.param_value: REAL32 as is, INT32 bytewise in the float's bits, as PX4 sends
    (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE; QGC and MAVSDK decode it so for PX4)."""
    if spec.type is ParamType.REAL32:
        return float(value)
    return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])


def from_wire(spec: ParamSpec, wire: float) -> float:
    """The value a PARAM_SET carries, decoded the way to_wire encodes it."""
    if spec.type is ParamType.REAL32:
        return float(wire)
    try:
        return float(struct.unpack("<i", struct.pack("<f", wire))[0])
    except (OverflowError, struct.error):
        return math.nan
