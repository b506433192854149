"""Assumption 1 (Section II): "a prey cannot be attacked by predator j if it is already in
pursuit by predator i". prey_steals reads the assignment history, whatever rule made it: it
catches the rule the project flew before (each predator re-deciding its prey from distances
every tick, under which a closer predator took another's prey in the attack scenario), and
finds no steal under the rule the product flies (a predator keeps its prey until it catches
it, loses it or abandons the chase)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmd.core.modes import PredatorMode
from swarmd.core.plant import disc_disturbance
from swarmd.mission import fleet_poses, load_mission, predator_poses, target_pose, world_params
from swarmd.record.metrics import MetricsAccumulator
from swarmd.sim.runner import simulate
from tests.oracle import world as oracle

pytestmark = pytest.mark.scenario

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def steals_of_the_oracle(greedy: bool, seconds: float) -> tuple[int, int]:
    """(prey_steals, ticks with a hunting predator) of the attack mission flown by the oracle,
    with the greedy rule or the kept-prey rule, through the product's metrics."""
    mission = load_mission(MISSIONS / "attack.json")
    params = world_params(mission)
    w = oracle.World.initial(fleet_poses(mission), predator_poses(mission), target_pose(mission))
    n, p = w.fleet_pose.shape[0], w.adversaries.pred_pose.shape[0]
    acc = MetricsAccumulator(
        r=mission.spacing.r, eps=mission.spacing.eps, r_ft=mission.target.r_ft, dt=mission.dt,
        fleet_size=n, n_predators=p, R_ps=params.predators.R_ps,
    )  # fmt: skip
    rng = np.random.default_rng(mission.seed)
    hunting_ticks = 0
    for k in range(round(seconds / mission.dt)):
        before = w
        draw = disc_disturbance(rng, n + p + 1, mission.disturbance.bound)
        w, info = oracle.step(w, params, mission.dt, draw, greedy)
        adv = w.adversaries
        hunting_ticks += int((adv.pred_mode == PredatorMode.HUNTING).sum() >= 2)
        acc.update(
            k * mission.dt, before.fleet_pose[:, :2], w.fleet_memory.mode, info.fleet.nearest,
            (info.fleet.edge_i, info.fleet.edge_j, info.fleet.edge_dist), info.fleet.n_clusters,
            before.adversaries.pred_pose[:, :2], adv.pred_prey, before.adversaries.target_pose[:2],
            adv.pred_mode,
        )  # fmt: skip
    return acc.prey_steals, hunting_ticks


def test_prey_steals_catches_the_greedy_rule_and_finds_none_under_kept_prey() -> None:
    greedy, both_hunting = steals_of_the_oracle(greedy=True, seconds=120.0)
    kept, _ = steals_of_the_oracle(greedy=False, seconds=120.0)
    assert both_hunting > 50  # the two predators hunt at once: steals are possible
    assert greedy > 0
    assert kept == 0


def test_the_attack_mission_steals_no_prey() -> None:
    result = simulate(load_mission(MISSIONS / "attack.json"), record=False)
    assert result.metrics["prey_steals"] == 0
    assert result.metrics["shared_prey_ticks"] == 0
