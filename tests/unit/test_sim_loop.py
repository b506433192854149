"""The simulator's compiled blocks of ticks (swarmd.sim.loop.fly) fly exactly what the world
step called tick by tick flies: the same laws in the same order, so whole missions give the
same trajectory and metrics, bit for bit. Only the Python between the ticks is gone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmd.mission import load_mission
from swarmd.sim.runner import simulate

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.mark.parametrize("name", ["attack.json", "fig13-two-clusters.json", "fig12-close.json"])
def test_the_compiled_blocks_fly_the_stepwise_mission_bit_for_bit(name: str) -> None:
    mission = load_mission(MISSIONS / name)
    mission = mission.model_copy(update={"duration": min(mission.duration, 60.0)})
    fused = simulate(mission)
    stepwise = simulate(mission, stepwise=True)
    a, b = fused.trajectory, stepwise.trajectory
    assert a is not None
    assert b is not None
    for field in ("t", "fleet_pose", "fleet_mode", "fleet_cluster", "predator_pose",
                  "predator_mode", "target_pose", "target_mode"):  # fmt: skip
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    drop = {"wall_time_s", "engine"}
    assert {k: v for k, v in fused.metrics.items() if k not in drop} == {
        k: v for k, v in stepwise.metrics.items() if k not in drop
    }
