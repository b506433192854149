"""Study files refused before any run, one line per problem led by its JSON path; ranges."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarmd.cli.main import main
from swarmd.errors import StudyError
from swarmd.sweep import engine
from swarmd.sweep.study import Linspace, Steps, load_study
from tests.sweep_studies import FIG10, write_study


def problems(tmp_path: Path, **fields: object) -> list[str]:
    with pytest.raises(StudyError) as info:
        load_study(write_study(tmp_path, **fields))
    return info.value.problems


def test_a_good_study_loads_with_its_axes(tmp_path: Path) -> None:
    plan = load_study(write_study(tmp_path))
    assert plan.axes == {"fleet.count": [9, 16]}
    assert plan.base_seed == 10
    assert plan.mission({"fleet.count": 9}, 12).fleet.count == 9


def test_an_unknown_path_is_named_with_a_suggestion(tmp_path: Path) -> None:
    lines = problems(tmp_path, axes={"fleet.cuont": [9], "predators.agents.*.vmax": [2.0]})
    assert lines == [
        "axes.fleet.cuont: unknown field path: fleet has no field 'cuont' "
        "(did you mean 'fleet.count'?)",
        "axes.predators.agents.*.vmax: unknown field path: predators.agents.* has no field "
        "'vmax' (did you mean 'predators.agents.*.v_max'?)",
    ]


def test_a_path_to_an_object_or_through_a_value_is_refused(tmp_path: Path) -> None:
    lines = problems(tmp_path, axes={"fleet": [1], "dt.x": [1]})
    assert lines[0].startswith("axes.fleet: unknown field path: fleet is an object")
    assert lines[1].startswith("axes.dt.x: unknown field path: dt is a value")


def test_empty_axes_are_refused_lists_and_ranges(tmp_path: Path) -> None:
    axes = {"fleet.count": [], "spacing.r": {"start": 1, "stop": 2, "num": 0},
            "dt": {"start": 0.2, "stop": 0.1, "step": 0.05}}  # fmt: skip
    assert problems(tmp_path, axes=axes) == [
        f"axes.{path}: an empty axis: give at least one value" for path in axes
    ]


def test_each_value_the_mission_rejects_is_a_line(tmp_path: Path) -> None:
    lines = problems(tmp_path, axes={"fleet.count": [9, 0, "x"], "spacing.r": [-1.0]})
    assert lines == [
        "axes.fleet.count[1]: the mission rejects 0: fleet.count: must be >= 1, got 0",
        "axes.fleet.count[2]: the mission rejects 'x': fleet.count: must be an integer, got 'x'",
        "axes.spacing.r[0]: the mission rejects -1.0: spacing.r: must be > 0.0, got -1.0",
    ]


def test_bad_seeds_are_refused(tmp_path: Path) -> None:
    assert problems(tmp_path, seeds=0) == ["seeds: must be >= 1, got 0"]
    assert problems(tmp_path, seeds=1.5) == ["seeds: must be an integer, got 1.5"]


def test_metrics_simulate_does_not_write_are_refused(tmp_path: Path) -> None:
    assert problems(tmp_path, metrics=["survivors", "survivers", "engine"]) == [
        "metrics[1]: 'survivers' is not a metric swarmd simulate writes",
        "metrics[2]: 'engine' is not a number, it cannot be plotted",
    ]


def test_every_problem_at_once_and_the_base_mission_checked(tmp_path: Path) -> None:
    base = json.loads(FIG10.read_text()) | {"dt": -0.1}
    assert problems(tmp_path, base=base) == ["base: dt: must be >= 0.01, got -0.1"]
    lines = problems(tmp_path, axes={"fleet.cout": [1], "spacing.r": [0.0]}, metrics=["x"])
    assert len(lines) == 3
    assert [line.split(":")[0] for line in lines] == [
        "axes.fleet.cout", "metrics[0]", "axes.spacing.r[0]",
    ]  # fmt: skip


def test_a_bad_study_is_refused_by_the_cli_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_engine(*_args: object) -> None:
        raise AssertionError("an engine was made for a bad study")

    monkeypatch.setattr("swarmd.cli.sweep.make_engine", no_engine)
    study = write_study(tmp_path, axes={"fleet.count": []}, seeds=1)
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "axes.fleet.count: an empty axis: give at least one value"
    ]
    assert not out.exists()
    assert engine.ENGINES == ("dask", "processes", "serial")


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--workers", "0"], "--workers"),
        (["--engine", "threads"], "--engine"),
        (["--engine", "serial", "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler"),
        (["--scheduler", "localhost"], "--scheduler"),
    ],
)
def test_usage_errors_name_the_flag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], flag: str
) -> None:
    study = write_study(tmp_path)
    assert main(["sweep", str(study), "--out", str(tmp_path / "o"), *argv]) == 2
    assert flag in capsys.readouterr().err


def test_out_is_required_but_not_for_the_schema(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep", str(write_study(tmp_path))]) == 2
    assert capsys.readouterr().err.startswith("--out: required")
    assert main(["sweep", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["additionalProperties"] is False
    assert set(schema["properties"]) == {
        "name", "description", "base", "seeds", "axes", "metrics", "duration",
    }  # fmt: skip


def test_ranges_are_inclusive_and_whole_numbers_stay_integers() -> None:
    assert Linspace(start=1.5, stop=3.0, num=4).values() == [1.5, 2.0, 2.5, 3.0]
    assert Linspace(start=10, stop=50, num=5).values() == [10, 20, 30, 40, 50]
    assert all(isinstance(v, int) for v in Linspace(start=10, stop=50, num=5).values())
    assert Linspace(start=2, stop=9, num=1).values() == [2]
    assert Steps(start=0.1, stop=0.3, step=0.1).values() == pytest.approx([0.1, 0.2, 0.3])
    assert len(Steps(start=0.1, stop=0.3, step=0.1).values()) == 3  # stop within 1e-9
    assert Steps(start=5, stop=1, step=-2).values() == [5, 3, 1]
    assert Steps(start=0, stop=1, step=0).values() == []
