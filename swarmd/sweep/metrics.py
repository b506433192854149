"""The names of the metrics `swarmd simulate` writes to metrics.json, known without a run: the
keys of the runner's record (mission, seed, engine, wire, wall time) around those of a fresh metrics
and estimation accumulator, in metrics.json's order (tests/unit/test_sweep_run.py checks them
against a real run)."""

from __future__ import annotations

from swarmd.core.estimates import memory_ticks
from swarmd.record.estimation import EstimationAccumulator
from swarmd.record.metrics import MetricsAccumulator


def _names() -> tuple[str, ...]:
    acc = MetricsAccumulator(r=1.0, eps=0.1, r_ft=1.0, dt=0.1, fleet_size=1, n_predators=1)
    est = EstimationAccumulator(n_predators=1, dt=0.1, r=1.0, memory_ticks=memory_ticks(1.0, 0.1))
    return ("mission", "seed", "engine", "wire", *acc.result(), *est.result(), "wall_time_s")


METRIC_NAMES: tuple[str, ...] = _names()
"""Every key of metrics.json, in its order."""

NUMERIC_METRICS: tuple[str, ...] = tuple(
    n for n in METRIC_NAMES if n not in {"mission", "engine", "wire"}
)
"""The keys whose values are numbers (or null where undefined): the ones a report can plot."""

ROW_METRICS: tuple[str, ...] = tuple(
    n for n in METRIC_NAMES if n not in {"mission", "seed", "engine", "wire", "wall_time_s"}
)
"""The metrics a sweep's row holds: the mission, seed, engine and wire are the row's own columns
(study, seed) or the same for every run, and the row's wall time is the whole run's."""
