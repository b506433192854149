"""`swarmd report` as an operator runs it after a crash, and where `swarmd run` puts a second
run in a folder that holds a first one: nothing recorded is ever replaced."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmd.cli.main import main
from swarmd.cli.outdir import Journals, run_dir
from swarmd.daemon.ticklog import read
from tests.integration.small import small_mission
from tests.unit.test_daemon_rebuild import flown

__all__ = ["flown"]  # the fixture: a small mission flown in memory, journalled and tlogged


def _mission(crashed: Path) -> Path:
    """The mission flown, as a file (the journal's first line holds it)."""
    path = crashed.parent / "m.json"
    first = (crashed / "ticks.jsonl").read_text().split("\n")[0]
    path.write_text(json.dumps(json.loads(first)["mission"]))
    return path


@pytest.fixture
def crashed(flown: dict[str, Any], tmp_path: Path) -> Path:
    """A run's folder as a killed swarmd leaves it: tlog and journal, no outputs."""
    out = tmp_path / "run"
    out.mkdir()
    for name in ("ticks.jsonl", "flight.tlog"):
        shutil.copy(flown["out"] / name, out / name)
    return out


def test_report_rebuilds_a_folder_and_then_never_replaces_what_it_wrote(
    crashed: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(crashed)]) == 0
    said = capsys.readouterr().out
    assert "rebuilt" in said
    assert "ended: duration" in said
    metrics = json.loads((crashed / "metrics.json").read_text())
    assert metrics["rebuilt"]["from"] == [str(crashed / "ticks.jsonl")]
    for name in ("trajectory.npz", "trajectories.png", "timeseries.png"):
        assert (crashed / name).stat().st_size > 0, name
    before = (crashed / "metrics.json").read_bytes()
    assert main(["report", str(crashed)]) == 2
    assert "never replaces outputs" in capsys.readouterr().err
    assert (crashed / "metrics.json").read_bytes() == before


def test_report_on_any_tlog_needs_the_mission_and_a_folder(
    crashed: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tlog = crashed / "flight.tlog"
    assert main(["report", str(tlog), "--mission", str(_mission(crashed))]) == 2
    assert "need --out DIR" in capsys.readouterr().err
    assert main(["report", str(tlog), "--out", str(tmp_path / "d")]) == 2
    assert "--mission FILE" in capsys.readouterr().err
    out = tmp_path / "d"
    argv = ["report", str(tlog), "--mission", str(_mission(crashed)), "--out", str(out)]
    assert main([*argv, "--no-figures"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["rebuilt"]["from"] == [str(tlog)]
    assert metrics["spacing_compliance"] is None
    with np.load(out / "trajectory.npz") as npz:
        assert npz["fleet_pose"].shape[1:] == (4, 3)
        assert (npz["fleet_mode"] == -1).all()  # no ground station: no swm_mode in the tlog


def test_report_says_what_is_missing(
    crashed: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    assert "no such folder or tlog" in capsys.readouterr().err
    (crashed / "ticks.jsonl").unlink()
    assert main(["report", str(crashed)]) == 2
    assert "has no ticks.jsonl" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(empty)]) == 2
    assert "nothing to rebuild" in capsys.readouterr().err


def test_a_second_run_in_a_folder_gets_a_folder_of_its_own(tmp_path: Path) -> None:
    base = tmp_path / "out"
    base.mkdir()
    (base / "queue.json").write_text("{}")  # the served queue is no run's file
    assert run_dir(base) == base
    (base / "flight.tlog").write_bytes(b"first")
    second = run_dir(base)
    assert second == base / "run-2"
    assert second.is_dir()
    assert run_dir(base) == base / "run-3"  # run-2 exists: taken
    assert (base / "flight.tlog").read_bytes() == b"first"


def test_a_served_missions_folder_is_its_own_even_for_ids_like_dot_dot(tmp_path: Path) -> None:
    """An upload id may be '..' (letters, digits and '_.:@-'): its outputs stay in the run's
    folder, in one of their own, and a repeated id gets <id>-2."""
    mission = small_mission("m", 1.0)
    journals = Journals(tmp_path / "run", per_mission=True)
    (tmp_path / "run").mkdir()
    for mission_id, folder in (("..", "..-2"), ("a", "a"), ("a", "a-2")):
        writer = journals(mission_id, mission)
        assert writer is not None
        assert writer.path == tmp_path / "run" / folder / "ticks.jsonl"
        assert journals.end("duration") == tmp_path / "run" / folder
    assert read(tmp_path / "run" / "a" / "ticks.jsonl").ended == "duration"


def test_state_is_for_a_serving_swarmd_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mission = Path(__file__).resolve().parents[2] / "missions" / "fig12-close.json"
    argv = ["run", "--mission", str(mission), "--state", str(tmp_path / "q.json")]
    assert main(argv) == 2
    assert "--state: keeps the served queue; only with --serve" in capsys.readouterr().err
    assert not (tmp_path / "q.json").exists()
