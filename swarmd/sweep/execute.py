"""A sweep from a validated study to its outputs: the runs not yet in DIR flown by an engine,
each row stored as it finishes, then runs.parquet and the report. The parts are handed in."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from swarmd.errors import ConfigError
from swarmd.sweep.engine import Engine
from swarmd.sweep.grid import expand
from swarmd.sweep.progress import Progress
from swarmd.sweep.report import write_report
from swarmd.sweep.run import columns
from swarmd.sweep.store import RunStore, read_csv_table
from swarmd.sweep.study import Plan


@dataclass(frozen=True)
class Outcome:
    """What a sweep did: runs in the study, already in DIR, flown now, failed now; the files."""

    total: int
    skipped: int
    flown: int
    failed: int
    written: list[Path]


def sweep(plan: Plan, out: Path, engine: Engine, *, resume: bool, bar: bool) -> Outcome:
    """Fly the study's runs not yet in `out` and write runs.csv, runs.parquet, report.png."""
    runs = expand(plan)
    store = RunStore(out, plan.study.name, columns(list(plan.axes)), resume=resume)
    stray = store.done - {run.run_id for run in runs}
    if stray:
        raise ConfigError(
            f"--out: {str(out)!r} holds {len(stray)} runs that are not in study "
            f"{plan.study.name!r} (its axes or seeds changed?): choose another DIR"
        )
    todo = [run for run in runs if run.run_id not in store.done]
    flown = failed = 0
    with store, Progress(len(runs), len(runs) - len(todo), enabled=bar) as progress:
        for row in engine.rows(todo, progress.started):
            store.append(row)
            flown += 1
            failed += row["error"] is not None
            progress.finished(row["error"] is not None)
    written = [store.csv_path, store.write_parquet()]
    table = read_csv_table(store.csv_path).sort_by("run")
    written.append(write_report(table.to_pylist(), plan, out / "report.png"))
    return Outcome(len(runs), len(runs) - len(todo), flown, failed, written)
