"""The fleet guidance with bodies out of the network (swarmd.core.fleet.FleetObservation.bodies):
a body near an active UAV only ever pushes it away, and changes nothing else of the tick."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmd.core.fleet import NO_BODIES, fleet_guidance
from tests.unit.oracle_cases import random_dt, random_fleet, random_params


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40), st.floats(1e-3, 0.5))
def test_a_body_within_half_r_only_pushes_the_fleet_away(seed: int, n: int, frac: float) -> None:
    """For random fleets, memories and parameters: a body within r/2 of an active UAV changes
    the combined velocity (eq. 18) of every active UAV within r of it by a component away from
    it (strictly so, within r/2, while neither velocity is saturated and the UAV is not escaping,
    whose line replaces eq. 18), and nothing else: no other UAV's velocity, and not the graph, the
    clusters, the diffusion of v^g or of the estimates."""
    rng = np.random.default_rng(seed)
    p = int(rng.integers(0, 3))
    fixed = {"gamma": rng.uniform(0.5, 5.0)}
    if rng.random() < 0.5:  # mostly unsaturated: the strict half of the law is exercised
        fixed["v_max"] = 1e3
    prm = random_params(rng, p, fleet=fixed)
    obs, mem = random_fleet(rng, prm, n, p)
    obs = obs._replace(bodies=NO_BODIES)
    act = np.flatnonzero(obs.active)
    assume(act.size > 0)
    r = prm.spacing.r
    k = int(rng.choice(act))
    angle = rng.uniform(-np.pi, np.pi)
    body = obs.pose[k, :2] + frac * r * np.array([np.cos(angle), np.sin(angle)])
    dt = random_dt(rng)
    _, _, plain, info = fleet_guidance(obs, mem, dt, prm)
    _, _, pushed, info_b = fleet_guidance(obs._replace(bodies=body[None, :]), mem, dt, prm)
    off = body - obs.pose[:, :2]
    d = np.linalg.norm(off, axis=1)
    near = obs.active & (d < r)
    assert near[k]
    change = pushed.v_prev - plain.v_prev
    along = np.einsum("ij,ij->i", change, off)
    assert (along[near] <= 1e-9 * (1.0 + d[near])).all()
    v_max = prm.fleet.v_max
    free = (
        near
        & (d < r / 2)
        & ~pushed.escaping
        & (np.linalg.norm(plain.v_prev, axis=1) < v_max * (1 - 1e-9))
        & (np.linalg.norm(pushed.v_prev, axis=1) < v_max * (1 - 1e-9))
    )
    assert (along[free] < 0.0).all()
    np.testing.assert_array_equal(pushed.v_prev[~near], plain.v_prev[~near])
    np.testing.assert_array_equal(pushed.vg, plain.vg)
    np.testing.assert_array_equal(pushed.estimates.pos, plain.estimates.pos)
    np.testing.assert_array_equal(pushed.estimates.age, plain.estimates.age)
    np.testing.assert_array_equal(info_b.cluster, info.cluster)
    assert info_b.n_clusters == info.n_clusters
    np.testing.assert_array_equal(info_b.nearest, info.nearest)
    np.testing.assert_array_equal(info_b.edge_i, info.edge_i)
    np.testing.assert_array_equal(info_b.edge_j, info.edge_j)
