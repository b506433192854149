"""The product's whole guidance tick (swarmd.core.fleet.fleet_guidance) equals the oracle's on
random states and random parameters: every command, every field of the new memory and every
diagnostic, for fleets split or whole, partly inactive, with bodies out of the network among
them, with predators near and far, seen and not, escapes starting, running and ending, both
evasion planners, both kinds of target, and DBSCAN with min_samples 1 and above."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmd.core.fleet import fleet_guidance
from swarmd.core.params import WorldParams
from tests.oracle import fleet as oracle
from tests.unit.oracle_cases import (
    border_tie,
    compare,
    oracle_memory,
    oracle_observation,
    random_dt,
    random_fleet,
    random_params,
)


def both_ticks(obs, mem, dt: float, prm: WorldParams):  # type: ignore[no-untyped-def]
    got = fleet_guidance(obs, mem, dt, prm)
    ref = oracle.fleet_guidance(oracle_observation(obs), oracle_memory(mem), dt, prm)
    return got, ref


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 60), st.integers(0, 4))
def test_the_guidance_tick_equals_the_oracle(seed: int, n: int, p: int) -> None:
    rng = np.random.default_rng(seed)
    prm = random_params(rng, p)
    obs, mem = random_fleet(rng, prm, n, p)
    s = prm.spacing
    assume(not border_tie(obs.pose[obs.active, :2], s.comm_range, s.min_samples))
    got, ref = both_ticks(obs, mem, random_dt(rng), prm)
    assert not compare(got, ref, mem, obs.active)


def test_the_random_ticks_reach_every_branch() -> None:
    """The draws of the test above do reach what it claims: splits, every mode, escapes
    starting and running, inactive UAVs, both planners, both targets, min_samples > 1, bodies
    out of the network within r of an active UAV."""
    seen: dict[str, int] = {}

    def count(key: str, hit: bool) -> None:
        seen[key] = seen.get(key, 0) + int(hit)

    for seed in range(150):
        rng = np.random.default_rng(seed)
        n, p = int(rng.integers(0, 61)), int(rng.integers(0, 5))
        prm = random_params(rng, p)
        obs, mem = random_fleet(rng, prm, n, p)
        u1, _, new, info = fleet_guidance(obs, mem, random_dt(rng), prm)
        for mode in range(5):
            count(f"mode {mode}", bool((new.mode == mode).any()))
        count("split", info.n_clusters > 1)
        count("escape starts", bool((new.escaping & ~mem.escaping).any()))
        count("escape runs", bool((new.escaping & mem.escaping).any()))
        count("escape ends", bool((~new.escaping & mem.escaping & obs.active).any()))
        count("radial", not prm.fleet.line_escape and bool((new.mode == 1).any()))
        count("mobile pursuit", prm.target.mobile and bool((new.mode == 3).any()))
        count("stationary pursuit", not prm.target.mobile and bool((new.mode == 3).any()))
        count("min_samples > 1", prm.spacing.min_samples > 1 and info.n_clusters > 0)
        count("unprimed", bool((~mem.tracker.primed & obs.active).any()))
        count("speed saturated", bool(np.isclose(u1, prm.fleet.speed_max).any()))
        gap = obs.bodies[None, :, :] - obs.pose[obs.active, None, :2]
        count("body within r", bool((np.linalg.norm(gap, axis=2) < prm.spacing.r).any()))
    assert all(v >= 3 for v in seen.values()), seen


def test_many_ticks_fed_their_own_memory_stay_equal() -> None:
    """Fed back the product's memory for 60 ticks (the oracle ticks from the same memory each
    time: ticks are compared, not the chaos of a trajectory), on a split fleet."""
    rng = np.random.default_rng(11)
    prm = random_params(rng, 2, spacing={"min_samples": 1}, fleet={"line_escape": True})
    obs, mem = random_fleet(rng, prm, 40, 2)
    obs = obs._replace(active=np.ones(40, dtype=bool))
    splits = 0
    for _ in range(60):
        got, ref = both_ticks(obs, mem, 0.1, prm)
        assert not compare(got, ref, mem, obs.active)
        mem = got[2]
        splits += got[3].n_clusters > 1
    assert splits > 0
