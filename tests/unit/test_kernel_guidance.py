"""The compiled guidance tick (swarmd.kernel) equals the numpy reference (swarmd.core) on random
states: every command, every field of the new memory and every diagnostic, for fleets split or
whole, partly inactive, with predators near and far, escapes starting, running and ending, both
evasion planners and both kinds of target. The graph pieces are checked on their own too."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.clustering import component_labels as reference_components
from swarmd.core.fleet import FleetMemory, FleetObservation
from swarmd.core.fleet import fleet_guidance as reference
from swarmd.core.neighbours import radius_graph
from swarmd.core.params import WorldParams
from swarmd.core.tracking import Tracker
from swarmd.kernel import graph
from swarmd.kernel.guidance import fleet_guidance as compiled
from swarmd.mission import load_mission, world_params

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

PARAMS = world_params(load_mission(MISSIONS / "attack.json"))
TOL = {"rtol": 1e-9, "atol": 1e-9}


def random_state(
    seed: int, n: int, p: int, side: float
) -> tuple[FleetObservation, FleetMemory, bool]:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, side, (n, 2))
    pose = np.column_stack((pos, rng.uniform(-np.pi, np.pi, n)))
    active = rng.random(n) < 0.85 if rng.random() < 0.5 else np.ones(n, dtype=bool)
    # Predators among the fleet, so that every zone of Fig. 6 occurs.
    pred = rng.uniform(-5.0, side + 5.0, (p, 2))
    seen = rng.random(p) < 0.8
    target = rng.uniform(-20.0, side + 20.0, 2)
    obs = FleetObservation(pose, active, pred, seen, target)
    mem = FleetMemory(
        tracker=Tracker(
            pos + rng.normal(0.0, 2.0, (n, 2)), rng.uniform(-np.pi, np.pi, n), rng.random(n) < 0.7
        ),
        vg=rng.normal(0.0, 1.0, (n, 2)),
        v_prev=rng.normal(0.0, 1.0, (n, 2)),
        mode=rng.integers(0, 5, n),
        escaping=rng.random(n) < 0.3,
        esc_origin=pos + rng.normal(0.0, 3.0, (n, 2)),
        esc_heading=rng.uniform(-np.pi, np.pi, n),
        esc_step=rng.integers(0, 8, n).astype(np.float64),
        pred_prev=pred + rng.normal(0.0, 0.3, (p, 2)),
        pred_prev_seen=rng.random(p) < 0.8,
        target_prev=target + rng.normal(0.0, 0.2, 2),
        target_prev_valid=bool(rng.random() < 0.7),
    )
    return obs, mem, bool(rng.random() < 0.5)


def params_for(seed: int) -> WorldParams:
    rng = np.random.default_rng(seed + 1)
    fleet = dataclasses.replace(
        PARAMS.fleet, evasion_planner="line" if rng.random() < 0.7 else "radial"
    )
    spacing = dataclasses.replace(
        PARAMS.spacing, reunion_range=float("inf") if rng.random() < 0.5 else 25.0
    )
    return dataclasses.replace(PARAMS, fleet=fleet, spacing=spacing)


def assert_equal_ticks(a: Any, b: Any) -> None:
    u1a, u2a, ma, ia = a
    u1b, u2b, mb, ib = b
    np.testing.assert_allclose(u1b, u1a, **TOL)
    np.testing.assert_allclose(u2b, u2a, **TOL)
    for name in ("vg", "v_prev", "esc_origin", "esc_heading", "esc_step", "pred_prev"):
        np.testing.assert_allclose(getattr(mb, name), getattr(ma, name), **TOL, err_msg=name)
    np.testing.assert_allclose(mb.tracker.ref, ma.tracker.ref, **TOL)
    np.testing.assert_allclose(mb.tracker.theta_d, ma.tracker.theta_d, **TOL)
    np.testing.assert_array_equal(mb.tracker.primed, ma.tracker.primed)
    np.testing.assert_array_equal(mb.mode, ma.mode)
    np.testing.assert_array_equal(mb.escaping, ma.escaping)
    np.testing.assert_array_equal(mb.pred_prev_seen, ma.pred_prev_seen)
    np.testing.assert_allclose(mb.target_prev, ma.target_prev, **TOL)
    assert mb.target_prev_valid == ma.target_prev_valid
    np.testing.assert_array_equal(ib.cluster, ia.cluster)
    assert ib.n_clusters == ia.n_clusters
    np.testing.assert_allclose(ib.nearest, ia.nearest, **TOL)
    edges_a, edges_b = (
        sorted(zip(x.edge_i.tolist(), x.edge_j.tolist(), x.edge_dist.tolist(), strict=True))
        for x in (ia, ib)
    )
    assert [e[:2] for e in edges_b] == [e[:2] for e in edges_a]
    np.testing.assert_allclose([e[2] for e in edges_b], [e[2] for e in edges_a], **TOL)
    np.testing.assert_allclose(ib.pred_vel, ia.pred_vel, **TOL)
    np.testing.assert_allclose(ib.target_vel, ia.target_vel, **TOL)


@settings(max_examples=150, deadline=None)
@given(
    st.integers(0, 2**31),
    st.integers(0, 45),
    st.integers(0, 3),
    st.sampled_from([6.0, 20.0, 60.0, 150.0]),
)
def test_the_compiled_tick_equals_the_reference(seed: int, n: int, p: int, side: float) -> None:
    obs, mem, mobile = random_state(seed, n, p, side)
    prm = params_for(seed)
    args = (obs, mem, 0.1, prm.spacing, prm.fleet, prm.control, mobile)
    assert_equal_ticks(reference(*args), compiled(*args))


def test_many_ticks_of_a_split_fleet_stay_equal() -> None:
    """Fed back its own memory for 60 ticks, the compiled tick stays on the reference's."""
    obs, mem, mobile = random_state(7, 40, 2, 60.0)
    obs = dataclasses.replace(obs, active=np.ones(40, dtype=bool))
    mem_a = mem_b = mem
    for _ in range(60):
        a = reference(obs, mem_a, 0.1, PARAMS.spacing, PARAMS.fleet, PARAMS.control, mobile)
        b = compiled(obs, mem_b, 0.1, PARAMS.spacing, PARAMS.fleet, PARAMS.control, mobile)
        assert_equal_ticks(a, b)
        mem_a, mem_b = a[2], b[2]
        assert a[3].n_clusters > 1  # the reunion pull was exercised all along


