"""The run's figures: built from small hand-made trajectories, written as deterministic PNGs, and
the series they plot checked against brute force."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from swarmd.core.geometry import FloatArray, IntArray
from swarmd.core.modes import FleetMode, PredatorMode, TargetMode
from swarmd.daemon.flightlog import Recorder
from swarmd.record.figures import (
    MAX_SAMPLES,
    PREDATOR_UNKNOWN,
    decimation,
    fleet_status,
    min_separation_series,
    spacing_compliance_series,
    timeseries_figure,
    trajectories_figure,
    write_figures,
)
from swarmd.record.output import trajectory_arrays
from swarmd.record.trajectory import UNKNOWN_MODE, Trajectory

T = 50
R, EPS, R_FT = 4.0, 0.5, 12.0
DOWN_AT = 30  # UAV 2 is caught at this tick


def make_trajectory(n_pred: int = 1) -> Trajectory:
    """N = 3 UAVs flying north-east 4 m apart; UAV 1 evades from tick 10 to 20, UAV 2 is caught at
    tick 30 and freezes; the predator hunts from tick 15 to 35; the target sits at (60, 60)."""
    t = np.arange(T, dtype=np.float64) * np.float64(0.1)
    pose = np.zeros((T, 3, 3))
    for i in range(3):
        pose[:, i, 0] = 4.0 * i + 0.5 * np.arange(T)
        pose[:, i, 1] = 0.5 * np.arange(T)
        pose[:, i, 2] = np.pi / 4
    pose[DOWN_AT:, 2] = pose[DOWN_AT, 2]
    mode = np.full((T, 3), FleetMode.FORAGING, dtype=np.int64)
    mode[10:20, 1] = FleetMode.EVADING
    mode[DOWN_AT:, 2] = FleetMode.INACTIVE
    cluster = np.zeros((T, 3), dtype=np.int64)
    cluster[DOWN_AT:, 2] = -1
    pred_pose = np.zeros((T, n_pred, 3))
    pred_pose[:, :, 0] = 20.0 - 0.2 * np.arange(T)[:, None]
    pred_pose[:, :, 1] = 30.0
    pred_mode = np.full((T, n_pred), PredatorMode.IDLE, dtype=np.int64)
    pred_mode[15:35] = PredatorMode.HUNTING
    target = np.tile([60.0, 60.0, 0.0], (T, 1))
    target_mode = np.full(T, TargetMode.IDLE, dtype=np.int64)
    return Trajectory(t, pose, mode, cluster, pred_pose, pred_mode, target, target_mode)


def line_collections(ax: Axes) -> dict[str, LineCollection]:
    return {str(c.get_label()): c for c in ax.collections if isinstance(c, LineCollection)}


def legend_texts(ax: Axes) -> list[str]:
    legend = ax.get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]


def test_trajectories_figure_has_one_line_collection_per_mode_used() -> None:
    fig = trajectories_figure(make_trajectory(), R_FT, "demo")
    (ax,) = fig.axes
    lines = line_collections(ax)
    assert set(lines) == {"foraging", "evading", "predator hunting", "predator idle / returning"}
    texts = legend_texts(ax)
    assert {"foraging", "evading", "inactivated (t [s])", "target"} <= set(texts)
    assert "reuniting" not in texts
    assert "pursuing" not in texts
    assert "target path" not in texts  # the target never moved
    assert ax.get_xlabel() == "x east [m]"
    assert ax.get_ylabel() == "y north [m]"
    assert ax.get_aspect() == 1.0
    assert ax.get_title() == "demo"


def test_mode_paths_join_and_stop_at_inactivation() -> None:
    traj = make_trajectory()
    (ax,) = trajectories_figure(traj, R_FT, "demo").axes
    lines = line_collections(ax)
    # UAV 1: foraging 0..10, evading 10..20, foraging 20..49; each run ends on the next's start.
    evading = lines["evading"].get_segments()
    assert len(evading) == 1
    np.testing.assert_allclose(evading[0], traj.fleet_pose[10:21, 1, :2])
    # UAV 2 is drawn up to the tick it was caught, not beyond.
    foraging = lines["foraging"].get_segments()
    uav2 = [s for s in foraging if np.allclose(s[0], traj.fleet_pose[0, 2, :2])]
    assert len(uav2) == 1
    np.testing.assert_allclose(uav2[0], traj.fleet_pose[: DOWN_AT + 1, 2, :2])
    # Predator: dashed while idle, solid while hunting.
    solid = [(0.0, None)]
    hunting: object = lines["predator hunting"].get_linestyle()
    calm: object = lines["predator idle / returning"].get_linestyle()
    assert hunting == solid
    assert calm != solid


def test_inactivation_mark_and_no_go_circle() -> None:
    traj = make_trajectory()
    (ax,) = trajectories_figure(traj, R_FT, "demo").axes
    (mark,) = [c for c in ax.collections if c.get_label() == "inactivated (t [s])"]
    offsets = np.asarray(mark.get_offsets(), dtype=np.float64)
    np.testing.assert_allclose(offsets, traj.fleet_pose[DOWN_AT, 2:3, :2])
    (circle,) = [p for p in ax.patches if isinstance(p, Circle)]
    assert circle.get_radius() == R_FT
    assert circle.center == (60.0, 60.0)
    assert circle.get_linestyle() == "--"
    assert circle.get_fill() is False


def test_trajectories_figure_without_predators() -> None:
    (ax,) = trajectories_figure(make_trajectory(n_pred=0), R_FT, "no predators").axes
    assert not [t for t in legend_texts(ax) if t.startswith("predator")]
    assert set(line_collections(ax)) == {"foraging", "evading"}


def test_timeseries_figure_has_four_panels_on_one_time_axis() -> None:
    fig = timeseries_figure(make_trajectory(), R, EPS, "demo")
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == [
        "count",
        "UAVs per mode",
        "spacing\ncompliance",
        "min separation [m]",
    ]
    assert axes[-1].get_xlabel() == "t [s]"
    assert all(a.get_shared_x_axes().joined(axes[0], a) for a in axes)
    lo, hi = axes[-1].get_xlim()
    assert lo == 0.0
    assert hi == pytest.approx(4.9)
    assert legend_texts(axes[1]) == [m.name.lower() for m in FleetMode]


def test_timeseries_figure_without_predators() -> None:
    assert isinstance(timeseries_figure(make_trajectory(n_pred=0), R, EPS, "x"), Figure)


def test_write_figures_writes_identical_pngs_for_identical_data(tmp_path: Path) -> None:
    first = write_figures(make_trajectory(), R, EPS, R_FT, "demo", tmp_path / "a")
    second = write_figures(make_trajectory(), R, EPS, R_FT, "demo", tmp_path / "b")
    assert [p.name for p in first] == ["trajectories.png", "timeseries.png"]
    for a, b in zip(first, second, strict=True):
        data = a.read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n")
        assert len(data) > 1000
        assert data == b.read_bytes()


def brute_compliance(pos: FloatArray, mode: IntArray, r: float, eps: float) -> FloatArray:
    out = np.full(mode.shape[0], np.nan)
    for k in range(mode.shape[0]):
        active = mode[k] != FleetMode.INACTIVE
        foraging = np.flatnonzero(mode[k] == FleetMode.FORAGING)
        if foraging.size == 0:
            continue
        d = np.linalg.norm(pos[k, :, None, :2] - pos[k, None, :, :2], axis=-1)
        d[:, ~active] = np.inf
        np.fill_diagonal(d, np.inf)
        nearest = d[foraging].min(axis=1)
        out[k] = np.mean((nearest >= r - eps) & (nearest <= r + eps))
    return out


def brute_min_separation(pos: FloatArray, mode: IntArray) -> FloatArray:
    out = np.full(mode.shape[0], np.nan)
    for k in range(mode.shape[0]):
        calm = np.flatnonzero((mode[k] != FleetMode.INACTIVE) & (mode[k] != FleetMode.EVADING))
        if calm.size >= 2:
            p = pos[k, calm, :2]
            d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
            out[k] = d[np.triu_indices(calm.size, 1)].min()
    return out


def test_compliance_on_a_hand_made_configuration() -> None:
    # Four UAVs on a line at x = 0, 4, 8, 14: nearest distances 4, 4, 4, 6.
    pos = np.array([[[0.0, 0.0], [4.0, 0.0], [8.0, 0.0], [14.0, 0.0]]] * 4)
    mode = np.array(
        [
            [0, 0, 0, 0],  # all foraging: 3 of 4 in the band
            [0, 1, 0, 4],  # UAV 3 inactive: the evader still counts as a neighbour
            [1, 2, 3, 1],  # nobody forages: undefined
            [0, 4, 4, 4],  # a lone survivor has no neighbour
        ],
        dtype=np.int64,
    )
    got = spacing_compliance_series(pos, mode, R, EPS)
    np.testing.assert_array_equal(got, [0.75, 1.0, np.nan, 0.0])
    np.testing.assert_array_equal(got, brute_compliance(pos, mode, R, EPS))
    np.testing.assert_array_equal(min_separation_series(pos, mode), [4.0, 8.0, 4.0, np.nan])


@pytest.mark.parametrize("seed", range(5))
def test_series_agree_with_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, 15.0, size=(20, 7, 3))
    mode = rng.integers(0, len(FleetMode), size=(20, 7)).astype(np.int64)
    np.testing.assert_allclose(
        spacing_compliance_series(pos, mode, R, EPS), brute_compliance(pos, mode, R, EPS)
    )
    np.testing.assert_allclose(min_separation_series(pos, mode), brute_min_separation(pos, mode))


@pytest.mark.parametrize("n_ticks", [1, 2, 50, MAX_SAMPLES, MAX_SAMPLES + 1, 3 * MAX_SAMPLES + 7])
def test_decimation_keeps_both_ends_and_bounds_the_samples(n_ticks: int) -> None:
    idx = decimation(n_ticks)
    assert idx[0] == 0
    assert idx[-1] == n_ticks - 1
    assert np.all(np.diff(idx) > 0)
    assert idx.size <= MAX_SAMPLES + 1


def live_trajectory() -> Trajectory:
    """As swarmd records a live flight (swarmd.daemon.flightlog.Recorder): four UAVs, 0 in the
    network from the start, 1 not until tick 20 (a slow bring-up), 2 out of the network from
    tick 25 to 30 (a link lost and back), 3 terminated at tick 35; the predator's mode unknown."""
    rec = Recorder(4, 1)
    for k in range(T):
        pose = np.zeros((4, 3))
        pose[:, 0] = 4.0 * np.arange(4) + 0.5 * k
        pose[:, 1] = 0.5 * k
        mode = np.full(4, FleetMode.FORAGING, dtype=np.int64)
        terminated = np.zeros(4, dtype=bool)
        if k < 20:
            mode[1] = FleetMode.INACTIVE
        if 25 <= k < 30:
            mode[2] = FleetMode.INACTIVE
        if k >= DOWN_AT + 5:
            mode[3] = FleetMode.INACTIVE
            terminated[3] = True
        cluster = np.where(mode == FleetMode.INACTIVE, -1, 0)
        pred = np.array([[20.0 - 0.2 * k, 30.0, 0.0]])
        rec.put(0.1 * k, pose, mode, cluster, pred, np.array([60.0, 60.0, 0.0]), terminated)
    return rec.trajectory()


