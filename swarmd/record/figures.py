"""Pictures of a recorded run: the paths in the spirit of Figs. 10-16 and the mission's time series.

Only matplotlib's object API (Figure + Agg canvas): no pyplot state, so it is thread-safe and needs
no display.

A live trajectory knows less than the model: a UAV is INACTIVE whenever it is out of the network,
so the figures tell apart what it records (`Trajectory.terminated`): not yet flying (before its
first tick in the network), out of the network (link, OFFBOARD or arming lost; it may come back)
and inactivated (terminated, for good); survivors are the UAVs not terminated. The predators'
modes are not observable over MAVLink (UNKNOWN_MODE): their paths are drawn as such, not as idle.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from scipy.spatial import cKDTree

from swarmd.core.coherence import in_spacing_band
from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.modes import FleetMode, PredatorMode
from swarmd.record.trajectory import UNKNOWN_MODE, Trajectory

MAX_SAMPLES = 2000  # per series: enough for a page-wide plot, fast for long runs
DPI = 120
HOLD_LINE = 0.9  # the spacing-holds level used by the transient metric

# One colour per drawn fleet mode, shared by both figures; INACTIVE is grey where it is drawn.
MODE_COLOURS: dict[FleetMode, str] = {
    FleetMode.FORAGING: "tab:blue",
    FleetMode.EVADING: "tab:orange",
    FleetMode.REUNITING: "tab:green",
    FleetMode.PURSUING: "tab:purple",
    FleetMode.INACTIVE: "0.6",
}
# Final-cluster colours (ColorBrewer Dark2), as black-edged dots that read apart from paths.
CLUSTER_COLOURS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d"]
PREDATOR_COLOUR = "darkred"
# A live UAV out of the network but not terminated: lighter than the inactivated grey.
OUT_COLOURS = {"out of the network": "0.78", "not yet flying": "0.9"}
PREDATOR_UNKNOWN = "predator (mode unknown: not observable over MAVLink)"


def fleet_status(traj: Trajectory) -> dict[str, BoolArray]:
    """(T, N) masks of the INACTIVE UAVs by what is known of them: 'inactivated' (terminated),
    'not yet flying' (never in the network so far) and 'out of the network' (the rest)."""
    inactive = traj.fleet_mode == FleetMode.INACTIVE
    down = traj.terminated() & inactive
    flown = np.maximum.accumulate(~inactive, axis=0) if inactive.size else ~inactive
    return {
        "inactivated": down,
        "not yet flying": inactive & ~down & ~flown,
        "out of the network": inactive & ~down & flown,
    }


def decimation(n_ticks: int, max_samples: int = MAX_SAMPLES) -> IntArray:
    """Tick indices at a uniform stride, about `max_samples` of them, first and last kept."""
    stride = max(1, math.ceil(n_ticks / max_samples))
    idx = np.arange(0, n_ticks, stride, dtype=np.int64)
    if n_ticks and idx[-1] != n_ticks - 1:
        idx = np.append(idx, n_ticks - 1)
    return idx


def spacing_compliance_series(pos: FloatArray, mode: IntArray, r: float, eps: float) -> FloatArray:
    """Per tick: fraction of active FORAGING UAVs whose nearest active neighbour is within
    [r - eps, r + eps] (eq. 15); NaN where none is foraging. pos (T, N, 2+), mode (T, N)."""
    out = np.full(mode.shape[0], np.nan)
    for k in range(mode.shape[0]):
        active = mode[k] != FleetMode.INACTIVE
        foraging = mode[k] == FleetMode.FORAGING
        if not foraging.any():
            continue
        if active.sum() < 2:  # a lone UAV has no neighbour: not compliant
            out[k] = 0.0
            continue
        d, _ = cKDTree(pos[k, active, :2]).query(pos[k, foraging, :2], k=2)
        out[k] = float(np.mean(in_spacing_band(d[:, 1], r, eps)))
    return out


def min_separation_series(pos: FloatArray, mode: IntArray) -> FloatArray:
    """Per tick: smallest distance between two active, non-evading UAVs; NaN if fewer than two."""
    out = np.full(mode.shape[0], np.nan)
    for k in range(mode.shape[0]):
        calm = (mode[k] != FleetMode.INACTIVE) & (mode[k] != FleetMode.EVADING)
        if calm.sum() >= 2:
            d, _ = cKDTree(pos[k, calm, :2]).query(pos[k, calm, :2], k=2)
            out[k] = float(d[:, 1].min())
    return out


def _runs(xy: FloatArray, label: IntArray) -> list[tuple[int, FloatArray]]:
    """Split one agent's path (T, 2) into polylines of constant label (the mode decided at each
    sample); each run ends on the next run's first sample, so the path stays joined."""
    cut = np.flatnonzero(np.diff(label)) + 1
    starts = np.concatenate(([0], cut))
    ends = np.concatenate((cut + 1, [label.shape[0]]))
    return [(int(label[a]), xy[a:b]) for a, b in zip(starts, ends, strict=True) if b - a >= 2]


