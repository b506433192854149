"""The pure vehicle: every single-vehicle item of MAVLINK-VEHICLE.md, through handle/tick with
real pymavlink messages that went through the wire format (so source ids are real)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from sim_autopilot import params, telemetry
from sim_autopilot.control import command as fly
from sim_autopilot.frames import Origin, Pose
from sim_autopilot.px4 import Cmd, LandedState, MavState, Mode, Result, Severity
from sim_autopilot.state import VehicleState, initial
from sim_autopilot.vehicle import Out, handle, terminate, tick
from swarmd import mavlink as mav
from swarmd.mavlink import Codec

ORIGIN = Origin(47.397742, 8.545594, 488.0)
GROUND = Pose(0.0, 0.0, 0.0, 0.0)
SYSID = 3
_GCS = Codec(255, 190)
_RX = Codec(SYSID)


def wire(name: str, src: Codec = _GCS, **fields: mav.Field) -> mav.Message:
    """`name` built, framed by `src` and parsed back: a message as it arrives."""
    parsed = _RX.parse(src.encode(mav.build(name, **fields)))
    assert parsed.errors == 0
    (msg,) = parsed.messages
    return msg


def fresh(**overrides: float) -> VehicleState:
    return initial(SYSID, ORIGIN, GROUND, 0.0, **overrides)


def cmd_long(command: int, *p: float, target: tuple[int, int] = (SYSID, 1)) -> mav.Message:
    ps = [*p, *[0.0] * (7 - len(p))]
    return wire(
        "COMMAND_LONG",
        target_system=target[0],
        target_component=target[1],
        command=command,
        confirmation=0,
        **{f"param{i + 1}": ps[i] for i in range(7)},
    )


def send(
    state: VehicleState, msg: mav.Message, now: float = 1.0, pose: Pose = GROUND
) -> tuple[VehicleState, list[Out]]:
    return handle(state, msg, now, pose)


def ack_of(outs: list[Out]) -> dict[str, object]:
    acks = [mav.fields(o.msg) for o in outs if o.msg.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1, outs
    assert outs[0].to_sender
    return acks[0]


def command(
    state: VehicleState, c: int, *p: float, now: float = 1.0, pose: Pose = GROUND
) -> tuple[VehicleState, Result, list[Out]]:
    new, outs = send(state, cmd_long(c, *p), now, pose)
    ack = ack_of(outs)
    assert ack["command"] == c
    return new, Result(int(str(ack["result"]))), outs


def armed_in_air(alt: float = 10.0) -> tuple[VehicleState, Pose]:
    state, result, _ = command(fresh(), Cmd.COMPONENT_ARM_DISARM, 1)
    assert result is Result.ACCEPTED
    return replace(state, landed=LandedState.IN_AIR, mode=Mode.AUTO_LOITER), Pose(0, 0, 0, alt)


def stream(state: VehicleState, t0: float, t1: float, vx: float = 2.0, rate: float = 10.0):
    """Body-frame velocity setpoints at `rate` Hz from t0 to t1."""
    t = t0
    while t <= t1 + 1e-9:
        state, outs = send(state, setpoint(vx=vx), now=t)
        assert outs == []
        t += 1.0 / rate
    return state


def setpoint(frame: int = 8, mask: int = 1479, vx: float = 2.0, vy: float = 0.0, **kw: float):
    fields: dict[str, mav.Field] = {
        "time_boot_ms": 0, "target_system": SYSID, "target_component": 1,
        "coordinate_frame": frame, "type_mask": mask, "x": 0.0, "y": 0.0, "z": 0.0,
        "vx": vx, "vy": vy, "vz": 0.0, "afx": 0.0, "afy": 0.0, "afz": 0.0, "yaw": 0.0,
        "yaw_rate": 0.0,
    }  # fmt: skip
    fields.update(kw)
    return wire("SET_POSITION_TARGET_LOCAL_NED", **fields)


# --- addressing and acks ---------------------------------------------------------------------


def test_command_ack_comes_from_the_autopilot_to_the_sender_echoing_the_command() -> None:
    state = fresh()
    _, outs = send(state, cmd_long(Cmd.REQUEST_MESSAGE, 148))
    ack = ack_of(outs)
    assert ack["target_system"] == 255
    assert ack["target_component"] == 190
    assert ack["command"] == Cmd.REQUEST_MESSAGE
    assert ack["result"] == Result.ACCEPTED
    frame = Codec(SYSID).encode(outs[0].msg)
    assert frame[0] == 0xFD
    assert frame[5] == SYSID
    assert frame[6] == 1


@pytest.mark.parametrize("target", [(4, 1), (SYSID, 2), (200, 0)])
def test_commands_for_another_system_or_component_are_ignored_and_counted(target) -> None:
    state, outs = send(fresh(), cmd_long(Cmd.COMPONENT_ARM_DISARM, 1, target=target))
    assert outs == []
    assert not state.armed
    assert state.counters.other_target == 1


def test_broadcast_commands_are_honoured() -> None:
    state, outs = send(fresh(), cmd_long(Cmd.COMPONENT_ARM_DISARM, 1, target=(0, 0)))
    assert state.armed
    assert ack_of(outs)["result"] == Result.ACCEPTED


@pytest.mark.parametrize("c", [176 + 1000, 31000, 183, 42428, 0])
def test_unimplemented_commands_get_unsupported_never_silence(c: int) -> None:
    state, result, _ = command(fresh(), c)
    assert result is Result.UNSUPPORTED
    assert state.counters.unsupported_commands == 1


def test_command_int_is_acked_and_takes_off_to_a_relative_altitude() -> None:
    state, _ = armed_in_air()
    state = replace(state, landed=LandedState.ON_GROUND, mode=Mode.POSCTL)
    msg = wire(
        "COMMAND_INT", target_system=SYSID, target_component=1, frame=6, command=Cmd.NAV_TAKEOFF,
        current=0, autocontinue=0, param1=0.0, param2=0.0, param3=0.0, param4=math.nan,
        x=0, y=0, z=15.0,
    )  # fmt: skip
    state, outs = send(state, msg)
    assert ack_of(outs)["result"] == Result.ACCEPTED
    assert state.mode is Mode.AUTO_TAKEOFF
    assert state.alt_target == pytest.approx(15.0)


def test_unknown_message_types_are_counted_and_named_once() -> None:
    state = fresh()
    for _ in range(3):
        state, outs = send(state, wire("VISION_POSITION_ESTIMATE", usec=0, x=0, y=0, z=0,
                                       roll=0, pitch=0, yaw=0))  # fmt: skip
        assert outs == []
    assert state.counters.unknown_messages == 3
    assert state.unknown_types == frozenset({"VISION_POSITION_ESTIMATE"})


# --- connect sequence ------------------------------------------------------------------------


def _after_ack(outs: list[Out]) -> list[dict[str, object]]:
    return [mav.fields(o.msg) for o in outs[1:]]


def test_request_message_autopilot_version_accepted_then_sent() -> None:
    _, outs = send(fresh(), cmd_long(Cmd.REQUEST_MESSAGE, 148))
    assert ack_of(outs)["result"] == Result.ACCEPTED
    (version,) = _after_ack(outs)
    assert version["mavpackettype"] == "AUTOPILOT_VERSION"
    caps = int(str(version["capabilities"]))
    assert caps & 8192
    assert caps & 4
    assert caps & 8


def test_legacy_autopilot_capabilities_request_is_answered() -> None:
    _, outs = send(fresh(), cmd_long(Cmd.REQUEST_AUTOPILOT_CAPABILITIES, 1))
    assert ack_of(outs)["result"] == Result.ACCEPTED
    assert [m["mavpackettype"] for m in _after_ack(outs)] == ["AUTOPILOT_VERSION"]


@pytest.mark.parametrize("msgid", [435, 397, 300, 9999])
def test_requests_qgc_would_wait_on_are_refused_at_once(msgid: int) -> None:
    _, result, outs = command(fresh(), Cmd.REQUEST_MESSAGE, msgid)
    assert result is Result.UNSUPPORTED
    assert len(outs) == 1


@pytest.mark.parametrize("msgid", sorted(set(telemetry.BUILDERS) - {148}))
def test_request_message_sends_any_telemetry_once(msgid: int) -> None:
    _, result, outs = command(fresh(), Cmd.REQUEST_MESSAGE, msgid)
    assert result is Result.ACCEPTED
    (msg,) = _after_ack(outs)
    assert mav.msg_id(str(msg["mavpackettype"])) == msgid


def test_param_list_is_complete_with_consistent_count_and_indices() -> None:
    state = fresh()
    _, outs = send(state, wire("PARAM_REQUEST_LIST", target_system=SYSID, target_component=1))
    values = [mav.fields(o.msg) for o in outs]
    assert [v["param_index"] for v in values] == list(range(len(params.SPECS)))
    assert {v["param_count"] for v in values} == {len(params.SPECS)}
    assert [v["param_id"] for v in values] == [s.name for s in params.SPECS]
    sysid = next(v for v in values if v["param_id"] == "MAV_SYS_ID")
    assert params.from_wire(params.SPECS[0], float(str(sysid["param_value"]))) == SYSID


def _read(state: VehicleState, name: str = "", index: int = -1):
    return send(state, wire("PARAM_REQUEST_READ", target_system=SYSID, target_component=1,
                            param_id=name, param_index=index))  # fmt: skip


def test_param_read_by_name_and_by_index() -> None:
    state = fresh()
    _, by_name = _read(state, "COM_OF_LOSS_T")
    _, by_index = _read(state, index=params.INDEX["COM_OF_LOSS_T"])
    for outs in (by_name, by_index):
        (value,) = [mav.fields(o.msg) for o in outs]
        assert value["param_id"] == "COM_OF_LOSS_T"
        assert value["param_value"] == 1.0


@pytest.mark.parametrize(("name", "index"), [("NO_SUCH_PARAM", -1), ("", 99), ("", -5)])
def test_param_read_of_unknown_is_counted(name: str, index: int) -> None:
    state, outs = _read(fresh(), name, index)
    assert outs == []
    assert state.counters.rejected_params == 1


def _set(state: VehicleState, name: str, value: float, ptype: int | None = None):
    spec = params.SPECS[params.INDEX[name]] if name in params.INDEX else params.SPECS[4]
    return send(state, wire("PARAM_SET", target_system=SYSID, target_component=1, param_id=name,
                            param_value=params.to_wire(spec, value),
                            param_type=int(spec.type) if ptype is None else ptype))  # fmt: skip


def test_param_set_changes_the_value_and_echoes_it_to_every_peer() -> None:
    state, outs = _set(fresh(), "COM_OBL_RC_ACT", 3)
    assert params.get(state.params, "COM_OBL_RC_ACT") == 3
    (out,) = outs
    assert not out.to_sender
    value = mav.fields(out.msg)
    assert value["param_id"] == "COM_OBL_RC_ACT"
    assert value["param_type"] == 6
    spec = params.SPECS[params.INDEX["COM_OBL_RC_ACT"]]
    assert params.from_wire(spec, float(str(value["param_value"]))) == 3


@pytest.mark.parametrize(
    ("name", "value", "ptype"),
    [("MPC_XY_VEL_MAX", 99.0, None), ("COM_OBL_RC_ACT", 8, None), ("COM_OF_LOSS_T", -1.0, None),
     ("COM_OF_LOSS_T", math.nan, None), ("COM_OF_LOSS_T", 2.0, 6)],
)  # fmt: skip
def test_param_set_out_of_range_or_wrong_type_is_refused_by_resending_the_current(
    name: str, value: float, ptype: int | None
) -> None:
    before = fresh()
    state, outs = _set(before, name, value, ptype)
    assert state.params == before.params
    assert state.counters.rejected_params == 1
    (out,) = outs
    assert out.to_sender
    assert mav.fields(out.msg)["param_id"] == name


def test_param_set_of_an_unknown_name_is_counted() -> None:
    state, outs = _set(fresh(), "NOT_A_PARAM", 1.0)
    assert outs == []
    assert state.counters.rejected_params == 1


@pytest.mark.parametrize("kind", [0, 1, 2])
def test_mission_request_list_gets_count_zero_of_the_same_type(kind: int) -> None:
    _, outs = send(fresh(), wire("MISSION_REQUEST_LIST", target_system=SYSID,
                                 target_component=1, mission_type=kind))  # fmt: skip
    (count,) = [mav.fields(o.msg) for o in outs]
    assert count["mavpackettype"] == "MISSION_COUNT"
    assert (count["count"], count["mission_type"], count["target_system"]) == (0, kind, 255)


def test_system_time_is_accepted_silently() -> None:
    state = fresh()
    new, outs = send(state, wire("SYSTEM_TIME", time_unix_usec=1_700_000_000_000_000,
                                 time_boot_ms=5))  # fmt: skip
    assert outs == []
    assert new == state


def test_ping_requests_are_answered_to_the_sender_and_replies_ignored() -> None:
    _, outs = send(fresh(), wire("PING", time_usec=123, seq=7, target_system=0,
                                 target_component=0))  # fmt: skip
    (pong,) = [mav.fields(o.msg) for o in outs]
    assert (pong["time_usec"], pong["seq"], pong["target_system"]) == (123, 7, 255)
    _, outs = send(fresh(), wire("PING", time_usec=1, seq=1, target_system=SYSID,
                                 target_component=1))  # fmt: skip
    assert outs == []


def test_timesync_requests_are_answered() -> None:
    _, outs = send(fresh(), wire("TIMESYNC", tc1=0, ts1=42), now=2.0)
    (reply,) = [mav.fields(o.msg) for o in outs]
    assert reply["ts1"] == 42
    assert reply["tc1"] == 2_000_000_000


# --- message intervals -----------------------------------------------------------------------


def test_set_and_get_message_interval() -> None:
    state, result, _ = command(fresh(), Cmd.SET_MESSAGE_INTERVAL, 33, 100_000)
    assert result is Result.ACCEPTED
    assert telemetry.interval(state, 33) == pytest.approx(0.1)
    _, result, outs = command(state, Cmd.GET_MESSAGE_INTERVAL, 33)
    assert result is Result.ACCEPTED
    assert _after_ack(outs)[0]["interval_us"] == 100_000
    state, _, _ = command(state, Cmd.SET_MESSAGE_INTERVAL, 33, -1)
    _, _, outs = command(state, Cmd.GET_MESSAGE_INTERVAL, 33)
    assert _after_ack(outs)[0]["interval_us"] == -1
    state, _, _ = command(state, Cmd.SET_MESSAGE_INTERVAL, 33, 0)
    assert telemetry.interval(state, 33) == telemetry.DEFAULT_INTERVALS[33]


def test_set_message_interval_of_a_message_not_sent_is_unsupported() -> None:
    _, result, _ = command(fresh(), Cmd.SET_MESSAGE_INTERVAL, 9999, 100_000)
    assert result is Result.UNSUPPORTED


# --- arming, takeoff, land, return, modes ----------------------------------------------------


def test_arm_and_disarm_on_the_ground() -> None:
    state, result, _ = command(fresh(), Cmd.COMPONENT_ARM_DISARM, 1, pose=Pose(5, 6, 0, 0))
    assert result is Result.ACCEPTED
    assert state.armed
    assert (state.home.x, state.home.y) == (5, 6)  # home is set on arming
    state, result, _ = command(state, Cmd.COMPONENT_ARM_DISARM, 0)
    assert result is Result.ACCEPTED
    assert not state.armed


def test_disarm_in_the_air_needs_force() -> None:
    state, pose = armed_in_air()
    same, result, _ = command(state, Cmd.COMPONENT_ARM_DISARM, 0, pose=pose)
    assert result is Result.TEMPORARILY_REJECTED
    assert same.armed
    state, result, _ = command(state, Cmd.COMPONENT_ARM_DISARM, 0, 21196, pose=pose)
    assert result is Result.ACCEPTED
    assert not state.armed


def _climb(state: VehicleState, pose: Pose, until: float = 30.0, dt: float = 0.1):
    """Fly the commanded climb in steps, as the runner would, ticking each step."""
    t = 1.0
    while t < until:
        c = fly(state, pose)
        pose = Pose(pose.x, pose.y, pose.heading, max(0.0, pose.alt + c.climb * dt))
        t += dt
        state, _ = tick(state, t, pose)
    return state, pose


def test_takeoff_to_the_given_amsl_altitude_then_loiter() -> None:
    state, _, _ = command(fresh(), Cmd.COMPONENT_ARM_DISARM, 1)
    state, result, _ = command(state, Cmd.NAV_TAKEOFF, *[0.0] * 6, ORIGIN.alt + 12.0)
    assert result is Result.ACCEPTED
    assert state.mode is Mode.AUTO_TAKEOFF
    assert state.landed is LandedState.TAKEOFF
    state, pose = _climb(state, GROUND)
    assert state.mode is Mode.AUTO_LOITER
    assert state.landed is LandedState.IN_AIR
    assert pose.alt == pytest.approx(12.0, abs=0.25)


def test_takeoff_without_altitude_uses_mis_takeoff_alt() -> None:
    state, _, _ = command(fresh(MIS_TAKEOFF_ALT=7.0), Cmd.COMPONENT_ARM_DISARM, 1)
    state, _, _ = command(state, Cmd.NAV_TAKEOFF, *[0.0] * 6, math.nan)
    assert state.alt_target == 7.0


def test_takeoff_while_disarmed_is_rejected() -> None:
    state, result, _ = command(fresh(), Cmd.NAV_TAKEOFF, *[0.0] * 6, ORIGIN.alt + 12.0)
    assert result is Result.TEMPORARILY_REJECTED
    assert state.mode is Mode.POSCTL
    assert state.counters.refused_commands == 1


def test_land_descends_touches_down_then_auto_disarms() -> None:
    state, pose = armed_in_air(5.0)
    state, result, _ = command(state, Cmd.NAV_LAND, pose=pose)
    assert result is Result.ACCEPTED
    assert state.mode is Mode.AUTO_LAND
    assert state.landed is LandedState.LANDING
    state, pose = _climb(state, pose, until=20.0)
    assert pose.alt == 0.0
    assert state.landed is LandedState.ON_GROUND
    assert not state.armed  # COM_DISARM_LAND = 2 s


def test_return_to_launch_flies_home_along_its_heading_and_lands() -> None:
    state, pose = armed_in_air(10.0)
    pose = Pose(40.0, -30.0, 1.0, 10.0)
    state, result, _ = command(state, Cmd.NAV_RETURN_TO_LAUNCH, pose=pose)
    assert result is Result.ACCEPTED
    assert state.mode is Mode.AUTO_RTL
    t, dt = 1.0, 0.05
    while t < 60.0 and state.armed:
        c = fly(state, pose)
        assert c.u1 >= 0.0
        h = pose.heading + c.u2 * dt
        pose = Pose(pose.x + dt * c.u1 * math.cos(pose.heading),
                    pose.y + dt * c.u1 * math.sin(pose.heading), h,
                    max(0.0, pose.alt + c.climb * dt))  # fmt: skip
        t += dt
        state, _ = tick(state, t, pose)
    assert math.hypot(pose.x, pose.y) <= 1.5
    assert pose.alt == 0.0
    assert not state.armed


@pytest.mark.parametrize(
    ("main", "sub", "mode"),
    [(3, 0, Mode.POSCTL), (4, 3, Mode.AUTO_LOITER), (4, 5, Mode.AUTO_RTL), (4, 6, Mode.AUTO_LAND)],
)
def test_do_set_mode_switches_to_px4_modes(main: int, sub: int, mode: Mode) -> None:
    state, pose = armed_in_air()
    state, result, _ = command(state, Cmd.DO_SET_MODE, 1, main, sub, pose=pose)
    assert result is Result.ACCEPTED
    assert state.mode is mode


@pytest.mark.parametrize(("main", "sub"), [(5, 0), (4, 4), (9, 0), (6, 0)])
def test_do_set_mode_refusals_are_temporarily_rejected(main: int, sub: int) -> None:
    state, pose = armed_in_air()
    new, result, _ = command(state, Cmd.DO_SET_MODE, 1, main, sub, pose=pose)
    assert result is Result.TEMPORARILY_REJECTED
    assert new.mode is state.mode


def test_set_mode_message_switches_without_an_ack() -> None:
    state, pose = armed_in_air()
    state, outs = send(state, wire("SET_MODE", target_system=SYSID, base_mode=1,
                                   custom_mode=int(Mode.AUTO_RTL)), pose=pose)  # fmt: skip
    assert outs == []
    assert state.mode is Mode.AUTO_RTL
    hb = mav.fields(telemetry.heartbeat(state, pose, 2.0))
    assert hb["custom_mode"] == 84148224


# --- offboard --------------------------------------------------------------------------------


def test_offboard_is_refused_without_a_setpoint_stream() -> None:
    state, pose = armed_in_air()
    new, result, _ = command(state, Cmd.DO_SET_MODE, 1, 6, 0, pose=pose)
    assert result is Result.TEMPORARILY_REJECTED
    assert new.mode is Mode.AUTO_LOITER
    # One fresh setpoint is enough (PX4; MAVSDK's Offboard.start() relies on it).
    one = stream(state, 0.0, 0.01)
    assert len(one.setpoint_times) == 1
    entered, result, _ = command(one, Cmd.DO_SET_MODE, 1, 6, 0, now=0.2, pose=pose)
    assert result is Result.ACCEPTED
    assert entered.mode is Mode.OFFBOARD
    slow = stream(state, 0.0, 3.0, rate=1.0)  # 1 Hz: too slow
    _, result, _ = command(slow, Cmd.DO_SET_MODE, 1, 6, 0, now=3.1, pose=pose)
    assert result is Result.TEMPORARILY_REJECTED
    stale = stream(state, 0.0, 1.0)
    _, result, _ = command(stale, Cmd.DO_SET_MODE, 1, 6, 0, now=2.5, pose=pose)
    assert result is Result.TEMPORARILY_REJECTED


def test_offboard_entered_while_streaming_flies_the_setpoint_then_fails_safe() -> None:
    state, pose = armed_in_air()
    state = stream(state, 0.0, 1.0, vx=3.0)
    state, result, _ = command(state, Cmd.DO_SET_MODE, 1, 6, 0, now=1.05, pose=pose)
    assert result is Result.ACCEPTED
    assert state.mode is Mode.OFFBOARD
    assert fly(state, pose).u1 == 3.0
    state, outs = tick(state, 1.9, pose)
    assert state.mode is Mode.OFFBOARD
    assert outs == []
    state, outs = tick(state, 2.01 + 0.05, pose)  # newest setpoint at 1.0, COM_OF_LOSS_T 1 s
    assert state.mode is Mode.POSCTL  # COM_OBL_RC_ACT default 0: Position
    (text,) = [mav.fields(o.msg) for o in outs]
    assert text["severity"] == Severity.CRITICAL
    assert "offboard" in str(text["text"])
    assert fly(state, pose).u1 == 0.0


@pytest.mark.parametrize(
    ("action", "mode"), [(3, Mode.AUTO_RTL), (4, Mode.AUTO_LAND), (5, Mode.AUTO_LOITER)]
)
def test_offboard_loss_action_follows_com_obl_rc_act(action: int, mode: Mode) -> None:
    state, pose = armed_in_air()
    state, _ = _set(state, "COM_OBL_RC_ACT", action)
    state = stream(state, 0.0, 1.0)
    state, _, _ = command(state, Cmd.DO_SET_MODE, 1, 6, 0, now=1.05, pose=pose)
    state, _ = tick(state, 2.5, pose)
    assert state.mode is mode


def test_offboard_loss_timeout_is_settable() -> None:
    state, pose = armed_in_air()
    state, _ = _set(state, "COM_OF_LOSS_T", 3.0)
    state = stream(state, 0.0, 1.0)
    state, _, _ = command(state, Cmd.DO_SET_MODE, 1, 6, 0, now=1.05, pose=pose)
    state, _ = tick(state, 3.5, pose)
    assert state.mode is Mode.OFFBOARD
    state, _ = tick(state, 4.5, pose)
    assert state.mode is Mode.POSCTL


# --- termination -----------------------------------------------------------------------------


def test_a_terminated_vehicle_reports_it_and_ignores_setpoints() -> None:
    state, pose = armed_in_air()
    state = stream(state, 0.0, 1.0)
    state, _, _ = command(state, Cmd.DO_SET_MODE, 1, 6, 0, now=1.05, pose=pose)
    reason = "caught by predator 2 at 3.4 m, the long reason to be cut"
    state, outs = terminate(state, reason)
    text, now = (mav.fields(o.msg) for o in outs)
    assert text["severity"] == Severity.CRITICAL
    assert len(str(text["text"])) <= 50
    assert "predator 2" in str(text["text"])
    # A HEARTBEAT says it at once, not up to a second later with the next of the 1 Hz
    # stream: a controller takes the vehicle out on the step it was lost, as the model does.
    assert now["mavpackettype"] == "HEARTBEAT"
    assert now["system_status"] == MavState.FLIGHT_TERMINATION
    assert not any(o.to_sender for o in outs)
    hb = mav.fields(telemetry.heartbeat(state, pose, 2.0))
    assert hb["system_status"] == MavState.FLIGHT_TERMINATION
    state, _ = send(state, setpoint(vx=5.0), now=1.1)
    assert state.counters.ignored_setpoints == 1
    assert fly(state, pose).u1 == 0.0
    again, outs = terminate(state, "twice")
    assert outs == []
    assert again.terminated == state.terminated
    _, result, _ = command(state, Cmd.COMPONENT_ARM_DISARM, 1)
    assert result is Result.DENIED
