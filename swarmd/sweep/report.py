"""DIR/report.png: each requested metric against each axis (mean and a 95 % Student-t interval
over the runs of each axis value: the seeds, and for 3 or more axes the other axes' points
pooled; a 2-axis study draws one line per value of the other axis), and a panel with the
histogram of transient_s over every run that has one. Runs with an error or a null metric are
left out of that metric's points; the statistics (`summarise`) are pure."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarmd.sweep.study import Plan

TRANSIENT = "transient_s"


@dataclass(frozen=True)
class Point:
    """A metric's mean over `n` runs and the half-width of its 95 % t-interval (nan if n < 2)."""

    x: Any
    mean: float
    half: float
    n: int


def interval(values: list[float]) -> tuple[float, float]:
    """Mean and half-width of the 95 % Student-t interval of the mean."""
    from scipy import stats  # noqa: PLC0415 (only for the report)

    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, math.nan
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    return mean, float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)


def _number(value: object) -> float | None:
    if value is None or isinstance(value, str):
        return None
    x = float(value)  # type: ignore[arg-type]
    return x if math.isfinite(x) else None


def summarise(
    rows: list[dict[str, Any]], metric: str, axis: str, xs: list[Any], where: dict[str, Any]
) -> list[Point]:
    """The metric at each value of `axis` over the good rows matching `where` (path -> value)."""
    out = []
    for x in xs:
        values = [
            v
            for r in rows
            if r.get("error") is None
            and r.get(axis) == x
            and all(r.get(k) == w for k, w in where.items())
            and (v := _number(r.get(metric))) is not None
        ]
        if values:
            mean, half = interval(values)
            out.append(Point(x, mean, half, len(values)))
    return out


def write_report(rows: list[dict[str, Any]], plan: Plan, path: Path) -> Path:
    """Draw the report of a sweep's rows to `path` (PNG)."""
    import matplotlib as mpl  # noqa: PLC0415 (only for the report)

    mpl.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    axes = list(plan.axes)
    metrics = plan.study.metrics
    n_rows, n_cols = max(len(metrics), 1), max(len(axes), 1)
    fig, grid = plt.subplots(
        n_rows + 1,
        n_cols,
        figsize=(4.2 * n_cols, 3.2 * (n_rows + 1)),
        squeeze=False,
        layout="constrained",  # room for the title above the top row (tight_layout has none)
    )
    for i, metric in enumerate(metrics):
        for j, axis in enumerate(axes):
            ax = grid[i][j]
            xs = plan.axes[axis]
            numeric = all(isinstance(x, int | float) and not isinstance(x, bool) for x in xs)
            others = [a for a in axes if a != axis]
            groups: list[dict[str, Any]] = (
                [{others[0]: v} for v in plan.axes[others[0]]] if len(axes) == 2 else [{}]
            )
            for where in groups:
                pts = summarise(rows, metric, axis, xs, where)
                pos = [p.x if numeric else xs.index(p.x) for p in pts]
                label = ", ".join(f"{k} = {v}" for k, v in where.items()) or None
                ax.errorbar(
                    pos, [p.mean for p in pts], yerr=[p.half for p in pts],
                    marker="o", capsize=3, label=label,
                )  # fmt: skip
            if not numeric:
                ax.set_xticks(range(len(xs)), [str(x) for x in xs])
            ax.set_xlabel(axis)
            ax.set_ylabel(metric)
            if len(groups) > 1:
                ax.legend(fontsize="small")
            ax.grid(alpha=0.3)
        if not axes:
            pts = summarise([{**r, "_": 0} for r in rows], metric, "_", [0], {})
            grid[i][0].errorbar([0], [p.mean for p in pts], yerr=[p.half for p in pts], marker="o")
            grid[i][0].set_ylabel(metric)
    transients = [v for r in rows if (v := _number(r.get(TRANSIENT))) is not None]
    hist = grid[n_rows][0]
    hist.hist(transients, bins=min(30, max(len(transients), 1)))
    hist.set_xlabel(f"{TRANSIENT} ({len(transients)} of {len(rows)} runs have one)")
    hist.set_ylabel("runs")
    for ax in grid[n_rows][1:]:
        ax.set_visible(False)
    if not metrics:
        for ax in grid[0]:
            ax.set_visible(False)
    fig.suptitle(f"{plan.study.name}\nmean and 95 % t-interval over seeds")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