def test_dbscan_with_min_samples_runs_the_reference() -> None:
    obs, mem, mobile = random_state(3, 30, 1, 40.0)
    spacing = dataclasses.replace(PARAMS.spacing, min_samples=3)
    args = (obs, mem, 0.1, spacing, PARAMS.fleet, PARAMS.control, mobile)
    assert_equal_ticks(reference(*args), compiled(*args))


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 2**31),
    st.integers(0, 300),
    st.floats(0.5, 30.0),
    st.sampled_from([1.0, 40.0, 400.0]),
)
def test_radius_pairs_and_components_equal_the_reference(
    seed: int, n: int, radius: float, side: float
) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-side, side, (n, 2))
    if n > 3:
        pos[1] = pos[0]  # coincident UAVs are neighbours at distance 0
    ref = radius_graph(pos, radius)
    ei, ej, dist, offset = graph.radius_pairs(pos, radius)
    got = sorted(zip(ei.tolist(), ej.tolist(), strict=True))
    assert got == sorted(zip(ref.i.tolist(), ref.j.tolist(), strict=True))
    assert all(i < j for i, j in got)
    np.testing.assert_allclose(dist, np.hypot(offset[:, 0], offset[:, 1]), **TOL)
    np.testing.assert_allclose(offset, pos[ej] - pos[ei], **TOL)
    labels, count = graph.component_labels(n, ei, ej)
    np.testing.assert_array_equal(labels, reference_components(ref))
    assert count == (int(labels.max()) + 1 if n else 0)
    nearest = graph.nearest_distance(n, ei, ej, dist)
    np.testing.assert_allclose(nearest, ref.nearest_distance(), **TOL)


@pytest.mark.parametrize("radius", [0.0, -1.0])
def test_no_pairs_without_a_positive_radius(radius: float) -> None:
    ei, _, _, _ = graph.radius_pairs(np.zeros((5, 2)), radius)
    assert ei.size == 0


WARM_CHECK = """
import numpy as np
from swarmd.core.fleet import FleetMemory, FleetObservation, restart
from swarmd.kernel import graph, laws
from swarmd.kernel.guidance import _network, _tick, fleet_guidance, warm_up
from swarmd.mission import load_mission, world_params
p = world_params(load_mission(MISSION))
warm_up()
kernels = (_network, _tick, laws.nearest_other_cluster, graph.nearest_distance)
before = [len(k.signatures) for k in kernels]
rng = np.random.default_rng(5)
pose = np.zeros((30, 3))
pose[:, :2] = rng.uniform(0.0, 80.0, (30, 2))  # as Roster.poses builds it
mem = restart(FleetMemory.initial(pose, 2), np.arange(30) < 3, pose)
active = np.isfinite(pose[:, 0]) & (np.arange(30) != 4)
pred = np.nan_to_num(np.array([[10.0, 10.0], [np.nan, np.nan]]))
obs = FleetObservation(pose, active, pred, np.array([True, False]), np.array([40.0, 40.0]))
for _ in range(3):
    _, _, mem, _ = fleet_guidance(obs, mem, 0.1, p.spacing, p.fleet, p.control, False)
print(before == [len(k.signatures) for k in kernels], before)
"""


def test_warm_up_compiles_what_the_daemon_calls() -> None:
    """A tick after warm_up compiles nothing new: a new specialisation would stall a live tick
    for seconds (the daemon warms up during discovery). In a fresh process, so that no other
    test has compiled it first."""
    code = WARM_CHECK.replace("MISSION", repr(str(MISSIONS / "attack.json")))
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    assert run.stdout.startswith("True"), run.stdout + run.stderr


@pytest.mark.parametrize("writable", [True, False])
def test_the_kernels_run_with_or_without_a_writable_cache(tmp_path: Path, writable: bool) -> None:
    """The disk cache goes where it can be written; without any place, kernels still run."""
    code = (
        "import numpy as np, swarmd.kernel as k; from swarmd.kernel import graph; "
        "print(k.CACHE, graph.component_labels(3, np.array([0]), np.array([2]))[1])"
    )
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache") if writable else "/proc/no-such-dir"
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env,
        check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == [str(writable), "2"]
