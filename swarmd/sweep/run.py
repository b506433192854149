"""One run of a sweep flown into one row: `simulate(mission, record=False)` (no trajectory is
kept: the metrics are the same numbers) and the row's columns. A run that raises is a row with
its error, so the sweep goes on."""

from __future__ import annotations

import json
import os
import socket
import time
from typing import Any

from swarmd import cache
from swarmd.mission import Mission
from swarmd.sim.runner import simulate
from swarmd.sweep.grid import Run
from swarmd.sweep.metrics import ROW_METRICS

Row = dict[str, Any]

HEAD = ("study", "run", "run_id")
TAIL = ("seed", *ROW_METRICS, "wall_time_s", "worker", "error")


def columns(axes: list[str]) -> list[str]:
    """A sweep's columns: study, run (its place in the run order), run_id, one per axis (named
    by its path), seed, every metric, the run's wall time, the worker, the error."""
    return [*HEAD, *axes, *TAIL]


def worker_id() -> str:
    """Who flew a run: host:pid."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _scalar(value: object) -> object:
    """A metric as a cell: scalars as they are, anything else JSON-encoded."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return json.dumps(value, sort_keys=True)


def row_of(run: Run, metrics: dict[str, Any] | None, wall: float, error: str | None) -> Row:
    """The row of a run: its metrics (None for each when it failed)."""
    got = metrics or {}
    return {
        "study": run.study,
        "run": run.index,
        "run_id": run.run_id,
        **run.values,
        "seed": run.seed,
        **{name: _scalar(got.get(name)) for name in ROW_METRICS},
        "wall_time_s": wall,
        "worker": worker_id(),
        "error": error,
    }


def fly(run: Run) -> Row:
    """Fly one run into its row; an exception becomes the row's error ("Type: message")."""
    start = time.perf_counter()
    try:
        result = simulate(run.mission, record=False)
    except Exception as exc:  # a failing run is a row; the sweep goes on
        return row_of(run, None, time.perf_counter() - start, f"{type(exc).__name__}: {exc}")
    return row_of(run, result.metrics, time.perf_counter() - start, None)


def warm(mission: Mission) -> str:
    """Set up a worker once: the compiled laws from the shared disk cache (compiled there if
    cold) and a two-tick run of `mission`, so that no task pays for loading them."""
    cache.enable()
    simulate(mission.model_copy(update={"duration": 2 * mission.dt}), record=False)
    return worker_id()
