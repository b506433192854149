"""The paper's scenarios flown with the tuned defaults and with the paper's laws as printed, side
by side: every claim's metric, and the paths in one image per scenario.

For each mission of missions/ that stands for a figure, the rows are
- tuned: the mission file as it is (the schema's tuned defaults);
- paper: the paper profile (swarmd/mission/profiles.py), the fields it governs removed from the
  file, so every law the paper prints is flown as printed;
- paper, R = r + eps: the same, with the one neighbourhood of eq. (16) as small as the spacing
  goal of eq. (15) asks (the paper gives no communication range R);
- tuned + <field>: the tuned mission with that one field at the paper's value, a row per field
  the profile governs that changes this mission; the row is the cost of that reading alone, and
  so the case for the tuned default it replaces.
The paper's Section VII gives no numbers for these scenarios (only Table 3's run times, see
benchmarks/offline.py): its claim for each figure is printed above the figure's rows, in its
words. Figures: <out>/<mission>.png, the tuned run's paths beside the paper run's.
Run: `nice .venv/bin/python benchmarks/reproduce.py [--out DIR]` (default benchmarks/out/).
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from swarmd.mission import Mission, mission_from_data
from swarmd.mission.profiles import COMM_RANGE, PAPER, under_profile
from swarmd.record.figures import DPI, draw_trajectories
from swarmd.sim.runner import SimResult, simulate

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS: dict[str, tuple[str, str]] = {
    "fig10-formation": (
        "Fig. 10",
        "the fleet in formation moves toward the target; 'the obstacle avoidance capabilities "
        "of the algorithm and how the foraging motion toward the target is harmonious'",
    ),
    "fig11-spread": (
        "Fig. 11",
        "started closer than r = 4, 'the fleet starts by adjusting their distances and "
        "repositioning themselves as required'",
    ),
    "fig12-close": (
        "Fig. 12",
        "started farther apart than r = 3, eps = 0.5, 'the individual UAVs correct their "
        "positions as required'; 'not instantaneous'",
    ),
    "fig13-two-clusters": (
        "Fig. 13",
        "two clusters 'start by correcting the positions of the different UAVs to satisfy the "
        "distance requirements and then move harmoniously in the foraging phase'",
    ),
    "attack": (
        "Figs. 14-16",
        "'the network divided into several groups, some with only one UAV'; some UAVs "
        "inactivated, some evading, others foraging, one group pursuing; the predators 'avoided "
        "the target by going around it'",
    ),
}
COLUMNS: tuple[tuple[str, str, str], ...] = (
    # (metrics.json key, header, format)
    ("survivors", "surv", "d"),
    ("time_to_target_s", "to tgt s", ".1f"),
    ("spacing_compliance", "spacing", ".2f"),
    ("min_separation", "min sep", ".2f"),
    ("predator_min_target_distance", "pred-tgt", ".2f"),
    ("max_clusters", "clus", "d"),
    ("final_clusters", "end", "d"),
    ("prey_steals", "steals", "d"),
    ("transient_s", "trans s", ".1f"),
)
WIDTH = 40  # of the variant column


def _set(data: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    *parents, name = path
    where = data
    for key in parents:
        where = where.setdefault(key, {})
    where[name] = value


def variants(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Name -> mission data, in the order of the module docstring; a one-field row that flies
    the same mission as the tuned one is left out."""
    tuned = mission_from_data(data)
    paper = under_profile(data, "paper")
    small = copy.deepcopy(paper)
    spacing = tuned.spacing
    _set(small, ("spacing", "comm_range"), spacing.r + spacing.eps)
    out = {"tuned": data, "paper": paper, "paper, R = r + eps": small}
    for reading in PAPER:
        value = reading.value
        if value == COMM_RANGE:
            value = spacing.resolved_comm_range
        one = copy.deepcopy(data)
        _set(one, reading.path, value)
        if mission_from_data(one) != tuned:
            out[f"tuned + {'.'.join(reading.path)} = {_text(value)}"] = one
    return out


def _text(value: object) -> str:
    return "null" if value is None else str(value)


def _cell(metrics: dict[str, Any], key: str, fmt: str, mission: Mission) -> str:
    value = metrics.get(key)
    if value is None:
        return "-"
    if key == "survivors":
        return f"{value}/{mission.fleet.count}"
    return format(value, fmt)


def _header() -> str:
    return f"{'variant':{WIDTH}}" + "".join(f" {h:>8}" for _, h, _ in COLUMNS)


def _line(name: str, metrics: dict[str, Any], mission: Mission) -> str:
    cells = "".join(f" {_cell(metrics, k, f, mission):>8}" for k, _, f in COLUMNS)
    return f"{name[:WIDTH]:{WIDTH}}{cells}"


def figure(runs: dict[str, SimResult], missions: dict[str, Mission], name: str, out: Path) -> Path:
    """The tuned run's paths beside the paper run's, one image."""
    fig = Figure(figsize=(20.0, 8.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    for ax, variant in zip(axes, ("tuned", "paper"), strict=True):
        m, metrics = missions[variant], runs[variant].metrics
        title = (
            f"{name}, {variant}: {metrics['survivors']}/{m.fleet.count} survive, spacing "
            f"{_cell(metrics, 'spacing_compliance', '.2f', m)}, min sep "
            f"{_cell(metrics, 'min_separation', '.2f', m)} m"
        )
        traj = runs[variant].trajectory
        assert traj is not None, "the two runs drawn are recorded"
        draw_trajectories(ax, traj, m.target.r_ft, title)
    path = out / f"{name}.png"
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out", help="figures")
    parser.add_argument("--no-figures", action="store_true", help="the table only")
    args = parser.parse_args()
    if not args.no_figures:
        args.out.mkdir(parents=True, exist_ok=True)
    print(f"# the paper's scenarios, tuned beside paper-literal (columns: {_legend()})")
    written: list[Path] = []
    for name, (figure_name, claim) in SCENARIOS.items():
        with (ROOT / "missions" / f"{name}.json").open() as fh:
            data = json.load(fh)
        print(f"\n## {name} ({figure_name}); the paper: {claim}")
        print(_header())
        runs: dict[str, SimResult] = {}
        missions: dict[str, Mission] = {}
        for variant, vdata in variants(data).items():
            mission = mission_from_data(vdata)
            record = not args.no_figures and variant in ("tuned", "paper")
            runs[variant] = result = simulate(mission, record=record)
            missions[variant] = mission
            print(_line(variant, result.metrics, mission))
        if not args.no_figures:
            written.append(figure(runs, missions, name, args.out))
    for path in written:
        print(f"wrote {path}")


def _legend() -> str:
    return (
        "survivors; time to target; spacing compliance while foraging; minimum separation, m; "
        "predators' closest approach to the target, m; clusters max and at the end; prey "
        "steals; transient after the last attack, s"
    )


if __name__ == "__main__":
    main()
