"""The product's world tick (swarmd.core.world: `advance` and `step`) equals the oracle's on
random worlds and random parameters: predators idle, hunting and returning, crowding each other
and the target's zone, catching UAVs; a target that flees or stands; disturbances or none. And
the missions of missions/ flown tick by tick: each tick of the product equals the oracle's tick
from the same world."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmd.core import world as product
from swarmd.core.modes import PredatorMode
from swarmd.core.plant import disc_disturbance
from swarmd.mission import fleet_poses, load_mission, predator_poses, target_pose, world_params
from tests.oracle import world as oracle
from tests.unit.oracle_cases import (
    border_tie,
    compare,
    oracle_memory,
    oracle_world_of,
    random_dt,
    random_params,
    random_world,
)

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def disturbance(rng: np.random.Generator, w: product.World) -> np.ndarray | None:
    if rng.random() < 0.4:
        return None
    rows = w.fleet_pose.shape[0] + w.adversaries.pred_pose.shape[0] + 1
    return disc_disturbance(rng, rows, rng.uniform(0.0, 1.0))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 60), st.integers(0, 5))
def test_advance_equals_the_oracle(seed: int, n: int, p: int) -> None:
    rng = np.random.default_rng(seed)
    prm = random_params(rng, p)
    w = random_world(rng, prm, n, p)
    u1 = rng.uniform(0.0, prm.fleet.speed_max, n)
    u2 = rng.uniform(-prm.fleet.yaw_rate_max, prm.fleet.yaw_rate_max, n)
    dt, d = random_dt(rng), disturbance(rng, w)
    memory = w.fleet_memory._replace(vg=w.fleet_memory.vg + 1.0)  # a new memory is carried
    got = product.advance(w, u1, u2, prm, dt, d, memory)
    ref = oracle.advance(oracle_world_of(w), u1, u2, prm, dt, d, oracle_memory(memory))
    assert not compare(got, ref, memory, np.zeros(n, dtype=bool))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 60), st.integers(0, 5))
def test_step_equals_the_oracle(seed: int, n: int, p: int) -> None:
    rng = np.random.default_rng(seed)
    prm = random_params(rng, p)
    w = random_world(rng, prm, n, p)
    s = prm.spacing
    assume(not border_tie(w.fleet_pose[w.fleet_active, :2], s.comm_range, s.min_samples))
    dt, d = random_dt(rng), disturbance(rng, w)
    got = product.step(w, prm, dt, d)
    assert not compare(
        got, oracle.step(oracle_world_of(w), prm, dt, d), w.fleet_memory, w.fleet_active
    )


def test_the_random_worlds_reach_every_branch() -> None:
    seen = {"hunting": 0, "returning": 0, "caught": 0, "fleeing": 0, "in the zone": 0}
    for seed in range(100):
        rng = np.random.default_rng(seed)
        n, p = int(rng.integers(0, 61)), int(rng.integers(0, 6))
        prm = random_params(rng, p)
        w = random_world(rng, prm, n, p)
        new, info = product.step(w, prm, 0.1, None)
        adv = new.adversaries
        seen["hunting"] += int((adv.pred_mode == PredatorMode.HUNTING).any())
        seen["returning"] += int((adv.pred_mode == PredatorMode.RETURNING).any())
        seen["caught"] += int((info.caught >= 0).any())
        seen["fleeing"] += int(adv.target_mode == 1)
        r = prm.predators.r_ft + prm.predators.guard
        seen["in the zone"] += int(
            (np.hypot(*(adv.pred_pose[:, :2] - adv.target_pose[:2]).T) < r).any()
        )
    assert all(v >= 3 for v in seen.values()), seen


@pytest.mark.parametrize("name", sorted(p.name for p in MISSIONS.glob("*.json")))
def test_the_missions_fly_tick_by_tick_as_the_oracle(name: str) -> None:
    """150 ticks of each mission from the product's own world: every tick equals the oracle's
    tick from that world (ticks are compared, not the chaos of two trajectories)."""
    mission = load_mission(MISSIONS / name)
    prm = world_params(mission)
    w = product.World.initial(fleet_poses(mission), predator_poses(mission), target_pose(mission))
    rng = np.random.default_rng(mission.seed)
    for _ in range(150):
        rows = w.fleet_pose.shape[0] + w.adversaries.pred_pose.shape[0] + 1
        d = disc_disturbance(rng, rows, mission.disturbance.bound)
        got = product.step(w, prm, mission.dt, d)
        ref = oracle.step(oracle_world_of(w), prm, mission.dt, d)
        assert not compare(got, ref, w.fleet_memory, w.fleet_active), w.k
        w = got[0]
