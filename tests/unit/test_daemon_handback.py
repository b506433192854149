"""An operator's offboard control through swarmd, on the whole daemon with no socket (a scripted
fleet, tests/fakes.py): a vehicle taken over and then flown by the operator's own setpoint
stream in OFFBOARD (MAVSDK's offboard.start()) is not handed back, and gets no setpoint from
swarmd while the stream lasts; once the stream has been quiet for QUIET in OFFBOARD, it is
swarmd's again. Over MQTT, `takeover` of one vehicle by system id holds it (HOLD, out of the
swarm) until `release`, which hands it back; a bad one is refused, naming why, and changes
nothing. The events say who took it and that it was handed back."""

from __future__ import annotations

import json
from typing import Any

from swarmd import mavlink as mav
from swarmd.daemon import protocol
from swarmd.daemon.takeover import HELD_NONE, QUIET
from swarmd.mqtt.connection import Inbound
from swarmd.mqtt.payloads import CommandStatus
from tests.fakes import GCS_ADDR, Harness, mode_commands, speeds
from tests.integration.small import small_mission

OPERATOR_SPEED = 1.5  # m/s forward, the operator's own setpoints


def set_mode(sysid: int, mode: int) -> mav.Message:
    return protocol.command_long(protocol.set_mode(mode), sysid, 0)


def from_swarmd(received: list[Any]) -> list[Any]:
    return [r for r in received if r.msg.get_srcSystem() == 255]


