"""Honest verdicts of the whole daemon (no socket, no broker: tests/fakes.py): a queued mission
takes the vehicles that can fly; every `aborted` says why; "landed" only when the vehicles
report it; a mission that lost its fleet or its clock is not `done`; a vehicle whose bring-up
failed is retried while the mission flies."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from swarmd.cli.run import EXIT_FAILURE, EXIT_OK, _exit_code
from swarmd.daemon import protocol
from swarmd.daemon.finish import verdict
from swarmd.daemon.tick import BODY_HORIZON
from swarmd.mqtt.payloads import Summary
from tests.fakes import Harness, speeds
from tests.integration.small import small_mission, small_mission_data


def aborted_status(h: Harness, mission_id: str) -> tuple[str, ...]:
    """The errors of the mission's `aborted` status (which must be its last)."""
    status = h.mqtt.status(mission_id)
    assert status[-1].state == "aborted", [s.state for s in status]
    return status[-1].errors


def events(h: Harness, index: int = 0) -> str:
    return "\n".join(h.done[index][1].events)


# A queued mission takes the vehicles that can fly ------------------------------------------


def test_a_queued_mission_flies_the_vehicles_that_can_and_says_who_cannot(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        d, fleet = h.daemon, h.fleet
        await h.sleep(1.0)
        fleet.vehicle(1).terminated = True
        fleet.vehicle(2).silent = True
        await h.until(lambda: bool(d.roster.terminated[0]), "sysid 1 terminated")
        await h.sleep(2.0)  # sysid 2 silent past the link timeout
        h.mqtt.upload("next-1", small_mission_data("next", 3.0))
        h.mqtt.command("start")
        await h.until(lambda: len(h.done) == 2, "the next mission ends")
        seen["fleet"] = list(d.roster.keys)

    h = daemon_harness(small_mission("first", 120.0), serve=True).fly(script)
    assert seen["fleet"] == [(0, 3), (0, 4)]  # not the first by system id: the live ones
    (_, flown) = h.done[1]
    assert flown.metrics["vehicles_flown"] == 2
    text = events(h, 1)
    assert "only 2 of 4 vehicles can fly; flying with them" in text
    assert "sysid 1: terminated" in text
    assert "sysid 2: not heard for" in text
    assert h.mqtt.verdicts("next-1") == ["queued", "flying", "done"]


def test_a_queued_mission_with_no_vehicle_that_can_fly_is_aborted_saying_why(
    daemon_harness: type[Harness],
) -> None:
    async def script(h: Harness) -> None:
        for v in h.fleet.vehicles:
            v.terminated = True
        await h.until(lambda: len(h.done) == 1, "the first mission ends: its fleet is lost")
        h.mqtt.upload("next-1", small_mission_data("next", 3.0))
        await h.until(lambda: len(h.done) == 2, "the next mission ends")

    h = daemon_harness(small_mission("first", 120.0), serve=True).fly(script)
    (first,) = aborted_status(h, "first")
    assert first.startswith("fleet lost")
    assert h.done[0][1].metrics["ended"].startswith("fleet lost")
    (why,) = aborted_status(h, "next-1")
    assert why.startswith("not flown: no vehicle can fly: sysid 1: terminated")
    assert h.done[1][1].metrics["vehicles_flown"] == 0


def test_a_queued_mission_none_of_whose_vehicles_comes_up_is_aborted_saying_why(
    daemon_harness: type[Harness],
) -> None:
    async def script(h: Harness) -> None:
        await h.until(lambda: len(h.done) == 1, "the first mission ends, landed")
        for v in h.fleet.vehicles:
            v.ignore[protocol.CMD_TAKEOFF] = 3  # every try of the next bring-up's TAKEOFF
        h.mqtt.upload("next-1", small_mission_data("next", 3.0))
        await h.until(lambda: len(h.done) == 2, "the next mission ends")

    h = daemon_harness(small_mission("first", 1.0), serve=True).fly(script)
    (why,) = aborted_status(h, "next-1")
    assert why.startswith("not flown: no vehicle reached OFFBOARD: sysid 1: TAKEOFF: no ack")
    assert h.done[1][1].metrics["ended"] == why


def test_a_run_none_of_whose_vehicles_comes_up_is_aborted_with_its_metrics_and_fails(
    daemon_harness: type[Harness],
) -> None:
    """Under 40 % loss no vehicle reached OFFBOARD: `swarmd run` exited 1 with a traceback's
    message and wrote no metrics.json, so the fault table had no verdict for it."""
    h = daemon_harness(small_mission("nobody", 10.0))
    for v in h.fleet.vehicles:
        v.ignore[protocol.CMD_TAKEOFF] = 1_000

    async def script(h: Harness) -> None:
        await h.until(lambda: len(h.done) == 1, "the mission ends, not flown")

    h.fly(script)
    m = h.done[0][1].metrics
    assert m["verdict"] == "aborted"
    assert m["reasons"][0].startswith("not flown: no vehicle reached OFFBOARD: sysid 1: TAKEOFF")
    assert m["vehicles_flown"] == 0
    assert _exit_code(m["ended"]) == EXIT_FAILURE


# False successes ----------------------------------------------------------------------------


def test_a_fleet_whose_links_all_went_silent_is_lost_and_never_said_landed(
    daemon_harness: type[Harness],
) -> None:
    async def script(h: Harness) -> None:
        await h.sleep(1.0)
        for v in h.fleet.vehicles:
            v.silent = True
        await h.until(lambda: len(h.done) == 1, "the mission ends")

    h = daemon_harness(small_mission("first", 60.0)).fly(script)
    result = h.done[0][1]
    ended = result.metrics["ended"]
    assert ended.startswith("fleet lost at ")
    assert "no vehicle heard for" in ended
    assert result.metrics["verdict"] == "aborted"
    assert result.trajectory.t[-1] < 30.0  # not flown on to the duration
    (why,) = aborted_status(h, "first")
    assert why == ended
    assert h.mqtt.verdicts("first") == ["flying", "aborted"]
    assert h.mqtt.phases()[-1] == ("first", "aborted")
    text = events(h)
    assert "none of the 4 vehicles reported landing" in text
    assert "  landed" not in text
    assert _exit_code(ended) == EXIT_FAILURE


def test_a_mission_that_reaches_its_duration_with_no_vehicle_heard_is_not_done(
    daemon_harness: type[Harness],
) -> None:
    async def script(h: Harness) -> None:
        await h.sleep(0.5)
        for v in h.fleet.vehicles:
            v.silent = True
        await h.until(lambda: len(h.done) == 1, "the mission ends")

    h = daemon_harness(small_mission("first", 2.6)).fly(script)  # ends before the grace
    ended = h.done[0][1].metrics["ended"]
    assert ended.startswith("fleet lost at the duration")
    assert aborted_status(h, "first") == (ended,)
    assert _exit_code(ended) == EXIT_FAILURE


def test_landed_counts_only_the_vehicles_that_report_landing(
    daemon_harness: type[Harness],
) -> None:
    async def script(h: Harness) -> None:
        h.fleet.vehicle(2).ignore[protocol.CMD_LAND] = 99
        await h.until(lambda: len(h.done) == 1, "the mission ends")

    h = daemon_harness(small_mission("first", 2.0)).fly(script)
    text = events(h)
    assert "landed: 3 of 4; 1 did not report landing: sysid 2: LAND: no ack" in text
    assert h.done[0][1].metrics["landed"] == 3
    assert h.mqtt.verdicts("first") == ["flying", "done"]
    assert _exit_code(h.done[0][1].metrics["ended"]) == EXIT_OK


def test_a_mission_whose_loop_stalled_past_the_link_timeout_lost_its_clock(
    daemon_harness: type[Harness],
) -> None:
    async def script(h: Harness) -> None:
        await h.sleep(1.0)
        time.sleep(0.4)  # the event loop stalls: 4 mission seconds at 10x, no tick flies
        await h.until(lambda: len(h.done) == 1, "the mission ends")

    h = daemon_harness(small_mission("first", 14.0)).fly(script)
    ended = h.done[0][1].metrics["ended"]
    assert ended.startswith("lost its clock: a stall of ")
    assert aborted_status(h, "first") == (ended,)
    assert h.done[0][1].metrics["verdict"] == "aborted"
    assert _exit_code(ended) == EXIT_FAILURE


def test_the_verdict_rule() -> None:
    steady = np.arange(50) * 0.1
    ok = {"ended": "duration", "heard": True, "t": 4.9, "link_timeout": 1.5, "return_home": False}
    assert verdict(times=steady, dt=0.1, **ok) == ("done", ())
    every_other = np.arange(0, 99, 2) * 0.1  # 50 ticks of 99 periods: 49 skipped
    assert verdict(times=every_other, dt=0.1, **ok) == ("done", ())
    one_in_three = np.arange(0, 100, 3) * 0.1  # 34 ticks of 100 periods
    phase, (why,) = verdict(times=one_in_three, dt=0.1, **ok)
    assert (phase, why) == ("aborted", "lost its clock: 66 of 100 periods skipped")
    gap = np.append(steady, 4.9 + 1.7)  # a stall of 1.6 s > 1.5 s
    phase, (why,) = verdict(times=gap, dt=0.1, **ok)
    assert (phase, why) == ("aborted", "lost its clock: a stall of 1.6 s (link timeout 1.5 s)")
    assert verdict(times=np.append(steady, 4.9 + 1.5), dt=0.1, **ok) == ("done", ())
    lost = {**ok, "heard": False}
    phase, (why,) = verdict(times=steady, dt=0.1, **lost)
    assert (phase, why) == ("aborted", "fleet lost at the duration: no vehicle heard")
    phase, (why,) = verdict(times=steady, dt=0.1, **{**ok, "ended": "fleet lost"})
    assert why == "fleet lost at 4.9 s: every vehicle flown is terminated"
    phase, reasons = verdict(times=steady, dt=0.1, **{**ok, "ended": "signal SIGTERM"})
    assert (phase, reasons) == ("aborted", ("signal SIGTERM",))
    gathered = {**ok, "ended": "gathered on the target"}
    assert verdict(times=steady, dt=0.1, **gathered) == ("done", ())
    assert verdict(times=np.zeros(0), dt=0.1, **gathered) == ("done", ())


# Bring-up retried while the mission flies ---------------------------------------------------


def test_a_failed_bring_up_is_retried_with_backoff_and_the_vehicle_joins(
    daemon_harness: type[Harness],
) -> None:
    seen: dict[str, Any] = {}
    # Each bring-up's ARM is sent TRIES (3) times: sysid 3 fails twice, then comes up; sysid 4
    # never does, and once terminated is tried no more.
    mission = small_mission("first", 200.0)
    h = daemon_harness(mission)
    h.fleet.vehicle(3).ignore[protocol.CMD_ARM] = 6
    h.fleet.vehicle(4).ignore[protocol.CMD_ARM] = 10_000

    async def script(h: Harness) -> None:
        d, three = h.daemon, h.fleet.vehicle(3)
        three.x += 20.0  # carried away on the ground while it would not arm
        await h.until(lambda: bool(d.sortie.flying[2]), "sysid 3 comes up", timeout=30)
        seen["pose_at_join"] = d.roster.poses()[2, :2].copy()
        mark = len(h.fleet.log)
        await h.until(lambda: bool(d.sortie.carry.was_active[2]), "sysid 3 joins", timeout=10)
        seen["ref"] = d.sortie.carry.memory.tracker.ref[2].copy()
        await h.sleep(2.0)
        seen["flown"] = h.fleet.setpoints(mark, 3)
        h.fleet.vehicle(4).terminated = True
        await h.until(lambda: bool(d.roster.terminated[3]), "sysid 4 terminated")
        await h.until(lambda: 3 not in d.sortie.recovering, "a try under way ends")
        quiet = len(h.fleet.log)
        await h.sleep(25.0)  # longer than the backoff's cap
        seen["to_4"] = h.fleet.commands(quiet, 4)
        seen["failures"] = dict(d.sortie.failures)
        d.stop("test: enough")

    h.fly(script)
    text = events(h)
    assert "sysid 3: not flying: ARM: no ack" in text
    assert "sysid 3: bring-up try 2 failed: ARM: no ack; next try in 2 s" in text
    assert "sysid 3: up at bring-up try 3: joins the network" in text
    assert "sysid 4: bring-up try 2 failed: ARM: no ack; next try in 2 s" in text
    assert speeds(seen["flown"]).any()  # the guidance flies it
    assert np.allclose(seen["ref"], seen["pose_at_join"], atol=1.0)  # a memory of its own pose
    assert seen["to_4"] == []  # terminated: not retried
    assert list(seen["failures"]) == ["sysid 4"]
    assert h.done[0][1].metrics["bring_up_failures"] == {"sysid 4": seen["failures"]["sysid 4"]}
    assert h.done[0][1].metrics["vehicles_flown"] == 3


# Survivors live: not terminated, in the network or not -------------------------------------


def test_a_vehicle_out_of_the_network_at_the_end_is_a_survivor_a_terminated_one_is_not(
    daemon_harness: type[Harness],
) -> None:
    """Live, a caught vehicle reports flight termination; one whose link is silent at the
    last tick is still in the air, unless nothing was heard of it for the body horizon (a dead
    process: gone). The offline count (not INACTIVE at the last tick) called every vehicle out
    of the network caught, in metrics.json and in MQTT's summary."""

    async def script(h: Harness) -> None:
        d = h.daemon
        await h.sleep(2.0)
        h.fleet.vehicle(4).silent = True  # gone by the end
        h.fleet.vehicle(1).terminated = True
        await h.until(lambda: bool(d.roster.terminated[0]), "sysid 1 terminated")
        await h.sleep(BODY_HORIZON)
        h.fleet.vehicle(2).silent = True
        await h.sleep(3.0)  # sysid 2 out of the network, and a summary published since
        d.stop("test over")

    h = daemon_harness(small_mission("survivors", 120.0)).fly(script)
    m = h.done[0][1].metrics
    assert (m["survivors"], m["inactivated"], m["gone_silent"]) == (2, 1, 1)
    assert m["in_network_at_end"] == 1
    summaries = [p for p in h.mqtt.published if isinstance(p, Summary) and p.survivors > 0]
    assert summaries[-1].survivors == 3  # live, only the terminated are known lost
