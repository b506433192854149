"""The sweep's report: the 95 % t-interval, the grouping by axis value, and the PNG."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from swarmd.sweep.report import interval, summarise, write_report
from swarmd.sweep.study import load_study
from tests.sweep_studies import write_study


def test_the_interval_is_students_t_over_the_runs() -> None:
    mean, half = interval([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert half == pytest.approx(4.302652729911275 / math.sqrt(3))  # t(0.975, 2) * sd / sqrt(n)
    assert math.isnan(interval([5.0])[1])


def test_points_leave_out_failed_runs_and_nulls_and_filter_by_the_other_axis() -> None:
    rows = [
        {"a": 1, "b": "x", "m": 1.0, "error": None},
        {"a": 1, "b": "x", "m": 3.0, "error": None},
        {"a": 1, "b": "y", "m": 9.0, "error": None},
        {"a": 1, "b": "x", "m": 100.0, "error": "ValueError: no"},
        {"a": 2, "b": "x", "m": None, "error": None},
    ]
    pts = summarise(rows, "m", "a", [1, 2], {"b": "x"})
    assert [(p.x, p.mean, p.n) for p in pts] == [(1, 2.0, 2)]
    pooled = summarise(rows, "m", "a", [1, 2], {})
    assert [(p.x, p.mean, p.n) for p in pooled] == [(1, 13.0 / 3, 3)]


def test_the_report_is_a_png(tmp_path: Path) -> None:
    plan = load_study(write_study(tmp_path, axes={"fleet.count": [9, 16], "dt": [0.1, 0.2]}))
    rows = [
        {"fleet.count": c, "dt": d, "survivors": c - s, "transient_s": 1.0 + s, "error": None}
        for c in (9, 16) for d in (0.1, 0.2) for s in (0, 1)
    ]  # fmt: skip
    path = write_report(rows, plan, tmp_path / "report.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
