"""The offline run through the wire (swarmd.sim.wire) reads the world as swarmd reads the
simulated vehicles' reports of it, and flies the guidance's commands as the vehicles fly
swarmd's setpoints: each piece against the real builders and readers, over MAVLink frames.
The whole run is the lockstep live flight's to the last bit:
tests/integration/test_lockstep_flight.py."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_autopilot import perception, telemetry, vehicle
from sim_autopilot.fleet import FleetHost
from sim_autopilot.frames import Pose, with_geodetic
from sim_autopilot.px4 import LandedState, Mode
from sim_autopilot.transport import MemoryTransport
from swarmd import mavlink as mav
from swarmd.core.fleet import FleetObservation
from swarmd.core.world import World, step
from swarmd.daemon.contacts import Contacts
from swarmd.mission import (
    fleet_poses,
    load_mission,
    mission_from_data,
    predator_poses,
    target_pose,
    world_params,
)
from swarmd.sim.runner import simulate
from swarmd.sim.wire import Wire
from tests.unit.test_daemon_roster import ADDR, fleet, wire
from tests.unit.test_fleet_host import fig10

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
WIRE = Wire.of(mission_from_data(fig10()))
GEODESY = WIRE.geodesy
coord = st.floats(-3000.0, 3000.0, allow_nan=False)
heading = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(coord, coord, heading), min_size=1, max_size=8))
def test_a_pose_through_the_wire_is_what_swarmd_reads_of_the_vehicles_report(
    poses: list[tuple[float, float, float]],
) -> None:
    """The vehicles' GLOBAL_POSITION_INT and ATTITUDE (sim_autopilot.telemetry), framed and
    read by swarmd's roster: the roster's poses are the wire's, bit for bit."""
    host = FleetHost(mission_from_data(fig10()), ("127.0.0.1", 14540))
    state = host._vehicle(host.slots[0], MemoryTransport(), 0.0).state
    sysids = list(range(1, len(poses) + 1))
    roster = fleet(*sysids)
    roster.geodesy = GEODESY
    located = with_geodetic(host.origin, [Pose(x, y, h, 20.0) for x, y, h in poses])
    for sysid, pose in zip(sysids, located, strict=True):
        s = replace(state, sysid=sysid)
        for msg in (telemetry.global_position_int(s, pose, 1.0), telemetry.attitude(s, pose, 1.0)):
            roster.handle(0, ADDR, wire(msg, sysid), 1.0)
    assert np.array_equal(roster.poses(), WIRE.poses(np.array(poses)))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(coord, coord), min_size=1, max_size=5))
def test_a_contact_through_the_wire_is_what_swarmd_measures_of_its_report(
    points: list[tuple[float, float]],
) -> None:
    """ADSB_VEHICLE as the vehicles build it (sim_autopilot.perception), framed and folded into
    swarmd's contacts at its own step: each measurement is the wire's position, bit for bit."""
    n_pred = len(points) - 1
    host = FleetHost(mission_from_data(fig10()), ("127.0.0.1", 14540))
    raw = [
        perception.Contact(perception.ICAO_PREDATOR + q, f"PRED{q + 1}", x, y, 0.0, 0.0, 20.0)
        for q, (x, y) in enumerate(points[:-1])
    ]
    x, y = points[-1]
    raw.append(perception.Contact(perception.ICAO_TARGET, "TARGET", x, y, 0.0, 0.0, 20.0))
    located = with_geodetic(host.origin, [Pose(c.x, c.y, 0.0, c.alt) for c in raw])
    c = Contacts(n_pred, np.zeros(2), GEODESY, stepped=True)
    for contact, p in zip(raw, located, strict=True):
        msg = wire(perception.adsb_vehicle(host.origin, replace(contact, geo=p.geo)), 1)
        c.report(
            mav.integer(msg, "ICAO_address"), mav.integer(msg, "flags"), mav.integer(msg, "lat"),
            mav.integer(msg, "lon"), mav.integer(msg, "heading"),
            mav.integer(msg, "hor_velocity"), 5.0, vehicle=0,
        )  # fmt: skip
    picture = c.picture(5.0, vehicles=1)
    assert picture.meas_seen.all()
    assert np.array_equal(picture.meas_pos[0], WIRE.positions(np.array(points)))


