"""End to end: sim-autopilot and `swarmd run` as separate processes on loopback, flying paper
missions to completion over MAVLink, three times faster than real time (both ends run the same
mission clock). The live metrics must satisfy the offline scenario tests' claims, and a
foraging mission must fly as the offline simulator flies it."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmd.core.modes import FleetMode
from swarmd.daemon.demo import free_ports
from swarmd.mavlink import mavutil
from swarmd.mission import load_mission, mission_from_data
from swarmd.sim.runner import simulate

pytestmark = [pytest.mark.integration, pytest.mark.scenario]

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "missions"
SCALE = 3.0
TIMEOUT = 420.0  # wall seconds a whole flight may take, bring-up and landing included
SILENT = 5  # the fleet index whose link the fault mission silences
SILENCE = (15.0, 30.0)


@dataclass(frozen=True)
class Flight:
    data: dict[str, Any]
    out: Path
    metrics: dict[str, Any]
    traj: dict[str, np.ndarray]
    stdout: str
    sim_log: str


def fly(data: dict[str, Any], where: Path) -> Flight:
    """Write the mission, start the simulated fleet, fly it with `swarmd run`, stop the fleet."""
    where.mkdir(parents=True, exist_ok=True)
    path = where / "mission.json"
    path.write_text(json.dumps(data))
    port = free_ports(1, 16540)
    out = where / "out"
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(path),
         "--connect", f"udp:127.0.0.1:{port}", "--time-scale", f"{SCALE:g}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        run = subprocess.run(
            [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(path),
             "--listen", f"udp:127.0.0.1:{port}", "--out", str(out),
             "--time-scale", f"{SCALE:g}", "--quiet"],
            capture_output=True,
            text=True,
            timeout=TIMEOUT,
            check=False,
        )  # fmt: skip
    finally:
        sim.terminate()
        _, sim_log = sim.communicate(timeout=30)
    assert run.returncode == 0, run.stdout + run.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    with np.load(out / "trajectory.npz") as npz:
        traj = {k: npz[k] for k in npz.files}
    return Flight(data, out, metrics, traj, run.stdout, sim_log)


def mission_data(name: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((MISSIONS / f"{name}.json").read_text())
    return data


def foraging_data() -> dict[str, Any]:
    """Fig. 10's formation flying to the target with no predator and no disturbance."""
    data = mission_data("fig10-formation")
    data["name"] = "fig10-foraging"
    data["predators"] = {**data.get("predators", {}), "agents": []}
    data["disturbance"] = {"bound": 0.0}
    return data