def _new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def trajectories_figure(traj: Trajectory, r_ft: float, title: str) -> Figure:
    """The UAVs' paths coloured by mode, predators, target and its no-go circle (Figs. 10-16)."""
    fig = _new_figure((10.0, 8.0))
    draw_trajectories(fig.add_subplot(), traj, r_ft, title)
    return fig


def draw_trajectories(ax: Axes, traj: Trajectory, r_ft: float, title: str) -> None:
    """`trajectories_figure`'s drawing on any axes (e.g. one panel of a side-by-side figure)."""
    idx = decimation(traj.t.shape[0])
    paths: dict[int, list[FloatArray]] = {}
    for i in range(traj.fleet_pose.shape[1]):
        for m, line in _runs(traj.fleet_pose[idx, i, :2], traj.fleet_mode[idx, i]):
            paths.setdefault(m, []).append(line)
    for m, colour in MODE_COLOURS.items():
        if m != FleetMode.INACTIVE and m in paths:
            lc = LineCollection(paths[m], colors=colour, linewidths=1.0, label=m.name.lower())
            ax.add_collection(lc)

    start = traj.fleet_pose[0, :, :2]
    ax.scatter(
        start[:, 0],
        start[:, 1],
        s=18,
        facecolors="none",
        edgecolors="0.3",
        linewidths=0.8,
        label="start",
        zorder=3,
    )
    status = fleet_status(traj)
    down = status["inactivated"]
    caught = np.flatnonzero(down.any(axis=0))
    if caught.size:
        first = np.argmax(down[:, caught], axis=0)
        where = traj.fleet_pose[first, caught, :2]
        ax.scatter(
            where[:, 0],
            where[:, 1],
            marker="x",
            s=60,
            c="black",
            linewidths=1.8,
            label="inactivated (t [s])",
            zorder=5,
        )
        for k, (x, y) in zip(first, where, strict=True):
            ax.annotate(
                f"{traj.t[k]:.0f}",
                (x, y),
                xytext=(5, 5),
                textcoords="offset points",
                fontsize="small",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
                zorder=7,
            )
    alive = np.flatnonzero(traj.fleet_mode[-1] != FleetMode.INACTIVE)  # in the network at the end
    if alive.size:
        final = traj.fleet_pose[-1, alive, :2]
        colours = [CLUSTER_COLOURS[c % len(CLUSTER_COLOURS)] for c in traj.fleet_cluster[-1, alive]]
        ax.scatter(
            final[:, 0],
            final[:, 1],
            s=40,
            c=colours,
            edgecolors="black",
            linewidths=0.6,
            label="final (colour: cluster)",
            zorder=4,
        )
    for what, marker in (("out of the network", "s"), ("not yet flying", "D")):
        where = traj.fleet_pose[-1, np.flatnonzero(status[what][-1]), :2]
        if where.size:
            ax.scatter(
                where[:, 0],
                where[:, 1],
                marker=marker,
                s=30,
                facecolors=OUT_COLOURS[what],
                edgecolors="0.3",
                linewidths=0.6,
                label=f"{what} at the end",
                zorder=4,
            )

    _draw_predators(ax, traj, idx)
    target = traj.target_pose[idx, :2]
    if np.ptp(target, axis=0).max() > 0.0:  # a stationary target has no path worth a legend entry
        ax.plot(target[:, 0], target[:, 1], color="goldenrod", linewidth=1.5, label="target path")
    end = (float(traj.target_pose[-1, 0]), float(traj.target_pose[-1, 1]))
    ax.add_patch(
        Circle(
            end,
            r_ft,
            fill=False,
            linestyle="--",
            edgecolor="goldenrod",
            linewidth=1.2,
            label=f"no-go r_ft = {r_ft:g} m",
        )
    )
    ax.scatter(
        end[0],
        end[1],
        marker="*",
        s=260,
        c="gold",
        edgecolors="black",
        linewidths=0.8,
        label="target",
        zorder=6,
    )

    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(title)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)


def _draw_predators(ax: Axes, traj: Trajectory, idx: IntArray) -> None:
    """Dark-red paths, solid while hunting, dashed while idle or returning and dotted where the
    mode is unknown (live); triangles mark the start (hollow) and the end (filled)."""
    if traj.predator_pose.shape[1] == 0:
        return
    runs: dict[int, list[FloatArray]] = {1: [], 0: [], UNKNOWN_MODE: []}
    for p in range(traj.predator_pose.shape[1]):
        mode = traj.predator_mode[idx, p]
        kind = np.where(mode == UNKNOWN_MODE, UNKNOWN_MODE, mode == PredatorMode.HUNTING)
        for h, line in _runs(traj.predator_pose[idx, p, :2], kind.astype(np.int64)):
            runs[h].append(line)
    for lines, style, label in (
        (runs[1], "-", "predator hunting"),
        (runs[0], "--", "predator idle / returning"),
        (runs[UNKNOWN_MODE], ":", PREDATOR_UNKNOWN),
    ):
        if lines:
            ax.add_collection(
                LineCollection(
                    lines,
                    colors=PREDATOR_COLOUR,
                    linestyles=style,
                    linewidths=1.4,
                    label=label,
                    zorder=3,
                )
            )
    first = traj.predator_pose[0, :, :2]
    last = traj.predator_pose[-1, :, :2]
    ax.scatter(
        first[:, 0],
        first[:, 1],
        marker="^",
        s=60,
        facecolors="none",
        edgecolors=PREDATOR_COLOUR,
        linewidths=1.0,
        label="predator start",
        zorder=6,
    )
    ax.scatter(
        last[:, 0],
        last[:, 1],
        marker="^",
        s=90,
        c=PREDATOR_COLOUR,
        edgecolors="black",
        linewidths=0.6,
        label="predator final",
        zorder=6,
    )


