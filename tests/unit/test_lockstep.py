"""Lockstep (sim_autopilot/lockstep.py): the fleet host's StepClock and Gate, swarmd's
WorldClock fed by its roster, and the world held, drawing nothing, until swarmd's first
mission tick says (by its HEARTBEAT) that the mission flies; from then on the world flies as
the offline simulator flies it, draw for draw."""

from __future__ import annotations

import asyncio
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_autopilot import perception
from sim_autopilot.fleet import TARGET_PERIOD, FleetHost
from sim_autopilot.frames import Origin, Pose, geodetic
from sim_autopilot.lockstep import Gate, locked, ready
from sim_autopilot.px4 import Mode
from sim_autopilot.slicehost import SliceHost
from sim_autopilot.state import VehicleState, initial
from sim_autopilot.telemetry import GLOBAL_POSITION_INT, build, due, reschedule
from sim_autopilot.transport import MemoryTransport
from sim_autopilot.worldlink import Result
from swarmd import mavlink as mav
from swarmd.cli.main import main as swarmd_main
from swarmd.clock import HALF_MS, StepClock, WorldClock, settle
from swarmd.daemon import protocol
from swarmd.daemon.loop import GuidanceLoop
from swarmd.errors import LinkError
from swarmd.geodesy import Geodesy
from swarmd.mission import mission_from_data
from swarmd.sim.runner import simulate
from tests.unit.test_daemon_roster import ADDR, attitude, fleet, position, wire
from tests.unit.test_fleet_host import GCS, enter_offboard, fig10

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


# The clocks ---------------------------------------------------------------------------------


def test_a_step_clock_is_the_steps_times_dt_and_its_sleepers_wait_for_them() -> None:
    clock = StepClock(0.1)

    async def run() -> list[float]:
        woke: list[float] = []

        async def sleeper() -> None:
            await clock.sleep_until(0.3)
            woke.append(clock.now())

        task = asyncio.create_task(sleeper())
        for _ in range(5):
            await asyncio.sleep(0)
            clock.advance()
        await task
        return woke

    assert asyncio.run(run()) == [0.30000000000000004]  # 3 * 0.1: woken by the third step
    assert clock.now() == 5 * 0.1  # k * dt, never a sum of dt's


@given(st.lists(st.integers(0, 100_000), max_size=40))
def test_the_world_clock_is_the_newest_time_heard_and_never_goes_back(ms: list[int]) -> None:
    clock = WorldClock(leap=1e9)
    newest = 0
    for m in ms:
        clock.heard(m)
        newest = max(newest, m)
        assert clock.now() == newest / 1000.0


def test_a_leap_too_far_ahead_is_not_believed() -> None:
    clock = WorldClock(leap=30.0)
    clock.heard(10_000)
    clock.heard(10_000 + 31_000)  # one forged or broken stamp: every timeout would fire
    assert clock.now() == 10.0
    assert clock.leaps == 1
    clock.heard(12_000)
    assert clock.now() == 12.0


def test_world_clock_sleepers_wake_in_deadline_order_when_the_world_gets_there() -> None:
    clock = WorldClock()

    async def run() -> list[tuple[str, float]]:
        woke: list[tuple[str, float]] = []

        async def sleeper(name: str, t: float) -> None:
            await clock.sleep_until(t)
            woke.append((name, clock.now()))

        tasks = [asyncio.create_task(sleeper(n, t)) for n, t in (("b", 0.2), ("a", 0.1))]
        await asyncio.sleep(0)
        await asyncio.sleep(0)
        assert woke == []
        clock.heard(100)  # a whole millisecond count: 0.1 s
        await asyncio.sleep(0)
        clock.heard(199)  # within half a millisecond of 0.2? no: 1 ms short
        await asyncio.sleep(0)
        assert woke == [("a", 0.1)]
        clock.heard(250)
        await asyncio.gather(*tasks)
        return woke

    assert asyncio.run(run()) == [("a", 0.1), ("b", 0.25)]