def offboard_vehicle() -> tuple[vehicle.VehicleState, Pose, int]:
    """Vehicle 0 of a fig10 fleet as the fleet host makes it, armed in OFFBOARD in the air."""
    host = FleetHost(mission_from_data(fig10()), ("127.0.0.1", 14540))
    sim = host._vehicle(host.slots[0], MemoryTransport(), 0.0)
    state = replace(sim.state, armed=True, mode=Mode.OFFBOARD, landed=LandedState.IN_AIR)
    return state, sim.pose, host.slots[0].sysid


limits = world_params(mission_from_data(fig10())).fleet
beyond = st.floats(-2.0, 2.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    st.one_of(beyond.map(lambda f: f * limits.speed_max), st.sampled_from([limits.speed_max])),
    st.one_of(
        beyond.map(lambda f: f * limits.yaw_rate_max),
        st.sampled_from([limits.yaw_rate_max, -limits.yaw_rate_max]),
    ),
)
def test_commands_through_the_wire_are_what_the_vehicle_flies_of_swarmds_setpoint(
    u1: float, u2: float
) -> None:
    """swarmd's setpoint frame (its bulk encoder, MAVLink's yaw rate -u2) handled by the
    simulated vehicle: the (u1, u2) it stores to fly are the wire's, bit for bit, saturated
    turns (float32 rounds the model's limit up) and commands beyond the limits included."""
    state, pose, sysid = offboard_vehicle()
    (frame,) = mav.Codec(255, 190).encode_velocity_setpoints(
        [sysid], 1000, np.array([u1]), np.array([-u2]), np.zeros(1)
    )
    (msg,) = mav.Codec(sysid, 1).parse(frame).messages
    state, _ = vehicle.handle(state, msg, 1.0, pose)
    assert state.setpoint is not None
    f1, f2 = WIRE.flown(np.array([u1]), np.array([u2]))
    assert (state.setpoint.u1, state.setpoint.u2) == (f1[0], f2[0])


class Passing:
    """A link that carries everything as it is."""

    def seen(self, obs: FleetObservation) -> FleetObservation:
        return obs

    def flown(self, u1: np.ndarray, u2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return u1, u2


def test_a_link_that_keeps_everything_flies_the_models_own_step() -> None:
    """The link's door in swarmd.core.world.step (the guidance called between the sensing and
    the world's advance) is the compiled world step's when the link changes nothing."""
    mission = load_mission(MISSIONS / "attack.json")
    params = world_params(mission)
    world = World.initial(fleet_poses(mission), predator_poses(mission), target_pose(mission))
    plain = world
    for _ in range(150):
        plain, _ = step(plain, params, mission.dt)
        world, _ = step(world, params, mission.dt, link=Passing())
    assert np.array_equal(plain.fleet_pose, world.fleet_pose)
    assert np.array_equal(plain.adversaries.pred_pose, world.adversaries.pred_pose)


def test_the_run_through_the_wire_is_the_models_to_the_wires_resolution_and_says_so() -> None:
    """Over the first seconds (before the attack makes metres of any centimetre) the run
    through the wire is the model's own to about MAVLink's 1.1 cm, not the same, and its
    metrics say which it was; it is deterministic like any run."""
    mission = load_mission(MISSIONS / "attack.json").model_copy(update={"duration": 5.0})
    model, through = simulate(mission), simulate(mission, wire=True)
    assert model.trajectory is not None
    assert through.trajectory is not None
    dev = np.linalg.norm(
        model.trajectory.fleet_pose[:, :, :2] - through.trajectory.fleet_pose[:, :, :2], axis=2
    )
    assert 0.0 < dev.max() <= 0.02
    assert (model.metrics["wire"], through.metrics["wire"]) == (False, True)
    again = simulate(mission, wire=True)
    assert again.trajectory is not None
    assert np.array_equal(again.trajectory.fleet_pose, through.trajectory.fleet_pose)