def timeseries_figure(traj: Trajectory, r: float, eps: float, title: str) -> Figure:
    """Stacked panels over time: survivors and clusters, UAVs per mode, spacing compliance
    (eq. 15), minimum separation and, when recorded, the estimation errors (Section V-B)."""
    idx = decimation(traj.t.shape[0])
    t = traj.t[idx]
    mode = traj.fleet_mode[idx]
    pos = traj.fleet_pose[idx]
    errors = traj.estimation_error
    panels = 4 if errors is None or errors.shape[0] != traj.t.shape[0] else 5
    fig = _new_figure((10.0, 9.0 if panels == 4 else 11.0))
    axes = fig.subplots(panels, 1, sharex=True)
    fig.suptitle(title)

    ax = axes[0]
    status = {what: m[idx] for what, m in fleet_status(traj).items()}
    survivors = (~traj.terminated()[idx]).sum(axis=1)  # not terminated, in the network or not
    cl = traj.fleet_cluster[idx]
    clusters = np.array([np.unique(c[c >= 0]).size for c in cl])
    ax.step(t, survivors, where="post", color="black", label="survivors")
    ax.step(t, clusters, where="post", color="tab:red", label="clusters")
    ax.set_ylim(0, mode.shape[1] + 1)
    ax.set_ylabel("count")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)

    ax = axes[1]
    flying = [m for m in FleetMode if m != FleetMode.INACTIVE]
    counts = [(mode == m).sum(axis=1) for m in flying] + [status["inactivated"].sum(axis=1)]
    colours = [MODE_COLOURS[m] for m in FleetMode]
    labels = [m.name.lower() for m in FleetMode]
    for what, colour in OUT_COLOURS.items():  # live only: out of the network, not terminated
        if status[what].any():
            counts.append(status[what].sum(axis=1))
            colours.append(colour)
            labels.append(what)
    ax.stackplot(t, counts, colors=colours, labels=labels, linewidth=0)
    ax.set_ylim(0, mode.shape[1])
    ax.set_ylabel("UAVs per mode")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)

    ax = axes[2]
    ax.plot(
        t,
        spacing_compliance_series(pos, mode, r, eps),
        color="tab:blue",
        linewidth=1.0,
        label="compliance",
    )
    ax.axhline(HOLD_LINE, color="black", linestyle=":", linewidth=1.0, label=f"{HOLD_LINE:g}")
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("spacing\ncompliance")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)

    ax = axes[3]
    ax.axhspan(r - eps, r + eps, color="tab:green", alpha=0.15, label=f"r ± eps = {r:g} ± {eps:g}")
    ax.axhline(r / 2, color="tab:red", linestyle="--", linewidth=1.0, label=f"r/2 = {r / 2:g}")
    ax.plot(
        t, min_separation_series(pos, mode), color="black", linewidth=1.0, label="min separation"
    )
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("min separation [m]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    if panels == 5 and errors is not None:
        ax = axes[4]
        ax.plot(t, errors[idx, 0], color="tab:red", linewidth=1.0, label="predators (max)")
        ax.plot(t, errors[idx, 1], color="tab:green", linewidth=1.0, label="target (max)")
        ax.axhline(r / 2, color="black", linestyle=":", linewidth=1.0, label=f"r/2 = {r / 2:g}")
        ax.set_ylim(bottom=0.0)
        ax.set_ylabel("estimate\nerror [m]")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    axes[-1].set_xlabel("t [s]")
    for a in axes:
        a.grid(True, linewidth=0.4, alpha=0.5)
    if t.size > 1:
        axes[-1].set_xlim(float(t[0]), float(t[-1]))
    return fig


def write_figures(
    traj: Trajectory, r: float, eps: float, r_ft: float, title: str, out_dir: Path
) -> list[Path]:
    """Write trajectories.png and timeseries.png into out_dir; the bytes depend only on the data."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "trajectories.png", out_dir / "timeseries.png"]
    figures = [trajectories_figure(traj, r_ft, title), timeseries_figure(traj, r, eps, title)]
    for path, fig in zip(paths, figures, strict=True):
        fig.savefig(path, dpi=DPI, metadata={"Software": None})
    return paths
