"""Telemetry as data: pure builders of the messages a PX4 vehicle streams, and the schedule.

Default rates are PX4's for a MAVLink link in "Normal" mode (the GCS link, `mavlink_main.cpp`
`configure_streams_to_default`): GLOBAL_POSITION_INT 5 Hz, ATTITUDE 15 Hz, VFR_HUD 4 Hz,
SYS_STATUS, EXTENDED_SYS_STATE, GPS_RAW_INT and LOCAL_POSITION_NED 1 Hz, HOME_POSITION and
BATTERY_STATUS 0.5 Hz; HEARTBEAT 1 Hz. SET_MESSAGE_INTERVAL changes them per vehicle.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from types import MappingProxyType

from sim_autopilot import px4
from sim_autopilot.control import Command, command
from sim_autopilot.frames import Pose, geodetic, geodetic_of, ned
from sim_autopilot.state import VehicleState, param, with_mapping
from swarmd import mavlink as mav
from swarmd.clock import SAME_INSTANT
from swarmd.geodesy import to_e7, yaw_of

HEARTBEAT = 0
SYS_STATUS = 1
GPS_RAW_INT = 24
ATTITUDE = 30
LOCAL_POSITION_NED = 32
GLOBAL_POSITION_INT = 33
VFR_HUD = 74
BATTERY_STATUS = 147
AUTOPILOT_VERSION = 148
HOME_POSITION = 242
EXTENDED_SYS_STATE = 245

DEFAULT_INTERVALS: Mapping[int, float] = MappingProxyType(
    {
        HEARTBEAT: 1.0,
        SYS_STATUS: 1.0,
        EXTENDED_SYS_STATE: 1.0,
        GLOBAL_POSITION_INT: 1 / 5,
        ATTITUDE: 1 / 15,
        LOCAL_POSITION_NED: 1.0,
        GPS_RAW_INT: 1.0,
        VFR_HUD: 1 / 4,
        HOME_POSITION: 2.0,
        BATTERY_STATUS: 2.0,
    }
)

CELL_VOLTS = 4.0  # a healthy, steady battery: the paper's model has no energy budget
BATTERY_PERCENT = 90


def interval(state: VehicleState, msgid: int) -> float:
    """Seconds between frames of stream `msgid`; <= 0 means off."""
    return state.intervals.get(msgid, DEFAULT_INTERVALS.get(msgid, -1.0))


def due(state: VehicleState, now: float) -> tuple[VehicleState, tuple[int, ...]]:
    """Which streams to send now, and the schedule advanced. A late tick sends each stream once
    and re-anchors it rather than bursting to catch up."""
    out: list[int] = []
    nxt = dict(state.next_due)
    for msgid in {**DEFAULT_INTERVALS, **state.intervals}:
        period = interval(state, msgid)
        if period <= 0.0:
            continue
        t = nxt.get(msgid, now)
        if now >= t - SAME_INSTANT:  # a stepped clock's k * dt against a sum of periods
            out.append(msgid)
            nxt[msgid] = t + period if now - t < period else now + period
    if not out:
        return state, ()
    return replace(state, next_due=MappingProxyType(nxt)), tuple(sorted(out))


def reschedule(state: VehicleState, msgid: int, seconds: float, now: float) -> VehicleState:
    """The interval of `msgid` set (seconds; -1 off; 0 back to default), sent again at once."""
    intervals = dict(state.intervals)
    if seconds == 0.0:
        intervals.pop(msgid, None)
    else:
        intervals[msgid] = seconds
    return replace(
        state,
        intervals=MappingProxyType(intervals),
        next_due=with_mapping(state.next_due, msgid, now),
    )


def _boot_ms(state: VehicleState, now: float) -> int:
    """Milliseconds since boot, to the nearest (a stepped clock's k * dt is 14699.99... ms at
    step 147 of 0.1 s: truncated, the step would read as a millisecond early)."""
    return round((now - state.boot_time) * 1000.0) & 0xFFFFFFFF


def _cdeg(yaw: float) -> int:
    return round(math.degrees(yaw) * 100) % 36000


def _velocity(state: VehicleState, pose: Pose) -> tuple[Command, float, float]:
    cmd = command(state, pose)
    return cmd, cmd.u1 * math.cos(pose.heading), cmd.u1 * math.sin(pose.heading)


def heartbeat(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    del pose, now
    return heartbeat_of(state)


def heartbeat_of(state: VehicleState) -> mav.Message:
    """The vehicle's HEARTBEAT: its type, mode, arming and status."""
    if state.terminated is not None:
        status = px4.MavState.FLIGHT_TERMINATION
    else:
        status = px4.MavState.ACTIVE if state.armed else px4.MavState.STANDBY
    return mav.build(
        "HEARTBEAT",
        type=int(param(state, "MAV_TYPE")),
        autopilot=px4.MAV_AUTOPILOT_PX4,
        base_mode=px4.base_mode(state.mode, state.armed),
        custom_mode=int(state.mode),
        system_status=int(status),
        mavlink_version=px4.MAVLINK_VERSION,
    )