def test_a_deadline_summed_from_periods_has_come_at_the_worlds_step() -> None:
    clock = WorldClock()
    due = sum([0.1] * 147)  # 14.699999999999974: the loop's deadline after 147 periods
    clock.heard(14_700)

    async def run() -> None:
        await asyncio.wait_for(clock.sleep_until(due), 1.0)
        await asyncio.wait_for(clock.sleep_until(14.7 + HALF_MS * 0.9), 1.0)

    asyncio.run(run())


def test_settle_waits_for_the_check_and_gives_up_at_its_timeout() -> None:
    async def run() -> tuple[bool, bool]:
        changed = asyncio.Event()
        box = [False]

        async def later() -> None:
            await asyncio.sleep(0.01)
            box[0] = True
            changed.set()

        task = asyncio.create_task(later())
        got = await settle(changed, lambda: box[0], 5.0)
        await task
        never = await settle(changed, lambda: False, 0.05)
        return got, never

    assert asyncio.run(run()) == (True, False)


# swarmd's clock from its roster ------------------------------------------------------------


def test_swarmds_world_clock_moves_only_on_telemetry_the_roster_uses() -> None:
    r = fleet(1, 2)
    clock = WorldClock()
    r.on_time = clock.heard
    r.handle(0, ADDR, wire(position(5_000), 1), clock.now())
    r.handle(0, ADDR, wire(attitude(5_100), 2), clock.now())
    assert clock.now() == 5.1
    # Not used, so not believed: a stranger's frame, an unknown system, an older stamp.
    r.handle(0, ("10.9.9.9", 14580), wire(position(9_000), 1), clock.now())
    r.handle(0, ADDR, wire(position(9_000), 77), clock.now())
    r.handle(0, ADDR, wire(position(4_000), 1), clock.now())
    assert clock.now() == 5.1


def test_swarmds_heartbeat_is_standby_until_its_mission_flies() -> None:
    standby, active = mav.const("MAV_STATE_STANDBY"), mav.const("MAV_STATE_ACTIVE")
    assert mav.integer(protocol.heartbeat(), "system_status") == standby
    assert mav.integer(protocol.heartbeat(flying=True), "system_status") == active


# The fleet host's gate ----------------------------------------------------------------------


def test_a_vehicle_is_waited_for_while_armed_in_a_stream() -> None:
    host = FleetHost(mission_from_data(fig10()), ("127.0.0.1", 14540), lockstep=True)
    host.populate([MemoryTransport() for _ in host.slots])
    s = host.vehicles[0].state
    assert not locked(s, 0.0, 0.1)  # on the ground, nothing streamed
    enter_offboard(host, 0, 0.0)
    s = host.vehicles[0].state
    assert s.setpoint_times
    assert ready(s, 0.0)
    assert not locked(s, 0.1, 0.1)  # disarmed: nothing to fly
    armed = replace(s, armed=True)
    assert locked(armed, 0.1, 0.1)
    assert not ready(armed, 0.1)
    assert not locked(armed, 0.2 + 1e-3, 0.1)  # no setpoint at the last step: left the stream
    assert not locked(replace(armed, terminated="caught"), 0.1, 0.1)


