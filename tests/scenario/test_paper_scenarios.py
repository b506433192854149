"""The paper's scenarios (Section VII) flown by the offline simulator, asserting what the paper
claims for each figure, on the mission files users run."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from swarmd.core.modes import FleetMode, PredatorMode
from swarmd.mission import Mission, load_mission
from swarmd.sim.runner import SimResult, simulate

pytestmark = pytest.mark.scenario

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
FORMATION = ["fig10-formation", "fig11-spread", "fig12-close", "fig13-two-clusters"]


@cache
def flown(name: str) -> tuple[Mission, SimResult]:
    mission = load_mission(MISSIONS / f"{name}.json")
    return mission, simulate(mission)


@pytest.mark.parametrize("name", [*FORMATION, "attack"])
def test_fleet_reaches_the_target_without_collisions(name: str) -> None:
    mission, result = flown(name)
    m = result.metrics
    assert m["time_to_target_s"] is not None, "the survivors' centroid never reached the target"
    assert m["min_separation"] >= mission.spacing.r / 2
    assert m["shared_prey_ticks"] == 0


@pytest.mark.parametrize("name", FORMATION)
def test_spacing_holds_while_foraging(name: str) -> None:
    mission, result = flown(name)
    assert result.metrics["spacing_compliance"] >= 0.9
    assert result.metrics["foraging_uav_ticks"] > 100 * mission.fleet.count / 4


@pytest.mark.parametrize("name", ["fig10-formation", "attack"])
def test_predators_stay_out_of_the_target_zone(name: str) -> None:
    mission, result = flown(name)
    assert result.metrics["predator_min_target_distance"] >= mission.target.r_ft - 0.5


def test_fig10_predators_leave_the_zone_they_start_in() -> None:
    mission, result = flown("fig10-formation")
    traj = result.trajectory
    assert traj is not None
    target = np.asarray(mission.target.position)
    start = np.linalg.norm(traj.predator_pose[0, :, :2] - target, axis=1)
    end = np.linalg.norm(traj.predator_pose[-1, :, :2] - target, axis=1)
    assert (start < mission.target.r_ft).all()
    assert (end >= mission.target.r_ft - 0.5).all()


def median_nearest(p: np.ndarray) -> float:
    """Median over UAVs of the distance to the nearest other UAV (brute force)."""
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p)) * 1e9
    return float(np.median(d.min(axis=1)))


def test_fig11_spreads_and_fig12_closes_to_the_spacing() -> None:
    for name, grows in (("fig11-spread", True), ("fig12-close", False)):
        mission, result = flown(name)
        traj = result.trajectory
        assert traj is not None
        r, eps = mission.spacing.r, mission.spacing.eps

        first = median_nearest(traj.fleet_pose[0, :, :2])
        settled = median_nearest(traj.fleet_pose[round(10.0 / mission.dt), :, :2])
        assert (first < r - eps) if grows else (first > r + eps)
        assert r - eps <= settled <= r + eps


def test_fig13_two_clusters_merge_then_forage() -> None:
    _, result = flown("fig13-two-clusters")
    traj = result.trajectory
    assert traj is not None
    clusters = traj.fleet_cluster.max(axis=1) + 1
    assert clusters[0] == 2
    assert clusters[-1] == 1
    merged = int(np.argmax(clusters == 1))
    assert (traj.fleet_mode[:merged] == FleetMode.REUNITING).all()
    assert (traj.fleet_mode[merged:] != FleetMode.REUNITING).all()


def test_attack_splits_the_network_mixes_modes_and_reunites() -> None:
    _, result = flown("attack")
    m = result.metrics
    traj = result.trajectory
    assert traj is not None
    assert m["max_clusters"] > 1
    assert m["inactivated"] >= 1
    assert m["survivors"] >= m["fleet_size"] // 2
    # Figs. 15-16: inactive, evading and social UAVs at the same time.
    modes = traj.fleet_mode
    at_once = (
        (modes == FleetMode.INACTIVE).any(axis=1)
        & (modes == FleetMode.EVADING).any(axis=1)
        & np.isin(modes, [FleetMode.FORAGING, FleetMode.REUNITING, FleetMode.PURSUING]).any(axis=1)
    )
    assert at_once.any()
    # Once the predators are idle, the survivors are one network again.
    idle = (traj.predator_mode[-1] == PredatorMode.IDLE).all()
    assert idle
    assert m["final_clusters"] == 1
    assert m["transient_s"] is not None


def test_same_mission_and_seed_give_identical_runs() -> None:
    mission = load_mission(MISSIONS / "attack.json")
    short = mission.model_copy(update={"duration": 60.0})
    a, b = simulate(short), simulate(short)
    assert a.trajectory is not None
    assert b.trajectory is not None
    for field in ("fleet_pose", "fleet_mode", "fleet_cluster", "predator_pose", "target_pose"):
        np.testing.assert_array_equal(getattr(a.trajectory, field), getattr(b.trajectory, field))
    drop = {"wall_time_s"}
    assert {k: v for k, v in a.metrics.items() if k not in drop} == {
        k: v for k, v in b.metrics.items() if k not in drop
    }
    c = simulate(short, seed=short.seed + 1)
    assert c.trajectory is not None
    assert not np.array_equal(a.trajectory.fleet_pose, c.trajectory.fleet_pose)
