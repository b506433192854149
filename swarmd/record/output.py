"""Writing a run's outputs: metrics.json, trajectory.npz (byte-for-byte reproducible), and the
one-screen summary. Figures live in ``figures``."""

from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from swarmd.core.modes import mode_names
from swarmd.record.trajectory import Trajectory

_EPOCH = (1980, 1, 1, 0, 0, 0)  # a fixed zip timestamp: same data, same bytes


def trajectory_arrays(traj: Trajectory) -> dict[str, np.ndarray]:
    """The arrays of trajectory.npz, with `mode_names` explaining each actor's mode codes."""
    names = mode_names()
    width = max(len(n) for group in names.values() for n in group)
    table = np.array(
        [
            [*group, *[""] * (max(map(len, names.values())) - len(group))]
            for group in names.values()
        ],
        dtype=f"<U{width}",
    )
    return {
        "t": traj.t,
        "fleet_pose": traj.fleet_pose,
        "fleet_mode": traj.fleet_mode,
        "fleet_cluster": traj.fleet_cluster,
        "predator_pose": traj.predator_pose,
        "predator_mode": traj.predator_mode,
        "target_pose": traj.target_pose,
        "target_mode": traj.target_mode,
        "mode_names": table,  # rows: fleet, predator, target; column = mode code
        "mode_actors": np.array(list(names), dtype="<U8"),
        **({} if traj.fleet_terminated is None else {"fleet_terminated": traj.fleet_terminated}),
    }


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """np.savez, but with a fixed timestamp per member so equal arrays give equal files."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, array in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue())


def write_metrics(path: Path, metrics: dict[str, Any]) -> None:
    """metrics.json, indented, NaN-free (undefined values are null)."""
    path.write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")


def _num(value: object, unit: str = "", digits: int = 2) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}f}{unit}"
    return f"{value}{unit}"


def summary(metrics: dict[str, Any], r: float, eps: float, r_ft: float) -> str:
    """A one-screen summary of a run's metrics."""
    m = metrics
    wall = float(m["wall_time_s"])
    speedup = m["sim_time_s"] / wall if wall > 0 else math.inf
    lines = [
        f"mission    {m['mission']} (seed {m['seed']}): {m['steps']} ticks, "
        f"{m['sim_time_s']:.1f} s simulated in {wall:.2f} s ({speedup:.0f}x real time)",
        f"fleet      {m['fleet_size']} UAVs: {m['survivors']} survivors, "
        f"{m['inactivated']} inactivated",
        f"spacing    compliance {_num(m['spacing_compliance'])} while foraging "
        f"(r = {r:g} m, eps = {eps:g} m); min separation {_num(m['min_separation'], ' m')}",
        f"network    up to {m['max_clusters']} clusters, {m['final_clusters']} at the end",
    ]
    shared = m["shared_prey_ticks"]
    if shared is None:
        shared = "n/a (not observable live)"
    if m["predator_min_target_distance"] is not None or m["predator_min_separation"] is not None:
        lines.append(
            f"predators  closest to the target {_num(m['predator_min_target_distance'], ' m')} "
            f"(no-go r_ft = {r_ft:g} m); closest to each other "
            f"{_num(m['predator_min_separation'], ' m')}; shared-prey ticks "
            f"{shared}"
        )
    lines.append(f"target     reached at {_num(m['time_to_target_s'], ' s', 1)}")
    lines.append(
        f"transient  spacing held {_num(m['transient_s'], ' s', 1)} after "
        + (
            "the start"
            if m["last_attack_end_s"] == 0
            else f"the last attack ({m['last_attack_end_s']:.1f} s)"
        )
    )
    return "\n".join(lines)