def test_a_vehicle_terminated_at_a_step_is_waited_for_its_report_of_that_step() -> None:
    """A caught vehicle says so in a HEARTBEAT ahead of its position and attitude of the step
    (sim_autopilot.vehicle.terminate): swarmd's tick still waits for them, or the lost
    vehicle's pose at its loss would be the step before's or this one's by chance of arrival
    (a random mission's lockstep flight recorded one such heading 3.8e-4 rad off the model's)."""
    roster = SimpleNamespace(
        size=2, position_ms=np.full(2, 100.0), attitude_ms=np.full(2, 100.0),
        terminated=np.array([False, True]),
    )  # fmt: skip
    sortie = SimpleNamespace(
        streaming=np.ones(2, dtype=bool), mission=SimpleNamespace(dt=0.1),
        timing=SimpleNamespace(step_waits=0),
    )  # fmt: skip
    clock = WorldClock()

    async def run() -> tuple[bool, bool, int]:
        loop = SimpleNamespace(roster=roster)
        task = asyncio.create_task(GuidanceLoop.step_reported(loop, clock, sortie, 0.2))  # type: ignore[arg-type]
        await asyncio.sleep(0.01)
        roster.position_ms[:] = 200.0
        roster.attitude_ms[0] = 200.0  # vehicle 1's attitude of the step not in yet
        clock.changed.set()
        await asyncio.sleep(0.05)
        waited = not task.done()
        roster.attitude_ms[1] = 200.0
        clock.changed.set()
        await asyncio.wait_for(task, 1.0)
        return waited, task.done(), sortie.timing.step_waits

    assert asyncio.run(run()) == (True, True, 0)


def test_the_gate_waits_for_every_locked_vehicles_setpoint_or_its_timeout() -> None:
    class V:
        def __init__(self, times: tuple[float, ...]) -> None:
            self.times = times

        @property
        def state(self) -> VehicleState:
            s = initial(1, Origin(47.0, 8.0, 400.0), Pose(0.0, 0.0, 0.0, 10.0), 0.0)
            return replace(s, armed=True, mode=Mode.OFFBOARD, setpoint_times=self.times)

    async def run() -> tuple[bool, bool, bool, int]:
        gate = Gate(wait=0.2)
        a, b = V((0.9,)), V((0.9,))
        free = await gate.wait([V(())], [True], 1.0, 0.1)  # nobody streamed: not waited for

        async def arrive() -> None:
            await asyncio.sleep(0.01)
            a.times = (0.9, 1.0)
            gate.heard()
            await asyncio.sleep(0.01)
            b.times = (0.9, 1.0)
            gate.heard()

        task = asyncio.create_task(arrive())
        both = await gate.wait([a, b], [True, True], 1.0, 0.1)
        await task
        timeouts = gate.timeouts
        quiet = await gate.wait([V((1.0,))], [True], 1.1, 0.1)  # its controller went quiet
        return free, both and timeouts == 0, quiet, gate.timeouts

    assert asyncio.run(run()) == (False, True, True, 1)


# The world held until swarmd's mission flies -----------------------------------------------


def lockstep_host(data: dict[str, Any]) -> FleetHost:
    host = FleetHost(mission_from_data(data), ("127.0.0.1", 14540), lockstep=True)
    host.populate([MemoryTransport() for _ in host.slots])
    return host


def swarmd_heartbeat(flying: bool, type_: str = "MAV_TYPE_ONBOARD_CONTROLLER") -> bytes:
    beat = protocol.heartbeat(flying)
    beat.type = mav.const(type_)
    return mav.Codec(255, 191).encode(beat)


def test_the_world_stands_still_and_draws_nothing_until_swarmds_mission_flies() -> None:
    data = fig10(disturbance={"bound": 0.1})
    host = lockstep_host(data)
    assert host.dt == host.mission.dt  # one physics step per guidance tick
    start = host.world.adversaries.pred_pose.copy()
    rng = host.rng.bit_generator.state
    for k in range(1, 31):
        enter_offboard(host, 0, 0.1 * k)  # in OFFBOARD: not the mission's start here
        host.receive(0, swarmd_heartbeat(False), GCS, 0.1 * k)  # STANDBY
        host.receive(0, swarmd_heartbeat(True, "MAV_TYPE_GCS"), GCS, 0.1 * k)  # QGC: ACTIVE
        host.step(0.1 * k)
    assert host.mission_start is None
    assert host.rng.bit_generator.state == rng
    assert np.array_equal(host.world.adversaries.pred_pose, start)
    assert host.world.k == 0


