"""The simulated PX4 vehicle as a pure state machine.

`handle(state, msg, now, pose)` answers one inbound message through a dispatch table keyed on
its type; `tick(state, now, pose)` makes the time-driven transitions (takeoff reached, touchdown,
auto-disarm, offboard loss); `terminate(state, reason)` inactivates it for good. Each returns the
new state and the messages to send, tagged with where they go.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

from sim_autopilot import control, params, px4, telemetry
from sim_autopilot.commands import CommandIn, enter, run, switch_mode
from sim_autopilot.frames import Pose
from sim_autopilot.params import OffboardLossAction
from sim_autopilot.px4 import LandedState, Mode, Severity
from sim_autopilot.state import Counters, Setpoint, VehicleState, bump, initial, param
from swarmd import mavlink as mav

__all__ = ["Out", "VehicleState", "count_parse_errors", "handle", "initial", "terminate", "tick"]

TAKEOFF_REACHED = 0.2  # m below the target altitude that counts as reached
TOUCHDOWN = 0.05  # m above the ground that counts as landed
LIFTOFF = 0.3  # m above the ground that counts as flying


@dataclass(frozen=True, slots=True)
class Out:
    """An outgoing message: to the peer that sent the message being answered, or to all."""

    msg: mav.Message
    to_sender: bool


Step = tuple[VehicleState, list[Out]]
Handler = Callable[[VehicleState, mav.Message, float, Pose], Step]


def _counted(state: VehicleState, name: str) -> VehicleState:
    return replace(state, counters=bump(state.counters, name))


def _reply(*msgs: mav.Message) -> list[Out]:
    return [Out(m, to_sender=True) for m in msgs]


def _addressed(state: VehicleState, msg: mav.Message) -> bool:
    """Broadcast (0) or this system; component 0 or the autopilot (1)."""
    if mav.has(msg, "target_system") and mav.integer(msg, "target_system") not in (0, state.sysid):
        return False
    return not (
        mav.has(msg, "target_component")
        and mav.integer(msg, "target_component") not in (0, px4.MAV_COMP_ID_AUTOPILOT1)
    )


def _ack(msg: mav.Message, command: int, result: px4.Result) -> mav.Message:
    return mav.build(
        "COMMAND_ACK",
        command=command,
        result=int(result),
        target_system=msg.get_srcSystem(),
        target_component=msg.get_srcComponent(),
    )


def _command(state: VehicleState, msg: mav.Message, c: CommandIn, now: float, pose: Pose) -> Step:
    new, result, extra = run(state, c, now, pose)
    if result is px4.Result.UNSUPPORTED:
        new = _counted(new, "unsupported_commands")
    elif result is not px4.Result.ACCEPTED:
        new = _counted(new, "refused_commands")
    return new, _reply(_ack(msg, c.command, result), *extra)


def _command_long(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    p = tuple(mav.flt(msg, f"param{i}") for i in range(1, 8))
    c = CommandIn(mav.integer(msg, "command"), (p[0], p[1], p[2], p[3], p[4], p[5], p[6]))
    return _command(state, msg, c, now, pose)


def _command_int(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """COMMAND_INT: x, y as params 5, 6; z as param 7, made AMSL for a relative frame."""
    z = mav.flt(msg, "z")
    if mav.integer(msg, "frame") in (3, 6):  # GLOBAL_RELATIVE_ALT(_INT): above home
        z += state.origin.alt + state.home.alt
    p1, p2, p3, p4 = (mav.flt(msg, f"param{i}") for i in range(1, 5))
    c = CommandIn(
        mav.integer(msg, "command"),
        (p1, p2, p3, p4, float(mav.integer(msg, "x")), float(mav.integer(msg, "y")), z),
    )
    return _command(state, msg, c, now, pose)


def _set_mode(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """The SET_MODE message: no ack, the next HEARTBEAT shows the mode."""
    del pose
    main, sub = px4.decode(mav.integer(msg, "custom_mode"))
    mode = px4.mode_of(main, sub)
    custom = mav.integer(msg, "base_mode") & px4.ModeFlag.CUSTOM_MODE_ENABLED
    new = switch_mode(state, mode, now) if custom and mode is not None else None
    return (new, []) if new is not None else (_counted(state, "refused_commands"), [])


def _setpoint(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """SET_POSITION_TARGET_LOCAL_NED, stored as (u1, u2, climb); flown in OFFBOARD."""
    if state.terminated is not None:
        return _counted(state, "ignored_setpoints"), []
    target = control.Target(
        mav.integer(msg, "coordinate_frame"),
        mav.integer(msg, "type_mask"),
        *(mav.flt(msg, f) for f in ("vx", "vy", "vz", "yaw", "yaw_rate")),
    )
    decoded = control.decode(target, pose.heading, control.limits(state))
    if decoded.command is None:
        return _counted(state, "rejected_setpoints"), []
    c = decoded.command
    counters = state.counters
    if decoded.clamped:
        counters = bump(counters, "clamped_setpoints")
    if decoded.lateral:
        counters = bump(counters, "lateral_ignored")
    times = (*state.setpoint_times, now)[-3:]
    sp = Setpoint(now, c.u1, c.u2, c.climb)
    return replace(state, setpoint=sp, setpoint_times=times, counters=counters), []


def _param_value(state: VehicleState, index: int) -> mav.Message:
    spec = params.SPECS[index]
    return mav.build(
        "PARAM_VALUE",
        param_id=spec.name,
        param_value=params.to_wire(spec, state.params[index]),
        param_type=int(spec.type),
        param_count=len(params.SPECS),
        param_index=index,
    )


def _param_list(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    del msg, now, pose
    return state, _reply(*(_param_value(state, i) for i in range(len(params.SPECS))))


def _param_read(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """By index, or by name when param_index is -1; nothing comes back for an unknown one."""
    del now, pose
    index = mav.integer(msg, "param_index")
    if index == -1:
        index = params.INDEX.get(mav.text(msg, "param_id"), -1)
    if not 0 <= index < len(params.SPECS):
        return _counted(state, "rejected_params"), []
    return state, _reply(_param_value(state, index))


def _param_set(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """Set and echo to every peer; a bad value or type is refused by re-sending the current."""
    del now, pose
    index = params.INDEX.get(mav.text(msg, "param_id"))
    if index is None:
        return _counted(state, "rejected_params"), []
    spec = params.SPECS[index]
    value = params.from_wire(spec, mav.flt(msg, "param_value"))
    if mav.integer(msg, "param_type") != spec.type or not params.accepts(spec, value):
        return _counted(state, "rejected_params"), _reply(_param_value(state, index))
    new = replace(state, params=params.with_value(state.params, spec.name, value))
    return new, [Out(_param_value(new, index), to_sender=False)]


def _mission_list(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """No mission, fence or rally points: MISSION_COUNT 0 of the type asked for."""
    del now, pose
    kind = mav.integer(msg, "mission_type")
    src = {"target_system": msg.get_srcSystem(), "target_component": msg.get_srcComponent()}
    if kind not in px4.MISSION_TYPES:
        ack = mav.build("MISSION_ACK", type=px4.MAV_MISSION_UNSUPPORTED, mission_type=kind, **src)
        return state, _reply(ack)
    return state, _reply(mav.build("MISSION_COUNT", count=0, mission_type=kind, **src))


def _mission_ack(result: int) -> Handler:
    """MISSION_COUNT (an upload, not flown here) and MISSION_CLEAR_ALL: one MISSION_ACK."""

    def handler(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
        del now, pose
        ack = mav.build(
            "MISSION_ACK",
            target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
            type=result,
            mission_type=mav.integer(msg, "mission_type"),
        )
        return state, _reply(ack)

    return handler


def _ping(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """A PING to 0/0 is a request: echo it addressed to the sender; others are replies."""
    del now, pose
    if mav.integer(msg, "target_system") or mav.integer(msg, "target_component"):
        return state, []
    pong = mav.build(
        "PING",
        time_usec=mav.integer(msg, "time_usec"),
        seq=mav.integer(msg, "seq"),
        target_system=msg.get_srcSystem(),
        target_component=msg.get_srcComponent(),
    )
    return state, _reply(pong)


def _timesync(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """TIMESYNC with tc1 = 0 is a request (MAVSDK): answer with this clock in ns."""
    del pose
    if mav.integer(msg, "tc1") != 0:
        return state, []
    ns = int((now - state.boot_time) * 1e9)
    return state, _reply(mav.build("TIMESYNC", tc1=ns, ts1=mav.integer(msg, "ts1")))


def _accept(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """Known and needing no answer (a GCS heartbeat, SYSTEM_TIME, acks)."""
    del msg, now, pose
    return state, []


HANDLERS: Mapping[str, Handler] = MappingProxyType(
    {
        "COMMAND_LONG": _command_long,
        "COMMAND_INT": _command_int,
        "SET_MODE": _set_mode,
        "SET_POSITION_TARGET_LOCAL_NED": _setpoint,
        "PARAM_REQUEST_LIST": _param_list,
        "PARAM_REQUEST_READ": _param_read,
        "PARAM_SET": _param_set,
        "MISSION_REQUEST_LIST": _mission_list,
        "MISSION_COUNT": _mission_ack(px4.MAV_MISSION_UNSUPPORTED),
        "MISSION_CLEAR_ALL": _mission_ack(px4.MAV_MISSION_ACCEPTED),
        "PING": _ping,
        "TIMESYNC": _timesync,
        "HEARTBEAT": _accept,
        "SYSTEM_TIME": _accept,
        "COMMAND_ACK": _accept,
        "MISSION_ACK": _accept,
        "RADIO_STATUS": _accept,
        "STATUSTEXT": _accept,
    }
)


def handle(state: VehicleState, msg: mav.Message, now: float, pose: Pose) -> Step:
    """Answer one inbound message. Unknown types are counted and their names collected in
    `unknown_types` (the caller logs a name the first time it appears there)."""
    kind = msg.get_type()
    handler = HANDLERS.get(kind)
    if handler is None:
        new = _counted(state, "unknown_messages")
        return replace(new, unknown_types=new.unknown_types | {kind}), []
    if not _addressed(state, msg):
        return _counted(state, "other_target"), []
    return handler(state, msg, now, pose)


def count_parse_errors(state: VehicleState, n: int, bad_signatures: int = 0) -> VehicleState:
    """The state with `n` more undecodable frames and `bad_signatures` rejected ones counted."""
    counters = state.counters
    if n:
        counters = bump(counters, "parse_errors", n)
    if bad_signatures:
        counters = bump(counters, "bad_signatures", bad_signatures)
    return state if counters is state.counters else replace(state, counters=counters)


def terminate(state: VehicleState, reason: str) -> Step:
    """Inactivated for good (e.g. caught by a predator): flight termination is reported in
    every HEARTBEAT from now on, the first at once, announced once by a CRITICAL STATUSTEXT;
    setpoints ignored."""
    if state.terminated is not None:
        return state, []
    text = telemetry.statustext(Severity.CRITICAL, f"Flight termination: {reason}")
    out = replace(state, terminated=reason, setpoint=None)
    return out, [Out(text, to_sender=False), Out(telemetry.heartbeat_of(out), to_sender=False)]


_FAILSAFE_MODE: Mapping[int, Mode] = MappingProxyType(
    {
        OffboardLossAction.POSITION: Mode.POSCTL,
        OffboardLossAction.ALTITUDE: Mode.ALTCTL,
        OffboardLossAction.MANUAL: Mode.MANUAL,
        OffboardLossAction.RETURN: Mode.AUTO_RTL,
        OffboardLossAction.LAND: Mode.AUTO_LAND,
        OffboardLossAction.HOLD: Mode.AUTO_LOITER,
    }
)


def _offboard_lost(state: VehicleState) -> Step:
    """COM_OBL_RC_ACT: the failsafe after COM_OF_LOSS_T without setpoints in OFFBOARD."""
    action = OffboardLossAction(int(param(state, "COM_OBL_RC_ACT")))
    if action is OffboardLossAction.TERMINATE:
        return terminate(state, "offboard lost")
    if action is OffboardLossAction.DISARM:
        new = replace(state, armed=False, mode=Mode.POSCTL)
    else:
        new = enter(state, _FAILSAFE_MODE[action])
    text = telemetry.statustext(Severity.CRITICAL, f"Failsafe: offboard lost, {action.name}")
    return new, [Out(text, to_sender=False)]


def _flight_phase(state: VehicleState, now: float, pose: Pose) -> Step:
    """Takeoff reached, lift-off, touchdown, the return's final descent, auto-disarm."""
    out: list[Out] = []
    landed = state.landed
    if state.mode is Mode.AUTO_TAKEOFF and pose.alt >= state.alt_target - TAKEOFF_REACHED:
        state = replace(state, mode=Mode.AUTO_LOITER, landed=LandedState.IN_AIR)
    elif landed is LandedState.ON_GROUND and state.armed and pose.alt > LIFTOFF:
        state = replace(state, landed=LandedState.IN_AIR)
    elif landed in (LandedState.IN_AIR, LandedState.LANDING) and pose.alt <= TOUCHDOWN:
        state = replace(state, landed=LandedState.ON_GROUND, landed_since=now)
        out.append(Out(telemetry.statustext(Severity.INFO, "Landing detected"), False))
    elif (
        state.mode is Mode.AUTO_RTL
        and landed is LandedState.IN_AIR
        and control.arrived_home(state, pose)
    ):
        state = replace(state, landed=LandedState.LANDING)
    delay = param(state, "COM_DISARM_LAND")
    since = state.landed_since
    grounded = state.armed and state.landed is LandedState.ON_GROUND and since is not None
    if grounded and since is not None and delay > 0 and now - since >= delay:
        state = replace(state, armed=False, landed_since=None)
        out.append(Out(telemetry.statustext(Severity.INFO, "Disarmed after landing"), False))
    return state, out


def tick(state: VehicleState, now: float, pose: Pose) -> Step:
    """The time-driven transitions at `now` with the vehicle at `pose`: offboard loss first
    (COM_OF_LOSS_T without a setpoint in OFFBOARD), then the flight phase."""
    if state.terminated is not None:
        return state, []
    out: list[Out] = []
    sp = state.setpoint
    if state.mode is Mode.OFFBOARD and (sp is None or now - sp.t > param(state, "COM_OF_LOSS_T")):
        state, out = _offboard_lost(state)
        if state.terminated is not None:
            return state, out
    state, more = _flight_phase(state, now, pose)
    return state, out + more


def stats(state: VehicleState) -> Counters:
    """What was dropped, rejected or ignored so far."""
    return state.counters
