"""The sweep's rows on disk: appended and flushed, resumed without repeats, a foreign DIR
refused, runs.parquet equal to the rows in run order; a run's row; metric names."""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from swarmd.cli.main import main
from swarmd.errors import ConfigError
from swarmd.sim.runner import simulate
from swarmd.sweep.grid import expand
from swarmd.sweep.metrics import METRIC_NAMES
from swarmd.sweep.run import columns, fly, row_of
from swarmd.sweep.store import RunStore
from swarmd.sweep.study import load_study
from tests.sweep_studies import write_study

COLUMNS = columns(["fleet.count", "guidance.evasion_side"])


def row(i: int, study: str = "small", **cells: object) -> dict[str, object]:
    base: dict[str, object] = dict.fromkeys(COLUMNS)
    base |= {"study": study, "run": i, "run_id": f"id{i}", "fleet.count": 9 + i,
             "guidance.evasion_side": "away", "seed": 10 + i, "survivors": 9,
             "min_separation": 0.1 + i / 3, "wall_time_s": 0.5, "worker": "w:1"}  # fmt: skip
    return base | cells


def test_rows_are_appended_and_on_disk_before_the_store_closes(tmp_path: Path) -> None:
    with RunStore(tmp_path, "small", COLUMNS, resume=False) as store:
        store.append(row(1))
        lines = (tmp_path / "runs.csv").read_text().splitlines()
        assert lines[0].split(",") == COLUMNS
        assert len(lines) == 2
        store.append(row(0, error="ValueError: no"))
    assert len((tmp_path / "runs.csv").read_text().splitlines()) == 3


def test_resume_skips_the_runs_already_there_and_a_cut_line_is_dropped(tmp_path: Path) -> None:
    with RunStore(tmp_path, "small", COLUMNS, resume=False) as store:
        store.append(row(0))
        store.append(row(1))
    with (tmp_path / "runs.csv").open("a") as f:
        f.write("small,2,id2,11")  # a kill mid-line
    resumed = RunStore(tmp_path, "small", COLUMNS, resume=True)
    assert resumed.done == {"id0", "id1"}
    with resumed as store:
        store.append(row(2))
    table = pq.read_table(resumed.write_parquet())
    assert table.column("run_id").to_pylist() == ["id0", "id1", "id2"]


def test_a_dir_with_rows_is_refused_without_resume_and_another_study_always(
    tmp_path: Path,
) -> None:
    with RunStore(tmp_path, "small", COLUMNS, resume=False) as store:
        store.append(row(0))
    with pytest.raises(ConfigError, match="pass --resume"):
        RunStore(tmp_path, "small", COLUMNS, resume=False)
    with pytest.raises(ConfigError, match=r"another study \(small\)"):
        RunStore(tmp_path, "other", COLUMNS, resume=True)
    with pytest.raises(ConfigError, match="other columns"):
        RunStore(tmp_path, "small", columns(["fleet.count"]), resume=True)


def test_parquet_holds_the_rows_in_run_order_with_their_values(tmp_path: Path) -> None:
    rows = [row(2), row(0, error="RuntimeError: boom", survivors=None), row(1)]
    with RunStore(tmp_path, "small", COLUMNS, resume=False) as store:
        for r in rows:
            store.append(r)
    table = pq.read_table(store.write_parquet())
    assert table.column_names == COLUMNS
    back = table.to_pylist()
    assert back == sorted(rows, key=lambda r: int(r["run"]))  # type: ignore[call-overload]
    assert back[1]["min_separation"] == 0.1 + 1 / 3  # bit for bit through the CSV
    assert str(table.schema.field("transient_s").type) == "double"  # null in every row


def test_a_run_is_simulate_of_its_mission_and_a_failure_is_a_row(tmp_path: Path) -> None:
    runs = expand(load_study(write_study(tmp_path, seeds=1)))
    got = fly(runs[0])
    want = simulate(runs[0].mission.model_copy(update={"seed": 10}), record=False).metrics
    assert list(want) == list(METRIC_NAMES)
    assert got["error"] is None
    for name in ("survivors", "min_separation", "time_to_target_s", "steps"):
        assert got[name] == want[name], name
    assert list(got) == columns(["fleet.count"])
    broken = runs[0].__class__(**{**runs[0].__dict__, "mission": None})
    failed = fly(broken)
    assert failed["error"].startswith("AttributeError: ")
    assert failed["survivors"] is None
    assert math.isfinite(failed["wall_time_s"])
    assert row_of(runs[0], None, 0.0, "x")["run_id"] == runs[0].run_id


def test_a_resumed_dir_of_a_changed_study_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    study = write_study(tmp_path, seeds=1, axes={"fleet.count": [9]})
    argv = ["sweep", str(study), "--out", str(out), "--engine", "serial", "--quiet"]
    assert main(argv) == 0
    assert main([*argv, "--resume"]) == 0
    assert "1 runs, 1 already done, 0 flown" in capsys.readouterr().out
    write_study(tmp_path, seeds=1, axes={"fleet.count": [16]})
    assert main([*argv, "--resume"]) == 2
    assert "holds 1 runs that are not in study 'small'" in capsys.readouterr().err
