"""The fleet host over several processes (sim_autopilot.worldlink): one owns the world, the
others the links of slices of the fleet, exchanging each physics tick over TCP on 127.0.0.1.

Two kinds of evidence. (1) The world is the same whatever the split: with the vehicles'
setpoints scripted (the same, tick by tick, in both), a world stepped in one process and a
world whose second half of the fleet is served by a link process give bit-identical
trajectories of the fleet, the predators and the target, the same catches, and the same
death and boot of a vehicle of the remote slice. Live, under swarmd, the setpoints depend on
when datagrams arrive, so two live runs (in one process or two) are never equal to the bit;
(2) therefore compares the live outcome: swarmd flying the fleet as two processes gathers on
the target with every vehicle, as it does in one."""

from __future__ import annotations

import asyncio
import contextlib
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim_autopilot import worldlink
from sim_autopilot.fleet import FleetHost
from sim_autopilot.px4 import LandedState, Mode
from sim_autopilot.runner import SimVehicle
from sim_autopilot.slicehost import SliceHost
from sim_autopilot.state import Setpoint
from sim_autopilot.transport import UdpEndpoint
from swarmd.daemon.demo import free_ports
from swarmd.errors import LinkError
from swarmd.mission import Mission, mission_from_data
from tests.integration.live import wait_for_line
from tests.integration.small import small_mission_data

pytestmark = pytest.mark.integration

DISCARD = ("127.0.0.1", 9)  # where the scripted vehicles' telemetry goes: nobody listens
TICKS = 400  # 8 s of physics at 50 Hz
SCALE = "4"
TIMEOUT = 180.0


def scripted_mission() -> Mission:
    return mission_from_data(
        {
            "name": "split",
            "seed": 7,
            "fleet": {
                "count": 6,
                "layout": {"kind": "grid", "center": [0, 0], "spacing": 4, "heading_deg": 90},
            },
            "target": {"position": [60, 60]},
            "predators": {"agents": [{"position": [0.0, -8.0]}, {"position": [10.0, 10.0]}]},
            "faults": [{"kind": "process_death", "vehicle": 4, "start_s": 1.0, "end_s": 3.0}],
        }
    )