def test_from_swarmds_first_tick_the_world_flies_as_offline_draw_for_draw() -> None:
    """With a disturbance on, the predators' poses depend on every draw: equal to the offline
    simulator's tick for tick only if the world's first draw is the offline first."""
    data = fig10(duration=6.0, disturbance={"bound": 0.1})
    host = lockstep_host(data)
    for k in range(1, 21):
        host.step(0.1 * k)  # bring-up: held
    host.receive(0, swarmd_heartbeat(True), GCS, 2.0)  # swarmd's tick 0, read at 2.0
    live = []
    for k in range(50):
        host.step(2.0 + 0.1 * (k + 1))
        live.append(host.world.adversaries.pred_pose.copy())
    assert host.mission_start == pytest.approx(2.0)
    offline = simulate(mission_from_data(data)).trajectory
    assert offline is not None
    np.testing.assert_allclose(np.array(live), offline.predator_pose[1:51], atol=1e-9)


def target_reports(host: FleetHost, steps: int, t0: float) -> list[int]:
    """How many ADSB_VEHICLE reports of the target vehicle 0 sent at each of `steps` steps."""
    port = host.vehicles[0].transport
    assert isinstance(port, MemoryTransport)
    codec = mav.Codec(255, 190)
    out = []
    for k in range(steps):
        port.sent.clear()
        host.step(t0 + 0.1 * (k + 1))
        msgs = [m for data, _ in port.sent for m in codec.parse(data).messages]
        out.append(sum(m.get_type() == "ADSB_VEHICLE" and mav.integer(m, "ICAO_address")
                       == perception.ICAO_TARGET for m in msgs))  # fmt: skip
    return out


def test_under_lockstep_every_vehicle_reports_the_target_at_every_step() -> None:
    """swarmd under lockstep counts a report as a measurement only at its own step (as the
    model measures the target at every tick), so the target is reported every step there; in
    real time every TARGET_PERIOD."""
    host = lockstep_host(fig10())
    host.receive(0, swarmd_heartbeat(True), GCS, 0.0)  # the mission flies from the next step
    assert target_reports(host, 12, 0.0)[1:] == [1] * 11
    free = FleetHost(mission_from_data(fig10()), ("127.0.0.1", 14540))
    free.populate([MemoryTransport() for _ in free.slots])
    enter_offboard(free, 0, 0.0)
    every = round(TARGET_PERIOD / 0.1)
    assert target_reports(free, 12, 0.0) == [int(k % every == 0) for k in range(12)]


def test_an_unsigned_heartbeat_does_not_start_a_signed_world() -> None:
    key = mav.signing_key("lockstep")
    host = FleetHost(mission_from_data(fig10()), ("127.0.0.1", 14540), lockstep=True,
                     signing_key=key)  # fmt: skip
    host.populate([MemoryTransport() for _ in host.slots])
    host.receive(0, swarmd_heartbeat(True), GCS, 0.0)
    host.step(0.1)
    assert host.mission_start is None
    signed = mav.Codec(255, 191, key=key).encode(protocol.heartbeat(True))
    host.receive(0, signed, GCS, 0.1)
    host.step(0.2)
    assert host.mission_start == pytest.approx(0.1)


# A link process under lockstep (the fleet over several processes) --------------------------


class Up:
    silent = False  # a link process's endpoint, as its gate reads it


def link_host(data: dict[str, Any]) -> SliceHost:
    mission = mission_from_data(data)
    hosted = range(20, mission.fleet.count)
    link = SliceHost(mission, ("127.0.0.1", 14540), ("127.0.0.1", 9), hosted, lockstep=True)
    link.populate([MemoryTransport() for _ in link.slots])
    link.endpoints = [Up() for _ in link.slots]  # what its gate reads of them
    return link


def sent(link: SliceHost, index: int) -> list[mav.Message]:
    """What vehicle `index` of the link process sent, in order."""
    transport = link.vehicles[index].transport
    assert isinstance(transport, MemoryTransport)
    codec = mav.Codec(255, 190)
    return [m for data, _ in transport.sent for m in codec.parse(data).messages]