def test_a_live_trajectory_records_who_is_terminated() -> None:
    traj = live_trajectory()
    assert traj.fleet_terminated is not None
    assert traj.fleet_terminated[:, 3].sum() == T - DOWN_AT - 5
    assert not traj.fleet_terminated[:, :3].any()
    assert (traj.predator_mode == UNKNOWN_MODE).all()
    np.testing.assert_array_equal(trajectory_arrays(traj)["fleet_terminated"], traj.terminated())
    assert "fleet_terminated" not in trajectory_arrays(make_trajectory())  # offline: the mode


def test_live_figures_draw_what_is_known_and_say_what_is_not() -> None:
    traj = live_trajectory()
    (ax,) = trajectories_figure(traj, R_FT, "live").axes
    # Only the terminated UAV is marked inactivated: not the one still on the ground at t = 0,
    # nor the one whose link came back.
    (mark,) = [c for c in ax.collections if c.get_label() == "inactivated (t [s])"]
    np.testing.assert_allclose(mark.get_offsets(), traj.fleet_pose[DOWN_AT + 5, 3:4, :2])
    texts = legend_texts(ax)
    assert PREDATOR_UNKNOWN in texts
    assert "predator idle / returning" not in texts
    assert "predator hunting" not in texts
    assert line_collections(ax)[PREDATOR_UNKNOWN].get_linestyle() != [(0.0, None)]

    fig = timeseries_figure(traj, R, EPS, "live")
    survivors = fig.axes[0].get_lines()[0].get_ydata()
    assert list(survivors) == [4] * (DOWN_AT + 5) + [3] * (T - DOWN_AT - 5)
    assert legend_texts(fig.axes[1]) == [
        *(m.name.lower() for m in FleetMode),
        "out of the network",
        "not yet flying",
    ]
    status = fleet_status(traj)
    assert status["not yet flying"][:, 1].sum() == 20
    assert status["out of the network"][:, 2].sum() == 5
    assert status["inactivated"][:, 3].sum() == T - DOWN_AT - 5
    assert sum(m.sum() for m in status.values()) == (traj.fleet_mode == FleetMode.INACTIVE).sum()


def test_offline_inactive_means_inactivated() -> None:
    traj = make_trajectory()
    status = fleet_status(traj)
    np.testing.assert_array_equal(status["inactivated"], traj.fleet_mode == FleetMode.INACTIVE)
    assert not status["not yet flying"].any()
    assert not status["out of the network"].any()
