"""End to end under lockstep: sim-autopilot --lockstep and swarmd run --lockstep as separate
processes on loopback fly the paper's attack mission twice. Each tick reads the world at one
step, the world steps on swarmd's setpoints, and its mission clock starts with swarmd's first
tick: the two flights are the same to the last bit, and the same as the offline simulator's
to MAVLink's resolution (GLOBAL_POSITION_INT's 1e-7 degree is 1.1 cm) until the attack's own
sensitivity takes over; the offline run through the wire (`swarmd simulate --wire`) is the
flight itself, tick for tick to its end, on the attack mission and on random missions nobody
tuned. Flown with the fleet over two processes (sim-autopilot --processes 2:
the world and vehicles 0-11 in one, 12-24 in a link process), it is the one-process flight to
the last bit, twice: the physics is split-invariant and lockstep makes the setpoints so. How
fast it flies is in benchmarks/live.py --lockstep, never asserted here."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmd.daemon.demo import free_ports
from swarmd.mission import mission_from_data
from swarmd.sim.runner import simulate
from swarmd.sim.wire import Wire
from tests.scenario.random_missions import draw

pytestmark = [pytest.mark.integration, pytest.mark.scenario]

ROOT = Path(__file__).resolve().parents[2]
BRING_UP_SCALE = 10.0  # the pace of the steps nobody waits for (taking off, landing)
TIMEOUT = 300.0
WIRE = 0.02  # m: what GLOBAL_POSITION_INT keeps of a position, with margin (1.1 cm a step)


@dataclass(frozen=True)
class Flight:
    metrics: dict[str, Any]
    traj: dict[str, np.ndarray]
    sim_log: str


def fly(data: dict[str, Any], where: Path, fleet_flags: tuple[str, ...] = ()) -> Flight:
    where.mkdir(parents=True, exist_ok=True)
    path = where / "mission.json"
    path.write_text(json.dumps(data))
    port = free_ports(1, 16640)
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(path),
         "--connect", f"udp:127.0.0.1:{port}", "--lockstep",
         "--time-scale", f"{BRING_UP_SCALE:g}", *fleet_flags],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        run = subprocess.run(
            [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(path),
             "--listen", f"udp:127.0.0.1:{port}", "--out", str(where / "out"), "--lockstep",
             "--no-gcs", "--quiet"],
            capture_output=True, text=True, timeout=TIMEOUT, check=False,
        )  # fmt: skip
    finally:
        sim.terminate()
        _, sim_log = sim.communicate(timeout=30)
    assert run.returncode == 0, run.stdout + run.stderr
    out = where / "out"
    with np.load(out / "trajectory.npz") as npz:
        traj = {k: npz[k] for k in npz.files}
    return Flight(json.loads((out / "metrics.json").read_text()), traj, sim_log)


@pytest.fixture(scope="module")
def attack() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((ROOT / "missions" / "attack.json").read_text())
    return data


@pytest.fixture(scope="module")
def flights(attack: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> list[Flight]:
    return [fly(attack, tmp_path_factory.mktemp(f"lockstep{i}")) for i in range(2)]


@pytest.fixture(scope="module")
def split_flights(attack: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> list[Flight]:
    return [
        fly(attack, tmp_path_factory.mktemp(f"lockstep_split{i}"), ("--processes", "2"))
        for i in range(2)
    ]


def stats(sim_log: str, vehicles: int) -> dict[str, int]:
    """The last stats line of the sim-autopilot process that served `vehicles` vehicles."""
    lines = [line for line in sim_log.splitlines()
             if line.startswith(f"sim-autopilot stats: vehicles={vehicles},")]  # fmt: skip
    assert lines, sim_log[-3000:]
    return {k: int(v) for k, v in re.findall(r"(\w+)=(-?\d+)", lines[-1])}


def test_every_tick_reads_one_step_and_none_is_late_or_waited_out(flights: list[Flight]) -> None:
    for f in flights:
        m = f.metrics
        assert m["ended"] == "gathered on the target"
        assert m["late_ticks"] == 0
        assert m["lockstep_timeouts"] == 0  # every vehicle reported every step
        t = f.traj["t"]
        np.testing.assert_allclose(t, np.arange(t.size) * 0.1, atol=1e-9)


def test_two_lockstep_flights_are_the_same_to_the_last_bit(flights: list[Flight]) -> None:
    a, b = (f.traj for f in flights)
    for key in ("t", "fleet_pose", "fleet_mode", "fleet_cluster", "predator_pose",
                "target_pose", "fleet_terminated"):  # fmt: skip
        assert np.array_equal(a[key], b[key], equal_nan=True), key
    assert flights[0].metrics["survivors"] == flights[1].metrics["survivors"]


def test_a_lockstep_flight_is_the_offline_flight_to_the_wires_resolution(
    attack: dict[str, Any], flights: list[Flight]
) -> None:
    """Tick k of the live run is the offline tick k: the fleet within the wire's resolution
    while it forages (the first 5 s: 9 mm measured), and the predators, which start on the
    same step (a step off would put them 0.2 m and more apart), within a few centimetres until
    the attack (10 s: 2.3 cm measured). The attack then makes metres of the wire's
    centimetre, as it would of any perturbation."""
    traj = flights[0].traj
    mission = mission_from_data(attack)
    offline = simulate(mission.model_copy(update={"duration": 11.0})).trajectory
    assert offline is not None
    fleet_dev = np.linalg.norm(traj["fleet_pose"][:51, :, :2] - offline.fleet_pose[:51, :, :2],
                               axis=2)  # fmt: skip
    assert fleet_dev.max() <= WIRE
    seen = ~np.isnan(traj["predator_pose"][:101, :, 0])  # live, once a vehicle reports them
    assert seen[-1].all()
    pred_dev = np.linalg.norm(
        traj["predator_pose"][:101, :, :2] - offline.predator_pose[:101, :, :2], axis=2
    )
    assert pred_dev[seen].max() <= 2.5 * WIRE  # they chase a fleet that is a wire's width off


def test_a_lockstep_flight_is_the_offline_flight_through_the_wire_for_the_whole_mission(
    attack: dict[str, Any], flights: list[Flight]
) -> None:
    """`swarmd simulate --wire` models what MAVLink keeps between the vehicles and swarmd
    (swarmd.sim.wire): the live flight is it at every tick to the end, the poses swarmd read
    within 1e-6 m (measured: equal), the same decisions and the same losses."""
    live = flights[0]
    ticks = live.traj["t"].size
    mission = mission_from_data(attack).model_copy(update={"duration": ticks * 0.1})
    offline = simulate(mission, wire=True)
    traj = offline.trajectory
    assert traj is not None
    wire = Wire.of(mission)
    read = np.stack([wire.poses(pose) for pose in traj.fleet_pose])  # what swarmd reads of it
    assert np.abs(live.traj["fleet_pose"] - read).max() <= 1e-6
    assert np.array_equal(live.traj["fleet_mode"], traj.fleet_mode)
    assert np.array_equal(live.traj["fleet_cluster"], traj.fleet_cluster)
    for key in ("survivors", "inactivated", "max_clusters", "final_clusters", "time_to_target_s"):
        assert live.metrics[key] == offline.metrics[key], key
    assert live.metrics["inactivated"] > 0  # the attack caught some: each on the same tick


def untuned(count: int) -> list[int]:
    """The first `count` random missions (tests/scenario/random_missions.py, from seed 0) of at
    most 40 UAVs with at least one predator: chosen by that rule, which keeps a live flight to
    tens of seconds, never by how they fly."""
    seeds: list[int] = []
    seed = 0
    while len(seeds) < count:
        m = draw(seed)
        if m.fleet.count <= 40 and m.predators.agents:
            seeds.append(seed)
        seed += 1
    return seeds


@pytest.mark.parametrize("seed", untuned(3))
def test_a_lockstep_flight_of_a_random_mission_is_its_run_through_the_wire(
    seed: int, tmp_path: Path
) -> None:
    """The same on missions nobody tuned (fleets, layouts, bearings, predators and seeds
    drawn): the flight is the offline run through the wire at every tick to its end."""
    mission = draw(seed)
    live = fly(json.loads(mission.model_dump_json()), tmp_path)
    assert live.metrics["lockstep_timeouts"] == 0
    ticks = live.traj["t"].size
    offline = simulate(mission.model_copy(update={"duration": ticks * mission.dt}), wire=True)
    traj = offline.trajectory
    assert traj is not None
    wire = Wire.of(mission)
    read = np.stack([wire.poses(pose) for pose in traj.fleet_pose])
    assert np.abs(live.traj["fleet_pose"] - read).max() <= 1e-6
    assert np.array_equal(live.traj["fleet_mode"], traj.fleet_mode)
    assert np.array_equal(live.traj["fleet_cluster"], traj.fleet_cluster)
    assert live.metrics["survivors"] == offline.metrics["survivors"]


def test_over_two_processes_a_lockstep_flight_is_the_one_process_flight_to_the_bit(
    flights: list[Flight], split_flights: list[Flight]
) -> None:
    one = flights[0].traj
    for f in split_flights:
        assert f.metrics["ended"] == "gathered on the target"
        assert f.metrics["lockstep_timeouts"] == 0
        assert "fleet slice 12:25 served" in f.sim_log  # the link process's vehicles
        for key in ("t", "fleet_pose", "fleet_mode", "fleet_cluster", "predator_pose",
                    "target_pose", "fleet_terminated"):  # fmt: skip
            assert np.array_equal(f.traj[key], one[key], equal_nan=True), key
        assert f.metrics["survivors"] == flights[0].metrics["survivors"]
        # Each process waited for its own vehicles' setpoints, in vain at most once: at the
        # mission's end, when swarmd's stream stops (the one-process flight counts it too).
        world, link = stats(f.sim_log, 12), stats(f.sim_log, 13)
        alone = stats(flights[0].sim_log, 25)["lockstep_timeouts"]
        for s in (world, link):
            assert s["lockstep_locked_steps"] > 0
            assert s["lockstep_timeouts"] <= max(alone, 1)
        assert link["ticks"] == world["ticks"]
