"""``swarmd simulate`` in-process: outputs, reproducibility, and bad flags."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from swarmd.cli.main import main
from swarmd.core.modes import mode_names

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def short_mission(tmp_path: Path, duration: float = 8.0) -> Path:
    data = json.loads((MISSIONS / "attack.json").read_text())
    data["duration"] = duration
    path = tmp_path / "short.json"
    path.write_text(json.dumps(data))
    return path


def test_simulate_writes_every_output_and_a_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["simulate", str(short_mission(tmp_path)), "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "mission    attack (seed 14): 80 ticks" in text
    assert "survivors" in text
    metrics = json.loads((out / "metrics.json").read_text())
    for key in (
        "steps", "sim_time_s", "wall_time_s", "fleet_size", "survivors", "inactivated",
        "spacing_compliance", "min_separation", "predator_min_target_distance",
        "predator_min_separation", "shared_prey_ticks", "max_clusters", "final_clusters",
        "time_to_target_s", "transient_s", "mission", "seed",
    ):  # fmt: skip
        assert key in metrics, key
    assert metrics["steps"] == 80
    assert metrics["fleet_size"] == 25
    with np.load(out / "trajectory.npz") as npz:
        assert npz["t"].shape == (80,)
        assert npz["fleet_pose"].shape == (80, 25, 3)
        assert npz["fleet_mode"].shape == (80, 25)
        assert npz["fleet_cluster"].shape == (80, 25)
        assert npz["predator_pose"].shape == (80, 2, 3)
        assert npz["predator_mode"].shape == (80, 2)
        assert npz["target_pose"].shape == (80, 3)
        assert npz["target_mode"].shape == (80,)
        names = dict(zip(npz["mode_actors"].tolist(), npz["mode_names"].tolist(), strict=True))
        assert names["fleet"][: len(mode_names()["fleet"])] == mode_names()["fleet"]
    for png in ("trajectories.png", "timeseries.png"):
        assert (out / png).read_bytes().startswith(b"\x89PNG")


def test_same_mission_and_seed_give_identical_files(tmp_path: Path) -> None:
    mission = short_mission(tmp_path)
    for run in ("a", "b"):
        assert main(["simulate", str(mission), "--out", str(tmp_path / run), "--quiet"]) == 0
    for name in ("trajectory.npz", "trajectories.png", "timeseries.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    a = json.loads((tmp_path / "a" / "metrics.json").read_text())
    b = json.loads((tmp_path / "b" / "metrics.json").read_text())
    a.pop("wall_time_s")
    b.pop("wall_time_s")
    assert a == b


def test_seed_flag_overrides_the_mission_seed(tmp_path: Path) -> None:
    mission = short_mission(tmp_path)
    argv = ["simulate", str(mission), "--no-figures", "--quiet", "--seed", "3", "--out"]
    assert main([*argv, str(tmp_path / "s3")]) == 0
    assert json.loads((tmp_path / "s3" / "metrics.json").read_text())["seed"] == 3
    assert not (tmp_path / "s3" / "trajectories.png").exists()


def test_wire_flag_flies_through_mavlinks_wire_and_says_so(tmp_path: Path) -> None:
    mission = short_mission(tmp_path, 3.0)
    argv = ["simulate", str(mission), "--no-figures", "--quiet", "--out"]
    assert main([*argv, str(tmp_path / "model")]) == 0
    assert main([*argv, str(tmp_path / "wire"), "--wire"]) == 0
    model, wire = (
        json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("model", "wire")
    )
    assert (model["wire"], wire["wire"]) == (False, True)
    with (
        np.load(tmp_path / "model" / "trajectory.npz") as a,
        np.load(tmp_path / "wire" / "trajectory.npz") as b,
    ):
        dev = np.abs(a["fleet_pose"][:, :, :2] - b["fleet_pose"][:, :, :2]).max()
    assert 0.0 < dev < 0.02  # the same flight, but for what the wire rounds


@pytest.mark.parametrize("seed", ["-1", "x", "1.5"])
def test_bad_seed_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], seed: str
) -> None:
    argv = ["simulate", str(short_mission(tmp_path)), "--out", str(tmp_path), "--seed", seed]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--seed" in err
    assert "non-negative integer" in err


def test_bad_mission_reports_problems_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"name": "bad", "fleet": {"count": -3, "layout": {"kind": "hex"}}}))
    out = tmp_path / "out"
    assert main(["simulate", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "fleet.count: must be >= 1, got -3" in err
    assert not out.exists()


def test_unwritable_output_directory_is_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    argv = ["simulate", str(short_mission(tmp_path)), "--out", str(blocker / "sub")]
    assert main(argv) == 2
    assert "--out: cannot create directory" in capsys.readouterr().err


def test_uncompiled_flies_the_same_laws_as_plain_python(tmp_path: Path) -> None:
    """--uncompiled (the debugging switch: every law as the Python it is written in) flies the
    same mission to the same trajectory as the compiled laws, to rounding."""
    mission = short_mission(tmp_path, duration=4.0)
    runs = {}
    for flag in ([], ["--uncompiled"]):
        out = tmp_path / ("plain" if flag else "compiled")
        assert (
            main(["simulate", str(mission), "--out", str(out), "--quiet", "--no-figures", *flag])
            == 0
        )
        runs[bool(flag)] = (
            json.loads((out / "metrics.json").read_text()),
            np.load(out / "trajectory.npz"),
        )
    (fast, fast_traj), (slow, slow_traj) = runs[False], runs[True]
    assert fast["engine"] == "compiled"
    assert slow["engine"] == "uncompiled"
    for key in ("survivors", "max_clusters", "final_clusters", "foraging_uav_ticks", "steps"):
        assert slow[key] == fast[key], key
    assert slow["min_separation"] == pytest.approx(fast["min_separation"], rel=1e-9)
    np.testing.assert_allclose(slow_traj["fleet_pose"], fast_traj["fleet_pose"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(slow_traj["fleet_mode"], fast_traj["fleet_mode"])
