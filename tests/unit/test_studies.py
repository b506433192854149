"""The shipped studies (`studies/*.json`, issue 13): each names a base mission that loads, axes
whose every value gives a mission the model accepts, and metrics that `swarmd simulate` writes.

The dotted-path helper here is the test's own, small and independent of the sweep engine's
(`swarmd/sweep`): a key of the mission JSON at each step, "*" for every element of a list; the
last test checks the engine against it.
"""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmd.cli.main import main
from swarmd.mission import load_mission, mission_from_data
from swarmd.sweep.grid import expand
from swarmd.sweep.study import load_study

ROOT = Path(__file__).resolve().parents[2]
STUDIES = sorted((ROOT / "studies").glob("*.json"))
KEYS = {"name", "description", "base", "seeds", "axes", "metrics", "duration"}
MAX_RUNS = 400  # each shipped study runs in about two minutes on a 2-core machine


def put(data: Any, path: str, value: Any) -> None:
    """Set the field at dotted `path` of mission JSON `data` to `value`, in place; a missing
    key of an object is created, "*" sets it in every element of a list."""
    head, _, rest = path.partition(".")
    if head == "*":
        assert isinstance(data, list), f"{path}: '*' needs a list"
        assert data, f"{path}: '*' over an empty list sets nothing"
        for i, item in enumerate(data):
            if rest:
                put(item, rest, value)
            else:
                data[i] = value
        return
    assert isinstance(data, dict), f"{path}: needs an object, got {type(data).__name__}"
    if rest:
        put(data.setdefault(head, {}), rest, value)
    else:
        data[head] = value


def values_of(axis: Any) -> list[Any]:
    """An axis's values: a list, or a range {start, stop, num} (inclusive, like numpy.linspace)
    or {start, stop, step} (stop inclusive within 1e-9)."""
    if isinstance(axis, list):
        return axis
    assert isinstance(axis, dict), f"an axis is a list or a range, got {axis!r}"
    if "num" in axis:
        assert set(axis) == {"start", "stop", "num"}
        return [float(v) for v in np.linspace(axis["start"], axis["stop"], axis["num"])]
    assert set(axis) == {"start", "stop", "step"}
    count = math.floor((axis["stop"] - axis["start"]) / axis["step"] + 1e-9) + 1
    return [axis["start"] + i * axis["step"] for i in range(count)]


def base_data(study_path: Path, study: dict[str, Any]) -> dict[str, Any]:
    base = study["base"]
    if isinstance(base, dict):
        return copy.deepcopy(base)
    data: dict[str, Any] = json.loads((study_path.parent / base).read_text())
    return data


def points(study: dict[str, Any]) -> Iterator[tuple[str, Any]]:
    for path, axis in study["axes"].items():
        for value in values_of(axis):
            yield path, value


@pytest.fixture(scope="module")
def metric_names(tmp_path_factory: pytest.TempPathFactory) -> set[str]:
    """The keys of metrics.json from a short `swarmd simulate` of a mission with predators."""
    folder = tmp_path_factory.mktemp("metrics")
    data = json.loads((ROOT / "missions" / "attack.json").read_text())
    data["duration"] = 2.0
    mission = folder / "short.json"
    mission.write_text(json.dumps(data))
    out = folder / "out"
    assert main(["simulate", str(mission), "--out", str(out), "--no-figures", "--quiet"]) == 0
    return set(json.loads((out / "metrics.json").read_text()))


def test_studies_are_shipped() -> None:
    names = {p.stem for p in STUDIES}
    assert {"abandonment", "prey-priority", "estimation-noise", "evasion"} <= names
    assert any(n.startswith("transient") for n in names)


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_a_study_is_well_formed_and_small(path: Path) -> None:
    study = json.loads(path.read_text())
    assert set(study) <= KEYS, f"unknown keys {set(study) - KEYS}"
    assert {"name", "base", "seeds", "axes", "metrics"} <= set(study)
    assert re.fullmatch(r"[a-z0-9-]+", study["name"])
    assert study["name"] == path.stem
    assert study["description"], "a study says which question it answers"
    assert isinstance(study["seeds"], int)
    assert study["seeds"] >= 1
    sizes = [len(values_of(axis)) for axis in study["axes"].values()]
    assert sizes, "a study has axes"
    assert all(sizes), "every axis has values"
    assert math.prod(sizes) * study["seeds"] <= MAX_RUNS


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_every_axis_value_gives_a_mission_the_model_accepts(path: Path) -> None:
    study = json.loads(path.read_text())
    if isinstance(study["base"], str):
        load_mission(path.parent / study["base"])  # the relative path resolves and loads
    base = base_data(path, study)
    if study.get("duration") is not None:
        base["duration"] = study["duration"]
    mission_from_data(base)
    for field, value in points(study):
        data = copy.deepcopy(base)
        put(data, field, value)
        # An unknown field (the model forbids extra keys) or a refused value raises MissionError;
        # an accepted one is the mission's value at that path.
        dumped = mission_from_data(data).model_dump(mode="json")
        assert all(v == value for v in found(dumped, field)), f"{field} = {value!r} not applied"


def found(data: Any, path: str) -> list[Any]:
    """The values at dotted `path` of `data` ("*": of every element of a list)."""
    head, _, rest = path.partition(".")
    items = data if head == "*" else [data[head]]
    return [v for item in items for v in found(item, rest)] if rest else items


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_every_metric_is_one_simulate_writes(path: Path, metric_names: set[str]) -> None:
    study = json.loads(path.read_text())
    assert study["metrics"]
    assert set(study["metrics"]) <= metric_names, set(study["metrics"]) - metric_names


def test_the_path_helper() -> None:
    data: dict[str, Any] = {"a": {"b": 1}, "l": [{"v": 1}, {"v": 2}]}
    put(data, "a.b", 3)
    put(data, "l.*.v", 9)
    put(data, "new.x", None)
    assert data == {"a": {"b": 3}, "l": [{"v": 9}, {"v": 9}], "new": {"x": None}}
    assert values_of({"start": 1.5, "stop": 3.5, "num": 5}) == [1.5, 2.0, 2.5, 3.0, 3.5]
    assert values_of({"start": 0.0, "stop": 0.3, "step": 0.1}) == pytest.approx([0, 0.1, 0.2, 0.3])


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_the_sweep_engine_takes_every_study_as_this_test_reads_it(path: Path) -> None:
    """`swarmd sweep`'s own loader (swarmd.sweep) accepts the study, expands it to the runs
    this test counts, and each run's mission holds its values where this test's independent
    path helper finds them."""
    study = json.loads(path.read_text())
    runs = expand(load_study(path))
    sizes = [len(values_of(axis)) for axis in study["axes"].values()]
    assert len(runs) == math.prod(sizes) * study["seeds"]
    for run in runs[:: max(1, len(runs) // 25)]:
        dumped = run.mission.model_dump(mode="json")
        for field, value in run.values.items():
            assert all(v == value for v in found(dumped, field)), (run.run_id, field)