def test_an_operators_offboard_stream_is_not_a_hand_back_and_swarmd_does_not_fight_it(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        d, fleet, two = h.daemon, h.fleet, h.fleet.vehicle(2)
        await h.sleep(1.0)
        fleet.from_gcs(set_mode(2, protocol.POSCTL))  # taken over through swarmd
        await h.until(lambda: "sysid 2 left the network (operator)" in str(d.sortie.events), "out")
        # MAVSDK offboard.start(): a setpoint stream, then OFFBOARD, while the stream goes on.
        setpoint = mav.velocity_setpoint(2, 0, OPERATOR_SPEED, 0.0, 0.0)
        fleet.from_gcs(setpoint)
        # From the moment swarmd has read it (a tick's hold before its deadline may keep it
        # until the tick's setpoints are out, as one in flight would be).
        await h.until(lambda: d.sortie.takeovers.streamed(d.clock.now())[1], "the stream read")
        mark = len(fleet.log)
        fleet.from_gcs(set_mode(2, protocol.OFFBOARD))
        for _ in range(60):  # 3 mission seconds at 20 Hz
            fleet.from_gcs(setpoint)
            stopped = d.clock.now()
            await h.sleep(0.05)
        seen["mode_streamed"] = two.mode
        seen["held_streamed"] = int(d.sortie.takeovers.state[1])
        seen["swarmd_to_2"] = from_swarmd(fleet.setpoints(mark, 2))
        seen["swarmd_to_1"] = from_swarmd(fleet.setpoints(mark, 1))
        seen["events_streamed"] = list(d.sortie.events)
        # The operator stops streaming, leaving it in OFFBOARD: released after QUIET.
        await h.until(lambda: d.sortie.takeovers.state[1] == HELD_NONE, "handed back")
        seen["quiet_for"] = d.clock.now() - stopped
        back = len(fleet.log)
        await h.sleep(1.0)
        seen["back_setpoints"] = from_swarmd(fleet.setpoints(back, 2))
        d.stop("test: enough", land=False)

    h = daemon_harness(small_mission("first", 120.0), gcs=(GCS_ADDR,)).fly(script)
    assert seen["mode_streamed"] == protocol.OFFBOARD
    assert seen["held_streamed"] != HELD_NONE  # the operator flies it: not handed back
    assert "handed back" not in "\n".join(seen["events_streamed"])
    assert seen["swarmd_to_2"] == []  # swarmd sent it nothing while the operator streamed
    assert speeds(seen["swarmd_to_1"]).any()  # and flew the rest of the swarm on
    assert seen["quiet_for"] >= QUIET
    assert speeds(seen["back_setpoints"]).any()  # swarmd's again, flown by the guidance
    events = "\n".join(h.done[0][1].events)
    assert f"taken over by an operator at {GCS_ADDR[0]}:{GCS_ADDR[1]} (set mode POSCTL)" in events
    assert "sysid 2 handed back to the swarm" in events
    assert [e.vehicle for e in h.mqtt.events("taken_over")] == [1]
    assert [e.vehicle for e in h.mqtt.events("handed_back")] == [1]


def test_a_foreign_stream_to_a_vehicle_swarmd_flies_takes_it_over(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        d, fleet = h.daemon, h.fleet
        await h.sleep(1.0)
        setpoint = mav.velocity_setpoint(3, 0, OPERATOR_SPEED, 0.0, 0.0)
        fleet.from_gcs(setpoint)  # straight into OFFBOARD control, no command first
        # From the moment swarmd has read it (a tick's hold before its deadline may keep it
        # until the tick's setpoints are out, as one in flight would be).
        await h.until(lambda: d.sortie.takeovers.state[2] != HELD_NONE, "the stream read")
        mark = len(fleet.log)
        for _ in range(20):
            fleet.from_gcs(setpoint)
            await h.sleep(0.05)
        seen["held"] = int(d.sortie.takeovers.state[2])
        seen["swarmd_to_3"] = from_swarmd(fleet.setpoints(mark, 3))
        d.stop("test: enough", land=False)

    h = daemon_harness(small_mission("first", 120.0), gcs=(GCS_ADDR,)).fly(script)
    assert seen["held"] != HELD_NONE
    assert seen["swarmd_to_3"] == []
    events = "\n".join(h.done[0][1].events)
    assert "sysid 3 taken over by an operator at 127.0.0.9:14550 (setpoints" in events


def command(h: Harness, **fields: Any) -> CommandStatus:
    """Send `fields` on the command topic; the verdict."""
    h.mqtt.handle(Inbound(h.mqtt.topic("command"), json.dumps(fields).encode(), False))
    answer = h.mqtt.published[-1]
    assert isinstance(answer, CommandStatus)
    return answer


def test_mqtt_takes_one_vehicle_over_by_system_id_and_releases_it(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        d, fleet, three = h.daemon, h.fleet, h.fleet.vehicle(3)
        await h.sleep(1.0)
        mark = len(fleet.log)
        seen["bad"] = [
            command(h, command="takeover", sysid=9),  # no such vehicle
            command(h, command="takeover", sysid=3, network=1),  # no such network
            command(h, command="release", sysid=3),  # not held
        ]
        seen["after_bad"] = (mode_commands(fleet.commands(mark)), d.sortie.takeovers.free.all())
        seen["take"] = command(h, command="takeover", sysid=3, network=0)
        seen["again"] = command(h, command="takeover", sysid=3)
        await h.until(lambda: three.mode == protocol.HOLD, "HOLD")
        seen["hold_modes"] = mode_commands(fleet.commands(mark))
        await h.sleep(3.0)  # a supervisor would have flown it back to OFFBOARD by now
        seen["mode_held"] = three.mode
        held = len(fleet.log)
        await h.sleep(0.5)
        seen["held_setpoints"] = from_swarmd(fleet.setpoints(held, 3))
        seen["release"] = command(h, command="release", sysid=3)
        await h.until(lambda: three.mode == protocol.OFFBOARD, "back to OFFBOARD")
        await h.until(lambda: "sysid 3 rejoined the network" in str(d.sortie.events), "rejoined")
        d.stop("test: enough", land=False)

    h = daemon_harness(small_mission("first", 120.0)).fly(script)
    errors = [(a.state, a.error) for a in seen["bad"]]
    assert errors == [
        ("rejected", "command: takeover sysid 9 (network 0): no such vehicle heard"),
        ("rejected", "command: takeover sysid 3 (network 1): this swarmd hears networks 0..0"),
        ("rejected", "command: release sysid 3 (network 0): not held (the swarm flies it)"),
    ]
    assert seen["after_bad"] == ([], True)  # nothing flying changed
    take = seen["take"]
    assert (take.command, take.state, take.sysid, take.network) == ("takeover", "accepted", 3, 0)
    assert seen["again"].error == "command: takeover sysid 3 (network 0): already held over MQTT"
    assert seen["hold_modes"] == [(3, protocol.HOLD)]  # that one vehicle only
    assert seen["mode_held"] == protocol.HOLD  # and not flown back
    assert not speeds(seen["held_setpoints"]).any()  # the guidance flies it no more
    assert seen["release"].state == "accepted"
    events = "\n".join(h.done[0][1].events)
    assert "sysid 3 taken over by an operator over MQTT: to HOLD, held until released" in events
    assert "sysid 3 released by an operator over MQTT: handed back to the swarm" in events
    assert [e.vehicle for e in h.mqtt.events("taken_over")] == [2]
    assert [e.sysid for e in h.mqtt.events("handed_back")] == [3]
