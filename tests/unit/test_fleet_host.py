"""The fleet host without sockets: its vehicles on in-memory transports, its physics ticked by
hand. The world's own clock (predators, target) starts with the mission, when the first vehicle
enters OFFBOARD; the world's step is compiled before any vehicle is served."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim_autopilot import fleet
from sim_autopilot.fleet import FleetHost
from sim_autopilot.px4 import Mode
from sim_autopilot.transport import MemoryTransport
from swarmd import mavlink as mav
from swarmd.core import jit
from swarmd.core.modes import PredatorMode
from swarmd.core.world import advance_world
from swarmd.daemon.demo import FLEET_READY
from swarmd.mission import mission_from_data
from swarmd.sim.runner import simulate

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
GCS = ("127.0.0.1", 14550)
OFFBOARD = 393216  # PX4 custom_mode of OFFBOARD (main mode 6)


def fig10(**changes: Any) -> dict[str, Any]:
    """Fig. 10: the predators start inside the target's no-go circle and leave it on their own
    (eq. 26), whatever the fleet does, while it is far; no disturbance, so the draws agree."""
    data: dict[str, Any] = json.loads((MISSIONS / "fig10-formation.json").read_text())
    data["disturbance"] = {"bound": 0.0}
    return {**data, **changes}


def host_of(data: dict[str, Any]) -> FleetHost:
    mission = mission_from_data(data)
    host = FleetHost(mission, ("127.0.0.1", 14540), rate_hz=1.0 / mission.dt)
    host.populate([MemoryTransport() for _ in host.slots])
    return host


def enter_offboard(host: FleetHost, index: int, now: float) -> None:
    """What swarmd does: stream (zero) setpoints, then ask for OFFBOARD, over MAVLink."""
    gcs = mav.Codec(255, 190)
    sysid = host.slots[index].sysid
    setpoint = mav.build(
        "SET_POSITION_TARGET_LOCAL_NED", target_system=sysid, target_component=1,
        coordinate_frame=8, type_mask=1479, x=0, y=0, z=0, vx=0, vy=0, vz=0, afx=0, afy=0,
        afz=0, yaw=0, yaw_rate=0, time_boot_ms=0,
    )  # fmt: skip
    for k in range(5):
        host.receive(index, gcs.encode(setpoint), GCS, now - 0.05 * (4 - k))
    mode = mav.build("SET_MODE", target_system=sysid, base_mode=1, custom_mode=OFFBOARD)
    host.receive(index, gcs.encode(mode), GCS, now)


def test_predators_and_target_wait_for_the_first_vehicle_in_offboard() -> None:
    # The fleet right beside a predator: a running world would have it hunting.
    data = fig10()
    data["fleet"] = {**data["fleet"], "count": 4}
    data["fleet"]["layout"] = {"kind": "grid", "center": [60.0, 72.0], "spacing": 4.0}
    host = host_of(data)
    start = host.world.adversaries
    for k in range(1, 101):  # 10 s of bring-up
        host.step(0.1 * k)
    adv = host.world.adversaries
    assert host.mission_start is None
    assert np.array_equal(adv.pred_pose, start.pred_pose)
    assert np.array_equal(adv.target_pose, start.target_pose)
    assert (adv.pred_mode == PredatorMode.IDLE).all()
    assert host.world.k == 0  # the world's clock stands at mission time 0
    enter_offboard(host, 2, 10.05)
    assert host.vehicles[2].state.mode is Mode.OFFBOARD
    assert host.mission_start == 10.05
    host.step(10.1)
    assert host.world.k == 1
    assert not np.array_equal(host.world.adversaries.pred_pose, start.pred_pose)


def test_nothing_is_caught_before_the_mission_starts() -> None:
    """A vehicle brought up on a predator's spot is not caught while the world's clock stands
    still (the issue: UAVs caught before any vehicle reached OFFBOARD); once the mission
    starts, the same spot is a catch."""
    data = fig10()
    start = data["predators"]["agents"][0]["position"]
    data["fleet"] = {**data["fleet"], "count": 2}
    data["fleet"]["layout"] = {"kind": "grid", "center": start, "spacing": 0.5}
    host = host_of(data)
    for k in range(1, 31):  # 3 s of bring-up within a metre of the predator
        host.step(0.1 * k)
    assert host.stats.caught == []
    assert not any(v.state.terminated for v in host.vehicles)
    enter_offboard(host, 0, 3.05)
    host.step(3.1)
    assert host.stats.caught != []


def test_from_mission_time_0_the_predators_fly_as_offline() -> None:
    data = fig10(duration=7.0)
    host = host_of(data)
    for k in range(1, 51):  # 5 s before anyone is in OFFBOARD
        host.step(0.1 * k)
    enter_offboard(host, 0, 5.05)
    live = []
    for k in range(60):
        host.step(5.1 + 0.1 * k)
        live.append(host.world.adversaries.pred_pose.copy())
    offline = simulate(mission_from_data(data)).trajectory
    assert offline is not None
    # The offline fleet flies towards the target meanwhile, still far from the predators.
    assert (offline.predator_mode[1:61] == PredatorMode.IDLE).all()
    moved = np.linalg.norm(
        offline.predator_pose[60, :, :2] - offline.predator_pose[0, :, :2], axis=1
    )
    assert (moved > 1.0).all()  # they leave the no-go circle on their own
    np.testing.assert_allclose(np.array(live), offline.predator_pose[1:61], atol=1e-9)


def test_the_world_step_is_compiled_before_any_vehicle_is_served(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """No vehicle's socket opens (so none answers a heartbeat or accepts ARM) before the
    warm-up has compiled the world's step; then the host says what `swarmd demo` waits for."""
    data = fig10()
    data["fleet"] = {**data["fleet"], "count": 2}
    host = FleetHost(mission_from_data(data), ("127.0.0.1", 9))
    order: list[str] = []
    warm_up = host.warm_up

    def recorded_warm_up() -> None:
        warm_up()
        order.append("compiled")

    open_endpoints = host.open_endpoints

    async def recorded_open(stack: contextlib.AsyncExitStack) -> list[fleet.UdpEndpoint]:
        order.append("socket")  # the vehicles' sockets (or ports), whichever the host has
        return await open_endpoints(stack)

    monkeypatch.setattr(host, "warm_up", recorded_warm_up)
    monkeypatch.setattr(host, "open_endpoints", recorded_open)

    async def serve() -> None:
        ready = asyncio.Event()
        task = asyncio.create_task(host.run(ready))
        await asyncio.wait_for(ready.wait(), 120.0)
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task

    with caplog.at_level(logging.INFO, logger="sim_autopilot.fleet"):
        asyncio.run(serve())
    assert order == ["compiled", "socket"]
    assert f"{FLEET_READY}: 2 vehicles" in [r.getMessage() for r in caplog.records]


@pytest.mark.skipif(not jit.COMPILED, reason="the laws run uncompiled")
def test_the_warm_up_compiles_what_a_physics_tick_runs() -> None:
    host = host_of(fig10())
    host.warm_up()
    compiled = len(advance_world.signatures)
    assert compiled >= 1
    host.step(0.1)  # held world
    enter_offboard(host, 0, 0.15)
    host.step(0.2)  # running world
    assert len(advance_world.signatures) == compiled