def test_a_link_process_follows_the_worlds_ticks_and_tells_it_what_it_heard() -> None:
    link = link_host(fig10())
    n = len(link.vehicles)

    async def run() -> None:
        assert not await link.step_request(1)  # nobody in a stream: not waited for
        assert link.clock.now() == 0.1  # the world's time of tick 1, before its outcome
        assert not link.commands(1, None).active
        link.outcome(Result(1, np.zeros((n, 3)), np.full(n, -1, np.int32), None, None))
        with pytest.raises(LinkError, match="REQUEST for tick 3 under lockstep, expected 2"):
            await link.step_request(3)
        enter_offboard(link, 0, 0.1)  # a setpoint at 0.1: in swarmd's stream
        sim = link.vehicles[0]
        sim.state = replace(sim.state, armed=True)
        link.receive(0, swarmd_heartbeat(True), GCS, 0.1)  # swarmd's first mission tick
        assert await link.step_request(2)  # waited for (its setpoint was there)
        assert link.commands(2, None).active
        # The world says the mission started with tick 2 (read at 0.1): mission time 0.1.
        before = [len(sent(link, i)) for i in range(n)]
        link.outcome(Result(2, np.zeros((n, 3)), np.full(n, -1, np.int32), None, 0.1))
        # Every vehicle's streams start again with the mission's step (its 1 Hz heartbeat,
        # sent at 0.1, too), stamped with the world's time.
        for i in range(n):
            new = sent(link, i)[before[i] :]
            assert "HEARTBEAT" in [m.get_type() for m in new]
            positions = [m for m in new if m.get_type() == "GLOBAL_POSITION_INT"]
            assert [mav.integer(m, "time_boot_ms") for m in positions] == [200]

    asyncio.run(run())
    assert link.mission_start == pytest.approx(0.1)
    assert link.mission_time(0.0) == 0.1


# Telemetry on a stepped clock ---------------------------------------------------------------


def test_on_a_stepped_clock_a_stream_at_the_step_rate_sends_every_step() -> None:
    host = lockstep_host(fig10())
    s = reschedule(host.vehicles[0].state, GLOBAL_POSITION_INT, 0.1, 0.0)
    sent = []
    for k in range(1, 400):
        now = k * 0.1
        s, ids = due(s, now)
        if GLOBAL_POSITION_INT in ids:
            sent.append(mav.integer(build(GLOBAL_POSITION_INT, s, host.vehicles[0].pose, now),
                                    "time_boot_ms"))  # fmt: skip
    assert sent == [100 * k for k in range(1, 400)]  # every step, stamped to the millisecond


# The command lines --------------------------------------------------------------------------


def test_lockstep_refuses_what_it_cannot_do(capsys: pytest.CaptureFixture[str]) -> None:
    mission = str(MISSIONS / "fig10-formation.json")
    code = swarmd_main(["run", "--mission", mission, "--lockstep", "--time-scale", "2"])
    assert code == 2
    assert "--lockstep: the world's steps set the pace; no --time-scale" in capsys.readouterr().err


# Where a vehicle is does not depend on how high it flies ------------------------------------


@given(st.floats(-2000.0, 2000.0), st.floats(-2000.0, 2000.0), st.floats(0.0, 120.0))
def test_a_vehicles_world_position_does_not_move_with_its_altitude(
    x: float, y: float, alt: float
) -> None:
    """The simulator's lat/lon of (x, y) is the same at any altitude, and swarmd reads (x, y)
    back from lat/lon alone: two flights that only took off differently (the altitude is not
    in the planar model) see the same positions, to the bit."""
    origin = Origin(47.397742, 8.545594, 488.0)
    lat, lon, amsl = geodetic(origin, x, y, alt)
    assert (lat, lon) == geodetic(origin, x, y, 0.0)[:2]
    assert amsl == origin.alt + alt
    back = Geodesy(origin.lat, origin.lon, origin.alt).world(np.array([lat]), np.array([lon]))
    np.testing.assert_allclose(back[0], (x, y), atol=2e-4)  # the tangent plane's curvature
