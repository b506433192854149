"""The compiled world tick (swarmd.kernel.world) equals the core's on random worlds: predators
idle, hunting and returning, crowding each other and the target's zone, a target that flees or
stands, disturbances or none, UAVs caught; and whole missions flown tick by tick stay on the
reference while the rounding allows."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core import world as core
from swarmd.core.modes import PredatorMode
from swarmd.core.plant import disc_disturbance
from swarmd.core.tracking import Tracker
from swarmd.kernel import world as kernel
from swarmd.mission import fleet_poses, load_mission, predator_poses, target_pose, world_params

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
ATTACK = load_mission(MISSIONS / "attack.json")
PARAMS = world_params(ATTACK)
TOL = {"rtol": 1e-9, "atol": 1e-9}


def random_world(
    seed: int, n: int, p: int, side: float
) -> tuple[core.World, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    fleet = np.column_stack((rng.uniform(0, side, (n, 2)), rng.uniform(-np.pi, np.pi, n)))
    pred = np.column_stack((rng.uniform(-5, side + 5, (p, 2)), rng.uniform(-np.pi, np.pi, p)))
    target = np.array([*rng.uniform(0, side, 2), rng.uniform(-np.pi, np.pi)])
    w = core.World.initial(fleet, pred, target)
    adv = w.adversaries
    home = adv.pred_home + rng.normal(0.0, side / 2, (p, 2))  # some far from home: returning
    adv = dataclasses.replace(
        adv,
        pred_home=home,
        pred_mode=rng.integers(0, 3, p),
        pred_tracker=Tracker(
            adv.pred_pose[:, :2] + rng.normal(0, 2, (p, 2)),
            rng.uniform(-np.pi, np.pi, p),
            rng.random(p) < 0.7,
        ),
        target_tracker=Tracker(target[None, :2] + rng.normal(0, 1, (1, 2)),
                               rng.uniform(-np.pi, np.pi, 1), np.array([rng.random() < 0.5])),
    )  # fmt: skip
    w = dataclasses.replace(w, fleet_active=rng.random(n) < 0.85, adversaries=adv)
    u1 = rng.uniform(0.0, 3.0, n)
    u2 = rng.uniform(-1.0, 1.0, n)
    return w, u1, u2


def assert_same_world(a: core.World, b: core.World) -> None:
    np.testing.assert_allclose(b.fleet_pose, a.fleet_pose, **TOL)
    np.testing.assert_array_equal(b.fleet_active, a.fleet_active)
    x, y = a.adversaries, b.adversaries
    np.testing.assert_allclose(y.pred_pose, x.pred_pose, **TOL)
    np.testing.assert_array_equal(y.pred_mode, x.pred_mode)
    np.testing.assert_array_equal(y.pred_prey, x.pred_prey)
    np.testing.assert_allclose(y.pred_tracker.ref, x.pred_tracker.ref, **TOL)
    np.testing.assert_allclose(y.pred_tracker.theta_d, x.pred_tracker.theta_d, **TOL)
    np.testing.assert_array_equal(y.pred_tracker.primed, x.pred_tracker.primed)
    np.testing.assert_allclose(y.target_pose, x.target_pose, **TOL)
    assert y.target_mode == x.target_mode
    np.testing.assert_allclose(y.target_tracker.ref, x.target_tracker.ref, **TOL)
    np.testing.assert_allclose(y.target_tracker.theta_d, x.target_tracker.theta_d, **TOL)
    np.testing.assert_array_equal(y.target_tracker.primed, x.target_tracker.primed)
    assert (b.k, b.t) == (a.k, a.t)


@settings(max_examples=150, deadline=None)
@given(
    st.integers(0, 2**31),
    st.integers(0, 40),
    st.integers(0, 4),
    st.sampled_from([10.0, 40.0, 120.0]),
    st.booleans(),
    st.booleans(),
    st.sampled_from([float("inf"), 30.0]),
)
def test_the_compiled_advance_equals_the_reference(
    seed: int, n: int, p: int, side: float, mobile: bool, disturbed: bool, territory: float
) -> None:
    w, u1, u2 = random_world(seed, n, p, side)
    prm = dataclasses.replace(
        PARAMS,
        target=dataclasses.replace(PARAMS.target, mobile=mobile, r_tp=side / 3),
        predators=dataclasses.replace(
            PARAMS.predators, v_max=np.linspace(1.5, 2.5, p), territory=territory,
            R_ps=side / 2, r_pp=side / 4,
        ),
        fleet=dataclasses.replace(PARAMS.fleet, r_down=side / 8),
    )  # fmt: skip
    rng = np.random.default_rng(seed + 1)
    d = disc_disturbance(rng, n + p + 1, 0.3) if disturbed else None
    a, caught_a = core.advance(w, u1, u2, prm, 0.1, d)
    b, caught_b = kernel.advance(w, u1, u2, prm, 0.1, d)
    assert_same_world(a, b)
    np.testing.assert_array_equal(caught_b, caught_a)


def test_the_attack_mission_flies_the_same_world_for_a_while() -> None:
    """Tick by tick from the same world, for 150 ticks of the attack scenario (predators
    hunting, UAVs evading and caught): the compiled step stays on the reference's."""
    w_a = w_b = core.World.initial(fleet_poses(ATTACK), predator_poses(ATTACK), target_pose(ATTACK))
    rng = np.random.default_rng(1)
    hunted = 0
    for _ in range(150):
        rows = w_a.fleet_pose.shape[0] + w_a.adversaries.pred_pose.shape[0] + 1
        d = disc_disturbance(rng, rows, ATTACK.disturbance.bound)
        w_a, info_a = core.step(w_a, PARAMS, ATTACK.dt, d)
        w_b, info_b = kernel.step(w_b, PARAMS, ATTACK.dt, d)
        assert_same_world(w_a, w_b)
        np.testing.assert_array_equal(info_b.caught, info_a.caught)
        np.testing.assert_array_equal(info_b.fleet.cluster, info_a.fleet.cluster)
        hunted += int((w_a.adversaries.pred_mode == PredatorMode.HUNTING).any())
        w_b = w_a  # fly on from the reference's world: compare ticks, not chaos
    assert hunted > 0
