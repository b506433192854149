"""Section V-B flown: each UAV's own estimate of the predators and the target (ATC diffusion,
eqs. 2-5) drives every law, with exact sensors and with noisy ones.

"Each UAV calculates a *local* estimate of the target location w^f_{k,i} and the predator
positions w^p_{k,i} in real time" (Section II-B, Fig. 5); "using the ATC diffusion algorithm
discussed in equation (4), the global location estimates of the predator w^p_{k,i} and the
target w^f_{k,i} are calculated with respect to the position of each UAV" (Section V-B)."""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from swarmd.mission import Mission, mission_from_data
from swarmd.sim.runner import simulate

pytestmark = pytest.mark.scenario

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@cache
def flown(name: str, range_sd: float = 0.0, bearing_sd_deg: float = 0.0, mu: float = 1.0,
          seed: int = 0) -> tuple[Mission, dict[str, Any]]:  # fmt: skip
    data = json.loads((MISSIONS / f"{name}.json").read_text())
    data["estimation"] = {"range_sd": range_sd, "bearing_sd_deg": bearing_sd_deg, "mu": mu}
    data["seed"] = seed
    mission = mission_from_data(data)
    return mission, simulate(mission, record=False).metrics


@pytest.mark.parametrize("name", ["attack", "fig10-formation"])
def test_exact_sensors_give_every_uav_the_truth_of_what_it_acts_on(name: str) -> None:
    """NOTES: "with zero noise the estimate converges to them": every estimate a law acts on,
    on every tick, is exact, and the fleet agrees on each predator within a few ticks of the
    first sighting (one hop per tick)."""
    mission, m = flown(name)
    assert m["estimation_samples"] > 1000  # the predators were among the fleet
    assert m["estimation_error_max"] == 0.0
    assert m["target_error_max"] == 0.0
    assert m["consensus_unreached"] == 0
    assert m["consensus_time_s"] <= 10 * mission.dt


@pytest.mark.parametrize(
    ("name", "range_sd", "bearing_deg", "mu", "seed"),
    [
        ("attack", 0.5, 2.0, 1.0, 1),
        ("attack", 0.5, 2.0, 0.3, 2),
        ("fig10-formation", 1.0, 3.0, 0.5, 3),
        ("fig10-formation", 0.2, 1.0, 1.0, 4),
    ],
)
def test_noisy_sensors_the_fleet_estimates_within_what_one_sensor_gives(
    name: str, range_sd: float, bearing_deg: float, mu: float, seed: int
) -> None:
    """Eq. (2)'s zero-mean noise n_k: the diffused estimates the laws act on are no worse than
    one measurement at the edge of sensing (95 % within 2.45 sigma of a 2-D normal), the fleet
    still agrees on each predator it meets, and it still keeps its spacing (r/2). (Noise does
    cost the attack time and UAVs: benchmarks/estimation.py measures how much.)"""
    mission, m = flown(name, range_sd, bearing_deg, mu, seed)
    sensing = mission.resolved_sensing_range
    sigma = math.hypot(range_sd, sensing * math.radians(bearing_deg))
    assert m["estimation_samples"] > 1000
    assert 0.0 < m["estimation_error_p50"] < m["estimation_error_p95"] < 2.45 * sigma
    assert m["consensus_unreached"] == 0
    assert m["min_separation"] >= mission.spacing.r / 2
