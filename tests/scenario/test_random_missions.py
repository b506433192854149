"""The paper's claims on random missions (tests/scenario/random_missions.py), not only on the
five of missions/: a few seeds in the default run, 200 under `-m random_long`.

Per mission, read off the trajectory (tests/scenario/lattice.py) and the run's metrics:
- no two UAVs closer than r/2 while neither is evading nor was in the last RECOVER_S (Section
  IV-A: the UAVs "keep a safe distance r from each other to prevent collision"; Fig. 14: during
  evasion "the distance between two UAVs becomes smaller than what it is required", and two
  UAVs that neared while evading take a moment to part);
- spacing compliance (eq. 15 on the nearest neighbour) >= 0.9 in transit (FORAGING) and on the
  target (PURSUING: gathered on a stationary one, chasing a fleeing one), over the ticks the
  paper claims it: SETTLE_S after the start and after the last evasion ("the distance
  requirement could not be satisfied during transient or evasion modes", Section VIII);
- predators outside r_ft - 0.5 once out of it (Section II: "the target is an obstacle and has a
  zone that they cannot access");
- no prey stolen (Assumption 1);
- the target reached or pursued: the survivors' centroid within r of it at some tick (Section
  II: "the UAV fleet will gather on the target" / "pursues the target").
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import pytest

from swarmd.core.modes import FleetMode
from swarmd.mission import Mission
from swarmd.sim.runner import simulate
from tests.scenario.lattice import (
    centroid_to_target,
    compliance_by_mode,
    min_calm_separation,
    settled_ticks,
)
from tests.scenario.random_missions import draw

pytestmark = pytest.mark.scenario

DEFAULT_SEEDS = [0, 1, 2, 3]
LONG_SEEDS = range(100, 300)
SETTLE_S = 30.0
RECOVER_S = 5.0  # after its own evasion a UAV is given this long to clear the UAVs it neared
EVERY = 5  # compliance on every 5th tick: the claim is a fraction, not an extreme

# The missions that break a claim today, with what they measured (closing note of issue 10).
# Every one has predators; no predator-free mission breaks a claim. Of the 24 that broke one
# before eq. (16) took the communication neighbours of a UAV with no social one, 21 now hold:
# an attack left stragglers between the social range r + eps and the communication range, which
# no spring reached. Those left: predators that never abandon keep the fleet evading until the
# mission ends, so that it never settles on the target; and one large fleet chasing a fleeing
# target whose rim UAVs, now pulled in, come under r/2 once.
KNOWN: dict[int, str] = {
    137: "127 UAVs, 1 predator, fleeing target: min separation 1.44 < r/2 = 1.5, 5.8 m off",
    185: "10 UAVs, 2 predators: the target never reached: centroid 11.1 m off",
    222: "18 UAVs, 3 predators: the target never reached: centroid 3.3 m off",
    227: "30 UAVs, 2 predators: the target never reached: centroid 3.4 m off",
}


@dataclass(frozen=True)
class Claims:
    """What one random mission showed, each claim's measured value."""

    mission: Mission
    min_separation: float
    compliance: dict[FleetMode, tuple[float, int]]
    predator_to_target: float | None
    prey_steals: int
    closest_centroid: float

    def broken(self) -> list[str]:
        """Each claim the mission breaks, with its value."""
        m = self.mission
        out = []
        if self.min_separation < m.spacing.r / 2:
            out.append(f"min separation {self.min_separation:.2f} < r/2 = {m.spacing.r / 2}")
        for mode in (FleetMode.FORAGING, FleetMode.PURSUING):
            fraction, ticks = self.compliance.get(mode, (1.0, 0))
            if ticks >= 20 * EVERY and fraction < 0.9:
                out.append(f"{mode.name} compliance {fraction:.3f} < 0.9 ({ticks} UAV-ticks)")
        if self.predator_to_target is not None and self.predator_to_target < m.target.r_ft - 0.5:
            out.append(f"a predator {self.predator_to_target:.2f} m from the target")
        if self.prey_steals:
            out.append(f"{self.prey_steals} prey stolen")
        if self.closest_centroid > m.spacing.r:
            out.append(f"the target never reached: centroid {self.closest_centroid:.1f} m off")
        return out


@cache
def claims(seed: int) -> Claims:
    mission = draw(seed)
    result = simulate(mission)
    traj = result.trajectory
    assert traj is not None
    ticks = settled_ticks(traj, mission.dt, SETTLE_S)
    recover = round(RECOVER_S / mission.dt)
    ticks[np.arange(len(ticks)) % EVERY != 0] = False
    return Claims(
        mission=mission,
        min_separation=min_calm_separation(traj, recover),
        compliance=compliance_by_mode(traj, mission.spacing.r, mission.spacing.eps, ticks),
        predator_to_target=result.metrics["predator_min_target_distance"],
        prey_steals=result.metrics["prey_steals"],
        closest_centroid=float(centroid_to_target(traj).min()),
    )


def describe(c: Claims) -> str:
    m = c.mission
    return (
        f"{m.name}: N = {m.fleet.count}, r = {m.spacing.r}, {len(m.predators.agents)} predators, "
        f"{'fleeing' if m.target.mobile else 'stationary'} target"
    )


def seeds(chosen: Iterable[int]) -> list[Any]:
    """`chosen`, those of KNOWN as strict expected failures (a fix makes them fail loudly)."""
    return [
        pytest.param(s, marks=pytest.mark.xfail(strict=True, reason=KNOWN[s])) if s in KNOWN else s
        for s in chosen
    ]


@pytest.mark.parametrize("seed", seeds(DEFAULT_SEEDS))
def test_random_mission_keeps_the_claims(seed: int) -> None:
    c = claims(seed)
    assert not c.broken(), f"{describe(c)}: {c.broken()}"


@pytest.mark.random_long
@pytest.mark.parametrize("seed", seeds(LONG_SEEDS))
def test_many_random_missions_keep_the_claims(seed: int) -> None:
    c = claims(seed)
    assert not c.broken(), f"{describe(c)}: {c.broken()}"


def test_the_generator_covers_the_ranges() -> None:
    drawn = [draw(seed) for seed in range(200)]
    sizes = [m.fleet.count for m in drawn]
    spacing = [m.fleet.layout.spacing / m.spacing.r for m in drawn]  # type: ignore[union-attr]
    assert min(sizes) <= 5
    assert max(sizes) >= 200
    assert min(spacing) < 0.75
    assert max(spacing) > 1.25
    assert {len(m.predators.agents) for m in drawn} == {0, 1, 2, 3, 4}
    assert {m.target.mobile for m in drawn} == {True, False}
    assert any(m.fleet.layout.jitter > 0 for m in drawn)  # type: ignore[union-attr]
    assert draw(7) == draw(7)