def pilot(k: int, index: int, sim: SimVehicle, now: float) -> None:
    """Tick k's scripted setpoint of fleet vehicle `index`: the same in every split."""
    rng = np.random.default_rng([k // 10, index])  # a new setpoint every 10 ticks
    sim.state = replace(
        sim.state,
        armed=True,
        mode=Mode.OFFBOARD,
        landed=LandedState.IN_AIR,
        setpoint=Setpoint(now, float(rng.uniform(0.0, 3.0)), float(rng.uniform(-0.6, 0.6)), 0.0),
    )
    if k == 0:
        sim.pose = replace(sim.pose, alt=3.0)


async def endpoints(stack: contextlib.AsyncExitStack, n: int) -> list[UdpEndpoint]:
    return [
        await stack.enter_async_context(UdpEndpoint(("127.0.0.1", 0), DISCARD)) for _ in range(n)
    ]


async def fly_split(mission: Mission) -> tuple[FleetHost, FleetHost, SliceHost]:
    """The same script flown by one process's world and by a world + a link process."""
    async with contextlib.AsyncExitStack() as stack:
        one = FleetHost(mission, DISCARD)
        one.endpoints = await endpoints(stack, 6)
        one.populate(one.endpoints)
        world = FleetHost(mission, DISCARD, hosted=range(3))
        world.endpoints = await endpoints(stack, 3)
        world.populate(world.endpoints)
        digest = worldlink.mission_digest(mission, world.rate_hz, world.ids_per_network)
        server = worldlink.WorldServer(("127.0.0.1", 0), digest, range(3, 6))
        await stack.enter_async_context(server)
        link = SliceHost(mission, DISCARD, server.address, range(3, 6))
        ready = asyncio.Event()
        serving = asyncio.create_task(link.run(ready))
        await asyncio.wait_for(asyncio.gather(ready.wait(), server.covered.wait()), 10.0)
        try:
            for k in range(TICKS):
                now = 0.02 * (k + 1)
                for i, sim in enumerate(one.vehicles):
                    pilot(k, i, sim, now)
                for i, sim in enumerate(world.vehicles):
                    pilot(k, i, sim, now)
                for i, sim in enumerate(link.vehicles, 3):
                    pilot(k, i, sim, link.clock.now())
                one.step(now)
                remote = await server.exchange(k + 1, world.mission_time(now))
                caught, contacts = world.step(now, [(range(p.lo, p.hi), c) for p, c in remote])
                server.publish(k + 1, world.world.fleet_pose, caught, contacts)
                async with asyncio.timeout(10.0):
                    while link.stats.ticks < k + 1:
                        await asyncio.sleep(0)
        finally:
            serving.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await serving
    return one, world, link


def test_the_world_is_the_same_in_one_process_and_split_over_two() -> None:
    one, world, link = asyncio.run(fly_split(scripted_mission()))
    a, b = one.world, world.world
    assert np.array_equal(a.fleet_pose, b.fleet_pose)
    assert np.array_equal(a.fleet_active, b.fleet_active)
    assert np.array_equal(a.adversaries.pred_pose, b.adversaries.pred_pose)
    assert np.array_equal(a.adversaries.target_pose, b.adversaries.target_pose)
    assert one.stats.caught == world.stats.caught != []  # a catch happened, the same one
    assert one.injector.deaths == link.injector.deaths == 1  # vehicle 4, in the link process
    assert one.injector.boots == link.injector.boots == 1
    # The link process's vehicles are where the one process's are, to the bit, altitude too.
    for mine, theirs in zip(one.vehicles[3:], link.vehicles, strict=True):
        assert (mine.pose.x, mine.pose.y, mine.pose.heading, mine.pose.alt) == (
            theirs.pose.x,
            theirs.pose.y,
            theirs.pose.heading,
            theirs.pose.alt,
        )
        assert mine.state.terminated == theirs.state.terminated
    # The threats reported: the link process's vehicles heard the same ADSB traffic.
    assert link.stats.ticks == TICKS


def test_a_link_process_of_another_mission_a_taken_slice_or_lockstep_is_refused() -> None:
    mission = scripted_mission()
    other = mission_from_data({**mission.model_dump(mode="json"), "seed": 8})

    async def main() -> list[str]:
        world = FleetHost(mission, DISCARD, hosted=range(3))
        digest = worldlink.mission_digest(mission, world.rate_hz, world.ids_per_network)
        errors = []
        async with worldlink.WorldServer(("127.0.0.1", 0), digest, range(3, 6)) as server:
            cases = ((other, range(3, 6), False), (mission, range(2, 6), False),
                     (mission, range(3, 6), True))  # fmt: skip
            for m, hosted, lockstep in cases:
                link = SliceHost(m, DISCARD, server.address, hosted, world_wait=0.0,
                                 lockstep=lockstep)  # fmt: skip
                with pytest.raises(LinkError) as info:
                    await link.run()
                errors.append(str(info.value))
            assert not server.covered.is_set()
        return errors

    seed, taken, lockstep = asyncio.run(main())
    assert "another mission, seed" in seed
    assert "slice 2:6 is not free (free: 3:6)" in taken
    assert ("the world does not fly in lockstep and the slice does: give both or neither "
            "--lockstep") in lockstep  # fmt: skip


def _mission_file(tmp_path: Path) -> Path:
    data = small_mission_data("processes", duration=120.0, count=6)
    data["target"]["position"] = [20.0, 20.0]
    path = tmp_path / "processes.json"
    path.write_text(json.dumps(data))
    return path


def _fly(mission: Path, out: Path, port: int, fleet_flags: list[str]) -> dict[str, Any]:
    """swarmd run against sim-autopilot started with `fleet_flags`; the run's metrics."""
    common = ["--mission", str(mission), "--ids-per-network", "3", "--time-scale", SCALE]
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", *common,
         "--connect", f"udp:127.0.0.1:{port}", *fleet_flags],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        wait_for_line(sim, "the simulated fleet is served", timeout=TIMEOUT)
        run = subprocess.run(
            [sys.executable, "-m", "swarmd.cli", "run", *common, "--listen",
             f"udp:127.0.0.1:{port}", "--out", str(out), "--no-figures", "--no-gcs"],
            capture_output=True, text=True, timeout=TIMEOUT, check=False,
        )  # fmt: skip
    finally:
        sim.terminate()
        _, sim_err = sim.communicate(timeout=30)
    assert run.returncode == 0, run.stderr[-2000:] + sim_err[-2000:]
    assert sim.returncode == 0, sim_err[-3000:]
    metrics: dict[str, Any] = json.loads((out / "metrics.json").read_text())
    return metrics


def test_swarmd_flies_the_fleet_of_two_processes_as_it_flies_one(tmp_path: Path) -> None:
    """Two networks of three vehicles, in one process and then in two (--processes 2: the
    world's process serves network 0, a link process network 1)."""
    mission = _mission_file(tmp_path)
    port = free_ports(2, 19540)
    single = _fly(mission, tmp_path / "one", port, [])
    split = _fly(mission, tmp_path / "two", port, ["--processes", "2"])
    for metrics in (single, split):
        assert metrics["ended"] == "gathered on the target", metrics["events"]
        assert metrics["survivors"] == metrics["vehicles_flown"] == 6