def sys_status(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    del pose, now
    cells = int(param(state, "BAT1_N_CELLS"))
    return mav.build(
        "SYS_STATUS",
        onboard_control_sensors_present=px4.SENSORS,
        onboard_control_sensors_enabled=px4.SENSORS,
        onboard_control_sensors_health=px4.SENSORS,
        load=200,  # 20 %
        voltage_battery=int(cells * CELL_VOLTS * 1000),
        current_battery=-1,
        battery_remaining=BATTERY_PERCENT,
        drop_rate_comm=0,
        errors_comm=0,
        errors_count1=0,
        errors_count2=0,
        errors_count3=0,
        errors_count4=0,
    )


def battery_status(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    del pose, now
    cells = int(param(state, "BAT1_N_CELLS"))
    volts = [int(CELL_VOLTS * 1000)] * min(cells, 10) + [65535] * (10 - min(cells, 10))
    return mav.build(
        "BATTERY_STATUS",
        id=0,
        battery_function=1,  # MAV_BATTERY_FUNCTION_ALL
        type=1,  # MAV_BATTERY_TYPE_LIPO
        temperature=32767,  # unknown
        voltages=volts,
        current_battery=-1,
        current_consumed=-1,
        energy_consumed=-1,
        battery_remaining=BATTERY_PERCENT,
        charge_state=1,  # MAV_BATTERY_CHARGE_STATE_OK
    )


def global_position_int(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    lat, lon, amsl = geodetic_of(state.origin, pose)
    cmd, ve, vn = _velocity(state, pose)
    return mav.build(
        "GLOBAL_POSITION_INT",
        time_boot_ms=_boot_ms(state, now),
        lat=to_e7(lat),
        lon=to_e7(lon),
        alt=round(amsl * 1000),
        relative_alt=round((pose.alt - state.home.alt) * 1000),
        vx=round(vn * 100),
        vy=round(ve * 100),
        vz=round(-cmd.climb * 100),
        hdg=_cdeg(yaw_of(pose.heading)),
    )


def gps_raw_int(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    lat, lon, amsl = geodetic_of(state.origin, pose)
    cmd, _, _ = _velocity(state, pose)
    return mav.build(
        "GPS_RAW_INT",
        time_usec=int((now - state.boot_time) * 1e6),
        fix_type=3,  # GPS_FIX_TYPE_3D_FIX
        lat=to_e7(lat),
        lon=to_e7(lon),
        alt=round(amsl * 1000),
        eph=80,  # HDOP 0.8
        epv=120,
        vel=round(abs(cmd.u1) * 100),
        cog=_cdeg(yaw_of(pose.heading)),
        satellites_visible=14,
        alt_ellipsoid=round(amsl * 1000),
        h_acc=500,  # mm
        v_acc=800,
        vel_acc=200,
    )


def attitude(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    cmd = command(state, pose)
    return mav.build(
        "ATTITUDE",
        time_boot_ms=_boot_ms(state, now),
        roll=0.0,
        pitch=0.0,
        yaw=yaw_of(pose.heading),
        rollspeed=0.0,
        pitchspeed=0.0,
        yawspeed=-cmd.u2,
    )


def local_position_ned(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    n, e, d = ned(pose.x, pose.y, pose.alt)
    cmd, ve, vn = _velocity(state, pose)
    return mav.build(
        "LOCAL_POSITION_NED",
        time_boot_ms=_boot_ms(state, now),
        x=n,
        y=e,
        z=d,
        vx=vn,
        vy=ve,
        vz=-cmd.climb,
    )


def vfr_hud(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    del now
    _, _, amsl = geodetic_of(state.origin, pose)
    cmd = command(state, pose)
    return mav.build(
        "VFR_HUD",
        airspeed=abs(cmd.u1),
        groundspeed=abs(cmd.u1),
        heading=_cdeg(yaw_of(pose.heading)) // 100,
        throttle=50 if state.armed and state.terminated is None else 0,
        alt=amsl,
        climb=cmd.climb,
    )


def home_position(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    del pose
    home = state.home
    lat, lon, amsl = geodetic(state.origin, home.x, home.y, home.alt)
    n, e, d = ned(home.x, home.y, home.alt)
    return mav.build(
        "HOME_POSITION",
        latitude=to_e7(lat),
        longitude=to_e7(lon),
        altitude=round(amsl * 1000),
        x=n,
        y=e,
        z=d,
        q=[1.0, 0.0, 0.0, 0.0],
        approach_x=0.0,
        approach_y=0.0,
        approach_z=0.0,
        time_usec=int((now - state.boot_time) * 1e6),
    )


def extended_sys_state(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    del pose, now
    return mav.build("EXTENDED_SYS_STATE", vtol_state=0, landed_state=int(state.landed))


def autopilot_version(state: VehicleState, pose: Pose, now: float) -> mav.Message:
    del pose, now
    return mav.build(
        "AUTOPILOT_VERSION",
        capabilities=px4.CAPABILITIES,
        flight_sw_version=px4.FLIGHT_SW_VERSION,
        middleware_sw_version=px4.FLIGHT_SW_VERSION,
        os_sw_version=0,
        board_version=0,
        flight_custom_version=[0] * 8,
        middleware_custom_version=[0] * 8,
        os_custom_version=[0] * 8,
        vendor_id=0,
        product_id=0,
        uid=0x5157_0000_0000_0000 | state.sysid,  # stable, distinct per system id
    )


def statustext(severity: px4.Severity, text: str) -> mav.Message:
    """One STATUSTEXT, cut to the 50 characters of a single chunk (id 0)."""
    return mav.build("STATUSTEXT", severity=int(severity), text=text[:50], id=0, chunk_seq=0)


Builder = Callable[[VehicleState, Pose, float], mav.Message]

BUILDERS: Mapping[int, Builder] = MappingProxyType(
    {
        HEARTBEAT: heartbeat,
        SYS_STATUS: sys_status,
        GPS_RAW_INT: gps_raw_int,
        ATTITUDE: attitude,
        LOCAL_POSITION_NED: local_position_ned,
        GLOBAL_POSITION_INT: global_position_int,
        VFR_HUD: vfr_hud,
        BATTERY_STATUS: battery_status,
        AUTOPILOT_VERSION: autopilot_version,
        HOME_POSITION: home_position,
        EXTENDED_SYS_STATE: extended_sys_state,
    }
)


def build(msgid: int, state: VehicleState, pose: Pose, now: float) -> mav.Message:
    """The message `msgid` for this vehicle now (KeyError if it is not one it sends)."""
    return BUILDERS[msgid](state, pose, now)