@pytest.fixture(scope="module")
def attack(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    # The fleet gathers on the target at about 190 s offline and 220 s live, of the mission's
    # 300: a loaded machine (CI) has run past 300 s. The claims are about how the mission
    # ends, not how soon, so the duration is only the backstop here.
    data = mission_data("attack")
    data["duration"] = 600.0
    return fly(data, tmp_path_factory.mktemp("attack"))


@pytest.fixture(scope="module")
def foraging(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    return fly(foraging_data(), tmp_path_factory.mktemp("foraging"))


@pytest.fixture(scope="module")
def silenced(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    data = foraging_data()
    data["name"] = "fig10-link-silence"
    start, end = SILENCE
    data["faults"] = [{"kind": "link_silence", "vehicle": SILENT, "start_s": start, "end_s": end}]
    return fly(data, tmp_path_factory.mktemp("silenced"))


def test_live_attack_satisfies_the_offline_claims(attack: Flight) -> None:
    mission = mission_from_data(attack.data)
    m = attack.metrics
    assert m["ended"] == "gathered on the target"
    assert m["vehicles_flown"] == mission.fleet.count
    assert m["time_to_target_s"] is not None
    assert m["min_separation"] >= mission.spacing.r / 2  # no collisions
    assert m["predator_min_target_distance"] >= mission.target.r_ft - 0.5
    # Split under attack, mixed modes at once, and one network again at the end.
    assert m["max_clusters"] > 1
    assert m["final_clusters"] == 1
    assert m["survivors"] >= m["fleet_size"] // 2
    assert m["inactivated"] == m["terminated"]  # every UAV out of the network was caught
    # Section V-B live: each vehicle's own ADSB_VEHICLE reports are its measurements, and its
    # estimates (what it acts on) stay within a few report-ages of the newest report of any.
    assert m["estimation_samples"] > 100
    assert m["estimation_error_p95"] <= 0.5
    assert m["target_error_max"] <= 0.5
    assert m["consensus_unreached"] == 0
    # Evading and social UAVs at the same time (Figs. 15-16); how many the predators catch
    # varies from flight to flight (none, some runs), so inactive ones are not required.
    modes = attack.traj["fleet_mode"]
    social = [FleetMode.FORAGING, FleetMode.REUNITING, FleetMode.PURSUING]
    at_once = (modes == FleetMode.EVADING).any(axis=1) & np.isin(modes, social).any(axis=1)
    assert at_once.any()
    if m["terminated"]:
        assert ((modes == FleetMode.INACTIVE).any(axis=1) & at_once).any()


def test_live_foraging_flies_as_the_offline_simulator(foraging: Flight) -> None:
    """Same mission, same mission time: the centroids within 2 m, compliance within 0.05."""
    m = foraging.metrics
    assert m["ended"] == "gathered on the target"
    t = foraging.traj["t"]
    mission = mission_from_data(foraging.data)
    offline = simulate(mission.model_copy(update={"duration": float(t[-1]) + mission.dt}))
    assert offline.trajectory is not None
    # A stalled machine makes swarmd skip ticks (it resynchronises rather than fly a burst),
    # so the live rows are indexed by mission time, not by count.
    k = round(float(t[-1]) / mission.dt)
    assert offline.trajectory.t[k] == pytest.approx(t[-1])
    live_c = foraging.traj["fleet_pose"][-1, :, :2].mean(axis=0)
    off_c = offline.trajectory.fleet_pose[k, :, :2].mean(axis=0)
    assert float(np.linalg.norm(live_c - off_c)) <= 2.0
    assert abs(m["spacing_compliance"] - offline.metrics["spacing_compliance"]) <= 0.05


def test_the_tlog_holds_every_vehicles_traffic(attack: Flight) -> None:
    log = mavutil.mavlink_connection(str(attack.out / "flight.tlog"))
    count = load_mission(MISSIONS / "attack.json").fleet.count
    sources: set[int] = set()
    commanded: set[int] = set()
    stamps = []
    while (msg := log.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA":
            continue
        stamps.append(msg._timestamp)
        if msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1:
            sources.add(msg.get_srcSystem())
        if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            commanded.add(msg.target_system)
    log.close()
    assert sources == set(range(1, count + 1))
    assert commanded == set(range(1, count + 1))
    assert len(stamps) > 1000
    assert all(a <= b for a, b in itertools.pairwise(stamps))


def test_a_silent_link_leaves_the_network_and_rejoins(silenced: Flight) -> None:
    m = silenced.metrics
    label = f"sysid {SILENT + 1}"
    events = "\n".join(m["events"])
    assert f"{label} left the network" in events
    assert f"{label} rejoined the network" in events
    assert m["ended"] == "gathered on the target"
    t = silenced.traj["t"]
    mode = silenced.traj["fleet_mode"][:, SILENT]
    start, end = SILENCE
    # The fault is timed from the first vehicle in OFFBOARD, swarmd's mission clock from the
    # last: the window shows up to a few seconds early in swarmd's trajectory.
    # The longest stretch out of the network is the silence (a loaded machine may add short
    # flaps of the whole fleet elsewhere).
    out = np.flatnonzero(mode == FleetMode.INACTIVE)
    assert out.size, "the silent vehicle never left the network"
    runs = np.split(out, np.flatnonzero(np.diff(out) > 1) + 1)
    longest = max(runs, key=len)
    first, last = t[longest[0]], t[longest[-1]]
    assert start - 5.0 <= first <= start + 2.0
    assert end - 5.0 <= last <= end + 2.0
    assert last - first >= end - start - 4.0  # out for the whole silence
    assert mode[-1] != FleetMode.INACTIVE
    others = np.delete(silenced.traj["fleet_mode"], SILENT, axis=1)
    assert (others[-1] != FleetMode.INACTIVE).all()
