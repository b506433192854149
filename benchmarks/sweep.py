"""`swarmd sweep`'s engines measured on the same sweep: fig10-formation (200 s, 25 UAVs) over
--runs seeds (a study without axes), flown serially, on a ProcessPoolExecutor and on a Dask
LocalCluster of single-threaded workers (one per core), in runs per second and as a ratio to
serial; then --big runs of fig10 on the LocalCluster, with their wall time. Each time counts
the whole sweep as `swarmd sweep` flies it: starting the workers, warming them (the compiled
laws loaded from the disk cache) and every run; rows are checked equal across the engines
(wall time and worker aside). Issue 13's targets: the LocalCluster at >= 1.8x serial on 2
cores, and 1,000 runs in <= 5 minutes on this 2-core machine.

Result (`nice .venv/bin/python benchmarks/sweep.py`, the 2-core machine otherwise idle, 2026-12-16,
with the LocalCluster's workers started without Dask's profiler):

    # fig10-formation, 200 runs (seeds 10..209), 2 cores
    engine                         wall s   runs/s  x serial  failed
    serial                           16.1    12.42     1.00x       0
    ProcessPoolExecutor (2)           8.6    23.15     1.86x       0
    Dask LocalCluster (2x1)           9.8    20.36     1.64x       0
    # 1000 runs of fig10 on the Dask LocalCluster (2x1): 46.0 s (0.77 min, 21.76 runs/s, 0 failed)

1,000 runs take 46 s, well within the 5 minutes. The LocalCluster reaches 1.64x serial, short of
the 1.8x target (with Dask's profiler on, as before: 1.20x to 1.55x). A run of fig10 is about
0.08 s; the runs' own CPU is the same on every engine (16.2 s serial, 16.6 s on Dask, 17.3 s on
the pool, summed), but this process, holding the scheduler, the client and the nannies, spends
about 1.2 s of CPU on 200 tasks (6 ms a task: messages, transitions, gathering each result), on
the same two cores as the runs, and the cluster takes 0.5 s to start and warm. Gathering the
results in paced batches, uvloop, and no work-stealing with worker-saturation inf moved the wall
time by less than its run-to-run noise (about 0.5 s).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from swarmd import cache
from swarmd.sweep.engine import Dask, Engine, Processes, Serial, cores
from swarmd.sweep.grid import Run, expand
from swarmd.sweep.run import Row
from swarmd.sweep.study import load_study

FIG10 = Path(__file__).resolve().parents[1] / "missions" / "fig10-formation.json"
VARIABLE = ("wall_time_s", "worker")


def runs_of(seeds: int, folder: Path) -> list[Run]:
    """fig10 over `seeds` seeds, as a study file would give them."""
    study = {"name": "bench", "base": str(FIG10), "seeds": seeds, "metrics": ["survivors"]}
    path = folder / f"bench-{seeds}.json"
    path.write_text(json.dumps(study))
    return expand(load_study(path))


def timed(engine: Engine, runs: list[Run]) -> tuple[float, list[Row]]:
    """Wall time of the whole sweep and its rows in run order."""
    start = time.perf_counter()
    rows = list(engine.rows(runs))
    wall = time.perf_counter() - start
    return wall, sorted(rows, key=lambda r: int(r["run"]))


def fixed(rows: list[Row]) -> list[Row]:
    return [{k: v for k, v in r.items() if k not in VARIABLE} for r in rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200, help="runs of the engine comparison")
    parser.add_argument("--big", type=int, default=1000, help="runs of the LocalCluster sweep")
    parser.add_argument("--workers", type=int, default=cores(), help="worker processes")
    args = parser.parse_args()
    cache.enable()
    with tempfile.TemporaryDirectory() as tmp:
        runs = runs_of(args.runs, Path(tmp))
        big = runs_of(args.big, Path(tmp)) if args.big else []
    k = args.workers
    engines: list[tuple[str, Engine]] = [
        ("serial", Serial()),
        (f"ProcessPoolExecutor ({k})", Processes(k)),
        (f"Dask LocalCluster ({k}x1)", Dask(k)),
    ]
    print(f"# fig10-formation, {args.runs} runs (seeds 10..{9 + args.runs}), {cores()} cores")
    print(f"{'engine':<28} {'wall s':>8} {'runs/s':>8} {'x serial':>9} {'failed':>7}")
    first: list[Row] | None = None
    serial_rate = 0.0
    for name, engine in engines:
        wall, rows = timed(engine, runs)
        rate = len(rows) / wall
        serial_rate = serial_rate or rate
        failed = sum(r["error"] is not None for r in rows)
        print(f"{name:<28} {wall:>8.1f} {rate:>8.2f} {rate / serial_rate:>8.2f}x {failed:>7}")
        if first is None:
            first = rows
        elif fixed(rows) != fixed(first):
            print(f"  ! {name}: rows differ from serial's")
    if big:
        wall, rows = timed(Dask(k), big)
        failed = sum(r["error"] is not None for r in rows)
        print(
            f"# {len(rows)} runs of fig10 on the Dask LocalCluster ({k}x1): {wall:.1f} s "
            f"({wall / 60:.2f} min, {len(rows) / wall:.2f} runs/s, {failed} failed)"
        )


if __name__ == "__main__":
    main()
