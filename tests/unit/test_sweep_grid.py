"""A study's grid: the run order, stable ids, seeds, values set at every '*' element."""

from __future__ import annotations

from pathlib import Path

from swarmd.sweep.grid import expand, run_id
from swarmd.sweep.study import load_study
from tests.sweep_studies import write_study


def test_runs_are_the_product_in_the_order_given_with_seeds_innermost(tmp_path: Path) -> None:
    axes = {"fleet.count": [9, 16], "guidance.evasion_side": ["away", "printed"]}
    runs = expand(load_study(write_study(tmp_path, axes=axes, seeds=3)))
    assert len(runs) == 12
    assert [r.index for r in runs] == list(range(12))
    order = [(r.values["fleet.count"], r.values["guidance.evasion_side"], r.seed) for r in runs]
    assert order[:7] == [
        (9, "away", 10), (9, "away", 11), (9, "away", 12),
        (9, "printed", 10), (9, "printed", 11), (9, "printed", 12),
        (16, "away", 10),
    ]  # fmt: skip
    for run in runs:
        assert run.mission.seed == run.seed
        assert run.mission.fleet.count == run.values["fleet.count"]
        assert run.mission.guidance.evasion_side == run.values["guidance.evasion_side"]
        assert run.mission.duration == 6.0
    assert len({r.run_id for r in runs}) == 12


def test_ids_are_stable_and_depend_on_values_and_seed_only(tmp_path: Path) -> None:
    first = expand(load_study(write_study(tmp_path, seeds=2)))
    again = expand(load_study(write_study(tmp_path, seeds=3, name="other")))
    assert [r.run_id for r in first] == [again[0].run_id, again[1].run_id, again[3].run_id,
                                          again[4].run_id]  # fmt: skip
    assert run_id({"fleet.count": 9}, 10) == first[0].run_id
    assert run_id({"fleet.count": 9}, 10) != run_id({"fleet.count": 9}, 11)
    assert run_id({"fleet.count": 9}, 10) != run_id({"fleet.count": 16}, 10)


def test_a_wildcard_sets_every_element_and_ranges_expand(tmp_path: Path) -> None:
    axes = {"predators.agents.*.v_max": {"start": 1.5, "stop": 3.0, "num": 4}}
    runs = expand(load_study(write_study(tmp_path, axes=axes, seeds=1)))
    assert [r.values["predators.agents.*.v_max"] for r in runs] == [1.5, 2.0, 2.5, 3.0]
    for run in runs:
        speeds = [a.v_max for a in run.mission.predators.agents]
        assert speeds == [run.values["predators.agents.*.v_max"]] * 2


def test_an_index_sets_one_element(tmp_path: Path) -> None:
    runs = expand(load_study(write_study(tmp_path, axes={"predators.agents.1.v_max": [3.0]})))
    assert [a.v_max for a in runs[0].mission.predators.agents] == [2.2, 3.0]


def test_a_study_without_axes_is_its_seeds(tmp_path: Path) -> None:
    runs = expand(load_study(write_study(tmp_path, axes={}, seeds=3)))
    assert [(r.values, r.seed) for r in runs] == [({}, 10), ({}, 11), ({}, 12)]
