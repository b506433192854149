"""A target that flees (Algorithm 4, eq. 30; the paper's fourth contribution: "The prey can
also be the predator ... Once these predators are within its safe zone, the target follows
evading paths"), flown on missions/pursuit-fleeing.json and on Fig. 12's fleet with its target
made mobile. Each assert cites the sentence it checks; the claims are read off the trajectory
(tests/scenario/lattice.py), not from the simulator's own metrics."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from swarmd.core.arrival import gathered_radius
from swarmd.core.modes import FleetMode, TargetMode
from swarmd.mission import Mission, load_mission
from swarmd.sim.runner import SimResult, simulate
from tests.scenario.lattice import centroid_to_target, compliance_by_mode, min_calm_separation

pytestmark = pytest.mark.scenario

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
CHASES = ["pursuit-fleeing", "fig12-fleeing"]


@cache
def flown(name: str) -> tuple[Mission, SimResult]:
    """The mission `name`; fig12-fleeing is fig12-close with its target fleeing, the run in
    which the target's velocity, added to eq. (18) outside the individual term, was fed back by
    the consensus of eq. (17) until the fleet overran the target (minimum separation 1.39 m)."""
    if name == "fig12-fleeing":
        base = load_mission(MISSIONS / "fig12-close.json")
        mission = base.model_copy(
            update={"name": name, "target": base.target.model_copy(update={"mobile": True})}
        )
    else:
        mission = load_mission(MISSIONS / f"{name}.json")
    return mission, simulate(mission)


def catch_up_tick(mission: Mission, result: SimResult) -> int:
    """The first tick at which the fleet's centroid is within r of the fleeing target."""
    near = centroid_to_target(result.trajectory) <= mission.spacing.r  # type: ignore[arg-type]
    assert near.any(), "the fleet never caught up with the target"
    return int(np.argmax(near))


@pytest.mark.parametrize("name", CHASES)
def test_the_target_flees(name: str) -> None:
    # Algorithm 4, step 3: "set the target in motion if ||x_j - w^f|| < r_ft", and Section
    # II-D: "Once the target is in motion to flee the pursuing UAV". It must have fled farther
    # than its own sensing radius, or the chase proves nothing.
    mission, result = flown(name)
    traj = result.trajectory
    assert traj is not None
    assert (traj.target_mode == TargetMode.FLEEING).any()
    travelled = np.hypot(*(traj.target_pose[:, :2] - traj.target_pose[0, :2]).T)
    assert travelled.max() > mission.target.resolved_r_tp


@pytest.mark.parametrize("name", CHASES)
def test_the_fleet_catches_up_and_keeps_pursuing(name: str) -> None:
    # Section II, pursuit phase: "If the target can be in motion, the UAV fleet starts behaving
    # like a predator and pursues the target." Caught up: the centroid within r of the target;
    # kept: from then on it never falls back beyond the disc of the gathered lattice, and over
    # the last 50 s every UAV is PURSUING (Fig. 2) while the target is still fleeing.
    mission, result = flown(name)
    traj = result.trajectory
    assert traj is not None
    caught = catch_up_tick(mission, result)
    assert traj.target_mode[caught] == TargetMode.FLEEING  # caught while it ran, not before
    disc = gathered_radius(mission.fleet.count, mission.spacing.r, mission.guidance.gather_area)
    assert centroid_to_target(traj)[caught:].max() <= disc
    last = slice(-round(50.0 / mission.dt), None)
    assert (traj.fleet_mode[last] == FleetMode.PURSUING).all()
    assert (traj.target_mode[last] == TargetMode.FLEEING).mean() > 0.5


@pytest.mark.parametrize("name", CHASES)
def test_no_two_uavs_closer_than_half_r(name: str) -> None:
    # Section IV-A: the UAVs "keep a safe distance r from each other to prevent collision";
    # eq. (15) allows r - eps. r/2 is the project's line for a collision, in every mode but
    # evasion (none here: no predators).
    mission, result = flown(name)
    assert result.trajectory is not None
    assert min_calm_separation(result.trajectory) >= mission.spacing.r / 2


@pytest.mark.parametrize("name", CHASES)
def test_the_lattice_holds_while_pursuing(name: str) -> None:
    # Theorem 2's proof, part 2: "each node will respect the distance r given in equation 16",
    # for every strongly connected cluster, the pursuing one included: eq. (15) for at least
    # 90% of the pursuing UAV-ticks after the catch-up.
    mission, result = flown(name)
    traj = result.trajectory
    assert traj is not None
    caught = catch_up_tick(mission, result)
    by_mode = compliance_by_mode(traj, mission.spacing.r, mission.spacing.eps, slice(caught, None))
    fraction, ticks = by_mode[FleetMode.PURSUING]
    assert ticks > 0.5 * mission.fleet.count * (len(traj.t) - caught)
    assert fraction >= 0.9, fraction
