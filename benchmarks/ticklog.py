"""The tick journal's cost per tick in the daemon's loop (swarmd/daemon/ticklog.py): version 2
(arrays as base64 of their bytes) against version 1's JSON lists, the baseline, written in the
same run for N UAVs with six communication links each, `--ticks` ticks per size.

Result (`nice .venv/bin/python benchmarks/ticklog.py`, 2-core machine, 2026-12-16, load ~4
from other jobs, so the absolute times are high; the ratio is the point):

        N  v1 ms/tick   v1 kB  v2 ms/tick   v2 kB
      254        2.19      62        0.24      46
     1000       13.06     248        0.89     180

"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from swarmd.core.fleet import FleetInfo
from swarmd.daemon.ticklog import TickWriter
from swarmd.mission import load_mission

MISSION = load_mission(Path(__file__).resolve().parents[1] / "missions" / "attack.json")


def version_1_line(pose: np.ndarray, info: FleetInfo, n: int) -> str:
    """A tick as version 1 wrote it: every array as a JSON list."""
    return json.dumps(
        {
            "kind": "tick", "t": 0.0, "unix": 0.0, "pose": pose.tolist(),
            "mode": info.cluster.tolist(), "cluster": info.cluster.tolist(),
            "active": [True] * n, "terminated": [False] * n, "nearest": info.nearest.tolist(),
            "edges": [info.edge_i.tolist(), info.edge_j.tolist(), info.edge_dist.tolist()],
            "n_clusters": 3, "pred_pose": [[0.0, 0.0, 0.0]] * 2, "pred_seen": [True, True],
            "target": [60.0, 60.0], "timing": [0.001, 0.0001, 0.0],
        },
        separators=(",", ":"),
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[254, 1000])
    parser.add_argument("--ticks", type=int, default=100)
    args = parser.parse_args()
    print(f"{'N':>5} {'v1 ms/tick':>11} {'v1 kB':>7} {'v2 ms/tick':>11} {'v2 kB':>7}")
    for n in args.sizes:
        rng = np.random.default_rng(n)
        e = 6 * n
        info = FleetInfo(
            rng.integers(0, 5, n), 3, rng.uniform(3, 5, n), rng.integers(0, n, e),
            rng.integers(0, n, e), rng.uniform(0, 8, e), np.zeros((n, 2, 2)), np.zeros((n, 2)),
        )  # fmt: skip
        pose = rng.uniform(-100, 100, (n, 3))
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "v1.jsonl"
            with path.open("w", buffering=1) as f:
                t0 = time.perf_counter()
                for _ in range(args.ticks):
                    f.write(version_1_line(pose, info, n) + "\n")
                v1 = (time.perf_counter() - t0) / args.ticks
            v1_kb = path.stat().st_size / args.ticks / 1e3
            path = Path(tmp) / "ticks.jsonl"
            with TickWriter(path, "bench", MISSION) as w:
                size0 = path.stat().st_size
                t0 = time.perf_counter()
                for k in range(args.ticks):
                    w.tick(
                        0.1 * k, 0.0, pose, info.cluster, np.ones(n, dtype=bool),
                        np.zeros(n, dtype=bool), info, np.zeros((2, 3)), np.ones(2, dtype=bool),
                        np.array([60.0, 60.0]), (0.001, 0.0001, 0.0),
                    )  # fmt: skip
                v2 = (time.perf_counter() - t0) / args.ticks
            v2_kb = (path.stat().st_size - size0) / args.ticks / 1e3
        print(f"{n:>5} {v1 * 1e3:>11.2f} {v1_kb:>7.0f} {v2 * 1e3:>11.2f} {v2_kb:>7.0f}")


if __name__ == "__main__":
    main()
