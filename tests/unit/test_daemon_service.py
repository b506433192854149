"""The whole daemon, with no socket and no broker: a scripted PX4 fleet behind the in-memory
transport, MQTT through the real bridge's parsing and verdicts into a recording publisher
(tests/fakes.py). hold -> resume, abort -> the queue waits -> start, start preempting a
flying mission, an upload rejected mid-flight, an operator's takeover and hand-back; each
checked on what swarmd sent the vehicles and what it published."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmd import mavlink as mav
from swarmd.daemon import protocol
from tests.fakes import GCS_ADDR, Harness, mode_commands, speeds
from tests.integration.small import FLEET, small_mission, small_mission_data

SYSIDS = list(range(1, FLEET + 1))
RTL = mav.const("MAV_CMD_NAV_RETURN_TO_LAUNCH")


def command_ids(h: Harness, since: int, sysid: int | None = None) -> list[int]:
    """The commands swarmd itself (255) sent since `since`."""
    return [
        mav.integer(r.msg, "command")
        for r in h.fleet.commands(since, sysid)
        if r.msg.get_srcSystem() == 255
    ]


def test_hold_holds_every_vehicle_and_stops_the_clock_and_resume_flies_them_on(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        d, fleet = h.daemon, h.fleet
        await h.sleep(1.0)
        mark = len(fleet.log)
        h.mqtt.command("hold")
        await h.until(lambda: all(v.mode == protocol.HOLD for v in fleet.vehicles), "HOLD")
        ticks, held = d.sortie.k_last, len(fleet.log)
        await h.sleep(2.0)
        seen["ticks_while_held"] = d.sortie.k_last - ticks
        seen["held_setpoints"] = fleet.setpoints(held)
        seen["hold_modes"] = mode_commands(fleet.commands(mark))
        mark = len(fleet.log)
        h.mqtt.command("resume")
        await h.until(lambda: all(v.mode == protocol.OFFBOARD for v in fleet.vehicles), "back")
        await h.sleep(2.0)
        seen["resume_modes"] = mode_commands(fleet.commands(mark))
        seen["flown_setpoints"] = fleet.setpoints(mark)
        d.stop("test: enough")

    h = daemon_harness(small_mission("long", 120.0)).fly(script)
    assert sorted(seen["hold_modes"]) == [(i, protocol.HOLD) for i in SYSIDS]
    assert seen["ticks_while_held"] == 0
    held = seen["held_setpoints"]
    assert {r.sysid for r in held} == set(SYSIDS)  # the stream goes on while held ...
    assert not speeds(held).any()  # ... at zero velocity
    assert sorted(set(seen["resume_modes"])) == [(i, protocol.OFFBOARD) for i in SYSIDS]
    assert speeds(seen["flown_setpoints"]).any()  # the guidance flies them again
    ((_, result),) = h.done
    assert float(np.max(np.diff(result.trajectory.t))) <= 3 * 0.1 + 1e-9  # no gap: clock held
    phases = [p for _, p in h.mqtt.phases()]
    assert phases[phases.index("held") + 1] == "flying"
    assert h.mqtt.verdicts("long") == ["flying", "done"]
    for i in range(FLEET):
        assert any(e.vehicle == i for e in h.mqtt.events("rejoined_network"))


def test_abort_returns_every_vehicle_and_the_queue_waits_for_start(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        h.mqtt.upload("next-1", small_mission_data("next", 3.0))
        await h.sleep(1.0)
        mark = len(h.fleet.log)
        h.mqtt.command("abort")
        await h.until(lambda: len(h.done) == 1, "the first mission ends")
        idle = len(h.fleet.log)
        await h.sleep(5.0)
        seen["aborting"] = command_ids(h, mark)
        seen["waiting"] = h.fleet.commands(idle) + h.fleet.setpoints(idle)
        seen["done_while_waiting"] = len(h.done)
        seen["phase"] = h.daemon.sortie.phase
        mark = len(h.fleet.log)
        h.mqtt.command("start")
        await h.until(lambda: len(h.done) == 2, "the next mission flies")
        seen["starting"] = command_ids(h, mark)

    h = daemon_harness(small_mission("first", 120.0), serve=True).fly(script)
    assert sorted(r.sysid for r in h.fleet.commands() if r.field("command") == RTL) == SYSIDS
    assert protocol.CMD_LAND not in seen["aborting"]  # home, not down where they were
    assert seen["waiting"] == []  # nothing commanded, nothing streamed while the queue waits
    assert seen["done_while_waiting"] == 1
    assert seen["phase"] == "idle"
    assert seen["starting"].count(protocol.CMD_TAKEOFF) == FLEET  # from the ground, after start
    (_, aborted), (next_id, flown) = h.done
    assert aborted.metrics["ended"] == "command abort"
    assert (next_id, flown.metrics["ended"]) == ("next-1", "duration")
    assert h.mqtt.verdicts("first") == ["flying", "aborted"]
    assert h.mqtt.status("first")[-1].errors == ("command abort",)  # an aborted says why
    assert h.mqtt.verdicts("next-1") == ["queued", "flying", "done"]
    assert h.mqtt.status("next-1")[-1].errors == ()


def test_start_ends_the_mission_flying_holding_and_flies_the_next_from_the_air(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        d = h.daemon
        h.mqtt.upload("next-1", small_mission_data("next", 3.0))
        await h.sleep(1.0)
        mark = len(h.fleet.log)
        h.mqtt.command("start")
        await h.until(
            lambda: (d.sortie.mission_id, d.sortie.phase) == ("next-1", "flying"), "next flies"
        )
        seen["between"] = command_ids(h, mark)
        seen["modes"] = mode_commands(h.fleet.commands(mark))
        await h.until(lambda: len(h.done) == 2, "the next mission ends")

    h = daemon_harness(small_mission("first", 120.0), serve=True).fly(script)
    between = seen["between"]
    for landing in (protocol.CMD_LAND, RTL, protocol.CMD_TAKEOFF, protocol.CMD_ARM):
        assert landing not in between  # from the air: nobody landed, nobody took off again
    modes = seen["modes"]
    for i in SYSIDS:  # held, then straight back to OFFBOARD for the next mission
        assert [m for s, m in modes if s == i] == [protocol.HOLD, protocol.OFFBOARD]
    (_, superseded), (_, flown) = h.done
    assert superseded.metrics["ended"] == "superseded by start"
    assert flown.metrics["ended"] == "duration"
    assert flown.metrics["vehicles_flown"] == FLEET
    assert h.mqtt.verdicts("first") == ["flying", "aborted"]
    assert h.mqtt.status("first")[-1].errors == ("superseded by start",)
    assert h.mqtt.verdicts("next-1") == ["queued", "flying", "done"]
    assert ("first", "landing") not in h.mqtt.phases()
    assert "left the network" not in "\n".join(flown.events)


def test_an_upload_rejected_mid_flight_changes_nothing(daemon_harness: type[Harness]) -> None:
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        d = h.daemon
        await h.sleep(1.0)
        sortie, ticks, mark = d.sortie, d.sortie.k_last, len(h.fleet.log)
        h.mqtt.upload("bad-1", {"fleet": {"count": -3}})
        h.mqtt.upload("huge-1", small_mission_data("huge", 3.0, count=600))
        await h.sleep(1.0)
        seen["same"] = d.sortie is sortie and d.sortie.phase == "flying"
        seen["ticks"] = d.sortie.k_last - ticks
        seen["commands"] = command_ids(h, mark)
        seen["flown"] = h.fleet.setpoints(mark)
        seen["queued"] = len(d.ops.queue)
        await h.until(lambda: len(h.done) == 1, "the mission flies to its end")

    h = daemon_harness(small_mission("first", 4.0), serve=True).fly(script)
    assert h.mqtt.verdicts("bad-1") == ["rejected"]
    assert "fleet.count: must be >= 1, got -3" in h.mqtt.status("bad-1")[0].errors
    assert h.mqtt.verdicts("huge-1") == ["rejected"]
    (huge,) = h.mqtt.status("huge-1")[0].errors
    assert huge.startswith("fleet.count: must be <= 254, got 600")
    assert seen["same"]
    assert seen["ticks"] >= 5  # the guidance flew on
    assert seen["commands"] == []  # no vehicle was told anything new
    assert speeds(seen["flown"]).any()
    assert seen["queued"] == 0
    ((_, result),) = h.done
    assert result.metrics["ended"] == "duration"
    assert h.mqtt.verdicts("first") == ["flying", "done"]


def test_without_serve_an_upload_is_refused_saying_why(daemon_harness: type[Harness]) -> None:
    async def script(h: Harness) -> None:
        h.mqtt.upload("next-1", small_mission_data("next", 3.0))
        await h.sleep(1.0)
        h.daemon.stop("test: enough")

    h = daemon_harness(small_mission("first", 120.0)).fly(script)
    assert h.mqtt.verdicts("next-1") == ["rejected"]
    (why,) = h.mqtt.status("next-1")[0].errors
    assert "flies only the mission it was started with (first)" in why
    assert [m for m, _ in h.done] == ["first"]


def test_a_ground_station_takeover_is_left_alone_until_handed_back(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}

    def set_mode(sysid: int, mode: int) -> mav.Message:
        cmd = protocol.set_mode(mode)
        return protocol.command_long(cmd, sysid, 0)

    async def script(h: Harness) -> None:
        d, fleet, two = h.daemon, h.fleet, h.fleet.vehicle(2)
        await h.sleep(1.0)
        mark = len(fleet.log)
        fleet.from_gcs(set_mode(2, protocol.POSCTL))  # the operator takes sysid 2
        await h.until(lambda: "sysid 2 left the network (operator)" in str(d.sortie.events), "out")
        away = len(fleet.log)
        await h.sleep(3.0)  # a supervisor would have flown it back to OFFBOARD by now
        seen["routed"] = [r.msg.get_srcSystem() for r in fleet.commands(mark, 2)]
        seen["swarmd_to_2"] = command_ids(h, mark, 2)
        seen["mode_while_away"] = two.mode
        seen["away_setpoints"] = fleet.setpoints(away, 2)
        seen["others"] = fleet.setpoints(away, 1)
        fleet.from_gcs(set_mode(2, protocol.OFFBOARD))  # handed back
        await h.until(lambda: "sysid 2 rejoined the network" in str(d.sortie.events), "back")
        back = len(fleet.log)
        await h.sleep(1.0)
        seen["back_setpoints"] = fleet.setpoints(back, 2)
        d.stop("test: enough", land=False)

    h = daemon_harness(small_mission("first", 120.0), gcs=(GCS_ADDR,)).fly(script)
    assert seen["routed"][0] == 254  # the operator's command reached the vehicle, as it came
    assert seen["swarmd_to_2"] == []  # and swarmd did not fight it
    assert seen["mode_while_away"] == protocol.POSCTL
    assert seen["away_setpoints"]
    assert not speeds(seen["away_setpoints"]).any()
    assert speeds(seen["others"]).any()  # the rest of the swarm flew on
    assert speeds(seen["back_setpoints"]).any()
    events = "\n".join(h.done[0][1].events)
    by = f"an operator at {GCS_ADDR[0]}:{GCS_ADDR[1]}"
    assert f"sysid 2 taken over by {by} (set mode POSCTL): held off" in events
    assert "sysid 2 handed back to the swarm" in events
    assert [e.vehicle for e in h.mqtt.events("left_network")] == [1]
    assert [e.vehicle for e in h.mqtt.events("rejoined_network")][-1] == 1
    assert h.done[0][1].metrics["verdict"] == "held"  # left holding: neither done nor aborted
    assert h.fleet.to_gcs  # the fleet's traffic went to the ground station too
    assert all(d.addr == GCS_ADDR for d in h.fleet.to_gcs)
