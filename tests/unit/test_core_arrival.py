"""Arrival on the target (swarmd.core.arrival) and the pursuit of a fleeing target in eq. (18)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.arrival import arrival, gathered_radius
from swarmd.core.diffusion import atc_group_velocity
from swarmd.core.fish import ZONE_I, ZONE_IV
from swarmd.core.fleet import _combined_velocity
from swarmd.core.neighbours import radius_graph
from swarmd.core.params import FleetParams, one
from swarmd.mission.layouts import grid_positions

R = 4.0


def fleet(**changes: float) -> FleetParams:
    values = {
        "alpha": 1.5, "beta": 1.0, "gamma": 3.0, "lam": 0.25, "mu": 0.5, "v_max": 2.0,
        "speed_max": 2.5, "yaw_rate_max": 1.5, "r_p": 6.0, "r_down": 1.0, "sensing_range": 12.0,
        "evasion_angle": 0.8, "evasion_speed": 2.0, "line_escape": True, "pursuit_radius": 12.0,
        "arrival_radius": 20.0, "gather_area": 1.0,
    } | changes  # fmt: skip
    return FleetParams(**values)  # type: ignore[arg-type]


def pull(
    pos: np.ndarray,
    target: np.ndarray,
    labels: np.ndarray | None = None,
    zone: np.ndarray | None = None,
    **changes: float,
) -> tuple[np.ndarray, np.ndarray]:
    """arrival() on eq. (8)'s bearings, as guidance_tick feeds it."""
    n = len(pos)
    labels = np.zeros(n, np.int64) if labels is None else labels
    zone = np.full(n, ZONE_I, np.int64) if zone is None else zone
    rows = np.broadcast_to(target, (n, 2)).copy()
    off = rows - pos
    va = off / np.maximum(np.hypot(*off.T), 1e-12)[:, None]
    return arrival(pos, rows, zone, labels, int(labels.max()) + 1, va, R, one(fleet(**changes)))


def test_a_lone_uav_flies_eq_8_tapered_to_the_rim_of_its_disc() -> None:
    rim = gathered_radius(1, R, 1.0)
    for d, taper in [(100.0, 1.0), (rim + 10.0, 0.5), (rim + 1e-3, 0.0), (rim / 2, 0.0)]:
        va, pursuing = pull(np.array([[d, 0.0]]), np.zeros(2))
        np.testing.assert_allclose(va[0], [-taper, 0.0], atol=1e-4)
        assert pursuing[0] == (d < 12.0)


def test_a_cluster_far_from_the_target_pulls_as_one_body() -> None:
    # The members' pulls differ by half as much as eq. (8)'s bearings (the converging half
    # that keeps stragglers in): the lattice is carried, not squeezed.
    pos = grid_positions(225, (0.0, 0.0), R)
    target = np.array([0.0, 500.0])
    va, pursuing = pull(pos, target)
    bearings = (target - pos) / np.hypot(*(target - pos).T)[:, None]
    spread = np.abs(va - va.mean(axis=0)).max()
    np.testing.assert_allclose(spread, 0.5 * np.abs(bearings - bearings.mean(axis=0)).max())
    np.testing.assert_allclose(va.mean(axis=0), bearings.mean(axis=0), atol=1e-12)
    assert not pursuing.any()


def test_a_gathered_lattice_centred_on_the_target_is_not_pulled() -> None:
    # The paper's Fig. 10: the gathered fleet holds the lattice; no UAV inside the disc is
    # pulled at all, and the UAVs of the corners (outside it) only inward, gently.
    pos = grid_positions(225, (0.0, 0.0), R)
    va, pursuing = pull(pos, np.zeros(2))
    rim = gathered_radius(225, R, 1.0)
    inside = np.hypot(*pos.T) <= rim
    assert np.abs(va[inside]).max() < 1e-9
    assert (np.einsum("ij,ij->i", va[~inside], -pos[~inside]) > 0).all()
    assert np.hypot(*va.T).max() < 0.5
    assert pursuing[inside].all()


def test_the_disc_grows_as_sqrt_n_and_pursuit_reaches_it() -> None:
    assert math.isclose(gathered_radius(400, R, 1.0), 2 * gathered_radius(100, R, 1.0))
    assert math.isclose(math.pi * gathered_radius(100, R, 1.0) ** 2, 100 * R * R)
    pos = grid_positions(400, (0.0, 0.0), R)
    _, pursuing = pull(pos, np.zeros(2))
    far = np.hypot(*pos.T) < gathered_radius(400, R, 1.0)
    assert (far & (np.hypot(*pos.T) > 12.0)).any()
    assert pursuing[far].all()


def test_each_cluster_uses_its_own_size_and_bearing() -> None:
    # Two clusters, one of 25 near the target and one UAV alone: the lone UAV is pulled in
    # full, by its own bearing; the cluster by its own disc.
    pos = np.vstack([grid_positions(25, (0.0, 0.0), R), [[60.0, 0.0]]])
    labels = np.r_[np.zeros(25, np.int64), 1]
    va, pursuing = pull(pos, np.zeros(2), labels)
    np.testing.assert_allclose(va[-1], [-1.0, 0.0])
    assert not pursuing[-1]
    assert pursuing[:25].all()


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_evaders_keep_their_velocity_and_order_does_not_matter(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    pos = rng.uniform(-50.0, 50.0, (n, 2))
    labels = rng.integers(0, 3, n)
    labels = np.unique(labels, return_inverse=True)[1].astype(np.int64)
    zone = np.where(rng.random(n) < 0.3, ZONE_IV, ZONE_I).astype(np.int64)
    target = rng.uniform(-30.0, 30.0, 2)
    rows = np.broadcast_to(target, (n, 2)).copy()
    va = rng.normal(size=(n, 2))
    rec = one(fleet())
    out, pursuing = arrival(pos, rows, zone, labels, int(labels.max()) + 1, va, R, rec)
    evading = zone != ZONE_I
    np.testing.assert_array_equal(out[evading], va[evading])
    assert not pursuing[evading].any()
    p = rng.permutation(n)
    out_p, pursuing_p = arrival(
        pos[p], rows[p], zone[p], labels[p], int(labels.max()) + 1, va[p], R, rec
    )
    np.testing.assert_allclose(out_p, out[p], atol=1e-12)
    np.testing.assert_array_equal(pursuing_p, pursuing[p])


def test_a_fleet_pursuing_a_target_settles_at_the_target_velocity() -> None:
    # Section III-C: "UAVs are also aware of the speed of the target and therefore adapt their
    # velocities accordingly". Two UAVs r apart (no spring), pursuing, nothing else pulling: the
    # consensus of eq. (17) and eq. (18) settle at the target's velocity, not at v^f / lam (the
    # target's velocity added outside the individual term fed back through v^g: 4 v^f here).
    f = fleet()
    rec = one(f)
    graph = radius_graph(np.array([[0.0, 0.0], [R, 0.0]]), 2 * R)
    target_vel = np.array([0.3, 0.1])
    zeros, delta = np.zeros((2, 2)), np.zeros((2, 2))
    vg, v = np.zeros((2, 2)), np.zeros((2, 2))
    pursuing = np.ones(2, np.bool_)
    for _ in range(400):
        vg = atc_group_velocity(graph, vg, v, f.mu)
        each = np.ascontiguousarray(np.broadcast_to(target_vel, (2, 2)))  # every UAV's estimate
        v = _combined_velocity(zeros, zeros, vg, delta, pursuing, each, rec, True)
    np.testing.assert_allclose(v, np.broadcast_to(target_vel, (2, 2)), atol=1e-6)
