"""Fleet guidance and the world step: inactivation, determinism, modes (Fig. 2) and purity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.arrival import gathered_radius
from swarmd.core.evasion import approach_angle
from swarmd.core.fleet import NO_NOISE, FleetMemory, FleetObservation, fleet_guidance
from swarmd.core.modes import FleetMode, PredatorMode, TargetMode
from swarmd.core.params import WorldParams
from swarmd.core.params import one as one_record
from swarmd.core.plant import disc_disturbance
from swarmd.core.world import World, advance, observe, step
from swarmd.mission import mission_from_data
from swarmd.mission import world_params as mission_world_params

DT = 0.1
TARGET = np.array([60.0, 60.0, 0.0])


def world_params(n_pred: int = 2, *, mobile: bool = False, planner: str = "line") -> WorldParams:
    """The parameters a mission file gets by default (swarmd.mission fills them), so these
    tests follow the defaults users fly rather than a copy of them."""
    mission = mission_from_data(
        {
            "name": "core-test",
            "fleet": {"count": 1, "layout": {"kind": "grid", "center": [0, 0], "spacing": 4}},
            "target": {"mobile": mobile},
            "guidance": {"evasion_planner": planner},
            "predators": {"agents": [{"position": [0, 100 + 10 * k]} for k in range(n_pred)]},
        }
    )
    return mission_world_params(mission)


def grid(
    n: int, centre: tuple[float, float], spacing: float = 4.0, heading: float = math.pi / 4
) -> np.ndarray:
    cols = math.ceil(math.sqrt(n))
    k = np.arange(n)
    xy = np.stack((k % cols, k // cols), axis=1) * spacing
    xy = xy - xy.mean(axis=0) + np.array(centre)
    return np.column_stack((xy, np.full(n, heading)))


def attack_world(seed: int = 0, n: int = 9) -> World:
    rng = np.random.default_rng(seed)
    fleet = grid(n, (30.0, 30.0))
    fleet[:, :2] += rng.uniform(-0.3, 0.3, (n, 2))
    preds = np.array([[30.0, 48.0, -math.pi / 2], [48.0, 30.0, math.pi]])
    return World.initial(fleet, preds, TARGET)


def snapshot(w: World) -> list[np.ndarray]:
    """Every array of a world, for bitwise comparison."""
    m, a = w.fleet_memory, w.adversaries
    return [
        np.array([w.k, w.t]),
        w.fleet_pose,
        w.fleet_active,
        m.tracker.ref,
        m.tracker.theta_d,
        m.tracker.primed,
        m.vg,
        m.v_prev,
        m.mode,
        m.escaping,
        m.esc_origin,
        m.esc_heading,
        m.esc_step,
        m.estimates.pos,
        m.estimates.age,
        a.pred_pose,
        a.pred_home,
        a.pred_mode,
        a.pred_prey,
        a.pred_tracker.ref,
        a.pred_tracker.theta_d,
        a.target_pose,
        np.array([a.target_mode]),
        a.target_tracker.ref,
    ]


def run(
    w: World, p: WorldParams, steps: int, seed: int, bound: float = 0.05
) -> tuple[list[World], list]:
    rng = np.random.default_rng(seed)
    worlds, infos = [w], []
    n = w.fleet_pose.shape[0] + w.adversaries.pred_pose.shape[0] + 1
    for _ in range(steps):
        w, info = step(w, p, DT, disc_disturbance(rng, n, bound))
        worlds.append(w)
        infos.append(info)
    return worlds, infos


def test_step_is_deterministic_and_pure() -> None:
    p = world_params()
    w0 = attack_world(3)
    before = [x.copy() for x in snapshot(w0)]
    a, ia = run(w0, p, 150, seed=5)
    b, ib = run(w0, p, 150, seed=5)
    for wa, wb in zip(a, b, strict=True):
        for xa, xb in zip(snapshot(wa), snapshot(wb), strict=True):
            np.testing.assert_array_equal(xa, xb)
    for x, y in zip(ia, ib, strict=True):
        np.testing.assert_array_equal(x.caught, y.caught)
        np.testing.assert_array_equal(x.fleet.cluster, y.fleet.cluster)
    # The input world is not mutated by stepping it.
    for x, y in zip(before, snapshot(w0), strict=True):
        np.testing.assert_array_equal(x, y)
    # A different disturbance gives a different trajectory (the draw is really used).
    c, _ = run(w0, p, 20, seed=6)
    assert not np.array_equal(c[-1].fleet_pose, a[20].fleet_pose)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_attack_inactivation_laws(seed: int) -> None:
    p = world_params()
    worlds, infos = run(attack_world(seed), p, 300, seed=seed)
    caught_total = 0
    for prev, new, info in zip(worlds[:-1], worlds[1:], infos, strict=True):
        assert np.all(np.isfinite(new.fleet_pose))
        assert np.all(np.isfinite(new.adversaries.pred_pose))
        # Inactive forever.
        assert not np.any(new.fleet_active & ~prev.fleet_active)
        # Inactive UAVs do not move at all, even under the disturbance.
        still = ~prev.fleet_active
        np.testing.assert_array_equal(new.fleet_pose[still], prev.fleet_pose[still])
        assert np.all(new.fleet_memory.mode[still] == FleetMode.INACTIVE)
        # Within r_down of a predator after the step <=> caught now, by the nearest predator.
        d = np.linalg.norm(
            new.fleet_pose[:, None, :2] - new.adversaries.pred_pose[None, :, :2], axis=2
        )
        hit = prev.fleet_active & (d.min(axis=1) <= p.fleet.r_down)
        np.testing.assert_array_equal(info.caught >= 0, hit)
        np.testing.assert_array_equal(info.caught[hit], np.argmin(d[hit], axis=1))
        np.testing.assert_array_equal(new.fleet_active, prev.fleet_active & ~hit)
        caught_total += int(hit.sum())
        # Active UAVs move at most (speed_max + |Delta|) dt per tick.
        moved = np.linalg.norm(new.fleet_pose[:, :2] - prev.fleet_pose[:, :2], axis=1)
        assert np.all(moved <= DT * (p.fleet.speed_max + 0.05) + 1e-9)
        # Predators never share a prey (Assumption 1) and only hunt active UAVs.
        prey = new.adversaries.pred_prey[new.adversaries.pred_prey >= 0]
        assert prey.size == np.unique(prey).size
        assert np.all(prev.fleet_active[prey])
    assert caught_total == int((~worlds[-1].fleet_active).sum())


@settings(max_examples=10, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_without_predators_everyone_stays_active(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    fleet = grid(n, (10.0, 10.0))
    fleet[:, 2] = rng.uniform(-math.pi, math.pi, n)
    w = World.initial(fleet, np.zeros((0, 3)), TARGET)
    worlds, infos = run(w, world_params(0), 60, seed=seed)
    for wk, info in zip(worlds[1:], infos, strict=True):
        assert wk.fleet_active.all()
        np.testing.assert_array_equal(info.caught, -1)
        assert np.all(wk.fleet_memory.mode != FleetMode.EVADING)
        assert np.all(np.isfinite(wk.fleet_pose))
    # The school moved toward the target.
    start = np.linalg.norm(fleet[:, :2].mean(axis=0) - TARGET[:2])
    end = np.linalg.norm(worlds[-1].fleet_pose[:, :2].mean(axis=0) - TARGET[:2])
    assert end < start - 5.0


def test_a_uav_on_top_of_a_predator_is_caught_by_that_predator() -> None:
    fleet = np.array([[0.0, 0.0, 0.0], [40.0, 0.2, 0.0], [20.0, 20.0, 0.0]])
    preds = np.array([[100.0, 100.0, 0.0], [40.0, 0.0, 0.0]])
    w, info = step(World.initial(fleet, preds, TARGET), world_params(), DT)
    np.testing.assert_array_equal(info.caught, [-1, 1, -1])
    np.testing.assert_array_equal(w.fleet_active, [True, False, True])
    # Next tick: the inactive UAV is not caught again and gets no commands.
    w2, info2 = step(w, world_params(), DT)
    np.testing.assert_array_equal(info2.caught, [-1, -1, -1])
    np.testing.assert_array_equal(w2.fleet_pose[1], w.fleet_pose[1])
    assert w2.fleet_memory.mode[1] == FleetMode.INACTIVE
    assert info2.fleet.cluster[1] == -1


def test_inactive_uavs_get_no_commands_from_guidance() -> None:
    p = world_params()
    w = World.initial(grid(4, (0.0, 0.0)), np.zeros((0, 3)), TARGET)
    w = w._replace(fleet_active=np.array([True, False, True, False]))
    u1, u2, mem, info = fleet_guidance(observe(w, one_record(p), NO_NOISE), w.fleet_memory, DT, p)
    np.testing.assert_array_equal(u1[[1, 3]], 0.0)
    np.testing.assert_array_equal(u2[[1, 3]], 0.0)
    assert np.all(u1[[0, 2]] > 0.0)
    np.testing.assert_array_equal(mem.mode[[1, 3]], FleetMode.INACTIVE)
    # Their links are not part of the network.
    assert not np.isin(info.edge_i, [1, 3]).any()
    assert not np.isin(info.edge_j, [1, 3]).any()


def test_modes_follow_the_documented_priority() -> None:
    fleet = np.array(
        [
            [60.0, 63.0, 0.0],  # 0: near the target AND 7 m from a predator -> evading wins
            [57.0, 57.0, 0.0],  # 1: near the target, no predator -> pursuing
            [63.0, 57.0, 0.0],  # 2: pursuing (same cluster as 1)
            [0.0, 90.0, 0.0],  # 3: 10 m from predator 1, far from the target -> evading
            [20.0, 20.0, 0.0],  # 4: a third cluster, no threat, far from target -> reuniting
            [24.0, 20.0, 0.0],  # 5: reuniting
        ]
    )
    preds = np.array([[60.0, 70.0, 0.0], [0.0, 100.0, 0.0]])
    w = World.initial(fleet, preds, TARGET)
    w1, info = step(w, world_params(), DT)
    assert info.fleet.n_clusters > 1
    np.testing.assert_array_equal(
        w1.fleet_memory.mode,
        [
            FleetMode.EVADING,
            FleetMode.PURSUING,
            FleetMode.PURSUING,
            FleetMode.EVADING,
            FleetMode.REUNITING,
            FleetMode.REUNITING,
        ],
    )
    # One cluster, far from predators and target: foraging.
    w = World.initial(grid(4, (10.0, 10.0)), np.zeros((0, 3)), TARGET)
    w1, info = step(w, world_params(0), DT)
    assert info.fleet.n_clusters == 1
    np.testing.assert_array_equal(w1.fleet_memory.mode, FleetMode.FORAGING)


def test_a_predator_beyond_sensing_range_does_not_make_a_uav_evade() -> None:
    fleet = np.array([[0.0, 0.0, 0.0]])
    w = World.initial(fleet, np.array([[0.0, 12.5, 0.0]]), TARGET)
    w1, _ = step(w, world_params(1), DT)
    assert w1.fleet_memory.mode[0] == FleetMode.FORAGING
    w = World.initial(fleet, np.array([[0.0, 11.5, 0.0]]), TARGET)
    w1, _ = step(w, world_params(1), DT)
    assert w1.fleet_memory.mode[0] == FleetMode.EVADING


def test_the_escape_line_starts_where_the_uav_is_and_turns_away() -> None:
    """Section V-A inside the world: entering r_p starts an escape line at th_p +/- th_c."""
    p = world_params(1)
    fleet = np.array([[0.0, 3.0, 0.0]])  # north-east of a predator that hunts it
    preds = np.array([[-8.0, 0.0, 0.0]])
    w = World.initial(fleet, preds, TARGET)
    w, _ = step(w, p, DT)  # first sighting: no velocity estimate yet, predator far (> r_p)
    started = None
    for _ in range(40):
        prev = w
        w, info = step(w, p, DT)
        if w.fleet_memory.escaping[0] and not prev.fleet_memory.escaping[0]:
            started = (prev, w, info)
            break
    assert started is not None
    prev, w, info = started
    np.testing.assert_allclose(w.fleet_memory.esc_origin[0], prev.fleet_pose[0, :2])
    offset = prev.fleet_pose[0, :2] - prev.adversaries.pred_pose[0, :2]
    th_p = float(approach_angle(info.fleet.pred_vel[:, 0], offset[None, :])[0])
    th_d = float(w.fleet_memory.esc_heading[0])
    assert abs(abs(math.remainder(th_d - th_p, 2 * math.pi)) - p.fleet.evasion_angle) < 1e-9
    # The escape heads to the side of the predator's course the UAV is on (Table 2).
    course = np.array([math.cos(th_p), math.sin(th_p)])
    lateral = course[0] * offset[1] - course[1] * offset[0]
    assert abs(lateral) > 1e-6
    heading_lat = course[0] * math.sin(th_d) - course[1] * math.cos(th_d)
    assert math.copysign(1.0, heading_lat) == math.copysign(1.0, lateral)
    # And away from the predator: the escape direction opens the distance.
    assert math.cos(th_d) * offset[0] + math.sin(th_d) * offset[1] > 0


def test_velocity_estimates_are_finite_differences() -> None:
    """Eqs. (22)-(23): each UAV that measured a predator on two ticks running (or heard of it
    from a neighbour that did) differences its two estimates; the others have none."""
    p = world_params()
    w0 = attack_world(0)
    preds = w0.adversaries.pred_pose.copy()
    preds[0, :2] = [30.0, 42.0]  # within sensing of the fleet's north edge; the other is not
    w0 = World.initial(w0.fleet_pose, preds, TARGET)
    w1, i1 = step(w0, p, DT)
    np.testing.assert_array_equal(i1.fleet.pred_vel, 0.0)  # no previous sample yet
    _w2, i2 = step(w1, p, DT)
    expected = (w1.adversaries.pred_pose[:, :2] - w0.adversaries.pred_pose[:, :2]) / DT
    fresh = (w1.fleet_memory.estimates.age[:, :2] == 0) & (
        _w2.fleet_memory.estimates.age[:, :2] == 0
    )
    assert fresh[:, 0].any()
    assert not fresh[:, 1].any()
    np.testing.assert_allclose(
        i2.fleet.pred_vel[fresh], np.broadcast_to(expected, (*fresh.shape, 2))[fresh], atol=1e-12
    )
    np.testing.assert_array_equal(i2.fleet.pred_vel[~fresh], 0.0)
    np.testing.assert_array_equal(i2.fleet.target_vel, 0.0)  # a stationary target


def test_stationary_target_stays_and_mobile_target_flees() -> None:
    fleet = np.array([[55.0, 60.0, 0.0], [0.0, 0.0, 0.0]])
    for mobile in (False, True):
        w = World.initial(fleet, np.zeros((0, 3)), TARGET)
        worlds, _ = run(w, world_params(0, mobile=mobile), 50, seed=1)
        target = np.array([x.adversaries.target_pose for x in worlds])
        if not mobile:
            np.testing.assert_array_equal(target, np.tile(TARGET, (len(worlds), 1)))
            assert all(x.adversaries.target_mode == TargetMode.IDLE for x in worlds)
        else:
            assert worlds[1].adversaries.target_mode == TargetMode.FLEEING
            # It ran away from the UAV that came close (east, the UAV is to its west).
            assert target[-1, 0] > TARGET[0] + 1.0
            steps = np.linalg.norm(np.diff(target[:, :2], axis=0), axis=1)
            assert np.all(steps <= DT * (1.0 + 0.05) + 1e-9)


def test_predators_idle_until_prey_within_sensing_range() -> None:
    fleet = grid(4, (0.0, 0.0))
    preds = np.array([[100.0, 100.0, 0.0], [10.0, 0.0, math.pi]])
    w, _ = step(World.initial(fleet, preds, TARGET), world_params(), DT)
    np.testing.assert_array_equal(
        w.adversaries.pred_mode, [PredatorMode.IDLE, PredatorMode.HUNTING]
    )
    assert w.adversaries.pred_prey[0] == -1
    assert w.adversaries.pred_prey[1] >= 0


def test_advance_without_guidance_memory_keeps_the_old_memory() -> None:
    p = world_params()
    w = attack_world(0)
    n = w.fleet_pose.shape[0]
    w1, caught = advance(w, np.zeros(n), np.zeros(n), p, DT)
    assert w1.fleet_memory is w.fleet_memory
    np.testing.assert_array_equal(w1.fleet_pose, w.fleet_pose)
    assert w1.k == 1
    assert w1.t == pytest.approx(DT)
    np.testing.assert_array_equal(caught, -1)


def test_the_world_keeps_stepping_after_the_last_uav_is_caught() -> None:
    fleet = np.array([[0.0, 0.0, 0.0]])
    preds = np.array([[0.5, 0.0, 0.0]])
    w, info = step(World.initial(fleet, preds, TARGET), world_params(1), DT)
    np.testing.assert_array_equal(info.caught, [0])
    assert not w.fleet_active.any()
    w, _ = step(w, world_params(1), DT)  # the last prey is gone: predators go idle
    np.testing.assert_array_equal(w.adversaries.pred_prey, -1)
    assert w.adversaries.pred_mode[0] == PredatorMode.IDLE


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_predators_starting_outside_the_no_go_circle_never_enter_it(seed: int) -> None:
    """Eq. (26) with the guard band, through the tracking controller and the plant: predators
    hunting a fleet gathered on the target skirt the r_ft circle (measured margin about 0.8 m)."""
    rng = np.random.default_rng(seed)
    fleet = grid(9, (60.0 + rng.uniform(-3.0, 3.0), 60.0 + rng.uniform(-3.0, 3.0)))
    ang = rng.uniform(-math.pi, math.pi, 2)
    preds = np.column_stack((60.0 + 16.0 * np.cos(ang), 60.0 + 16.0 * np.sin(ang), ang + math.pi))
    p = world_params()
    worlds, _ = run(World.initial(fleet, preds, TARGET), p, 400, seed)
    d = np.array(
        [np.linalg.norm(w.adversaries.pred_pose[:, :2] - TARGET[:2], axis=1) for w in worlds]
    )
    assert d.min() >= p.predators.r_ft
    # They were hunting, not idling far away.
    assert any((w.adversaries.pred_mode == PredatorMode.HUNTING).any() for w in worlds)


@pytest.mark.parametrize("distance", [25.0, 19.0, 15.0, 12.5, 11.0, 6.0])
def test_a_stationary_target_is_approached_tapering_inside_the_arrival_radius(
    distance: float,
) -> None:
    """The schema's arrival_radius (20 m by default): the approach speed to a stationary target
    tapers linearly to zero over it, in pursuit or not (pursuit_radius, 12 m, is another
    radius), ending at the rim of the disc the gathered lattice needs (swarmd.core.arrival; for
    a UAV alone r / sqrt(pi)). A bug had the taper start only inside the pursuit radius: speed
    1.0 at 12.5 m, then 0.6 at 11.9 m."""
    p = world_params(0)
    assert p.fleet.arrival_radius == 20.0
    assert p.fleet.pursuit_radius < 15.0
    pose = np.array([[60.0 - distance, 60.0, 0.0]])  # alone, heading at the target
    obs = FleetObservation.exact(
        pose, np.ones(1, bool), np.zeros((0, 2)), np.zeros(0, bool), TARGET[:2], 10.0
    )
    _, _, memory, _ = fleet_guidance(obs, FleetMemory.initial(pose, 0, TARGET[:2]), DT, p)
    speed = float(np.hypot(*memory.v_prev[0]))  # the combined velocity of eq. (18)
    f = p.fleet
    rim = gathered_radius(1, p.spacing.r, f.gather_area)
    expected = min(f.v_max, f.lam * f.alpha * min(1.0, (distance - rim) / f.arrival_radius))
    assert speed == pytest.approx(expected, rel=1e-9)
