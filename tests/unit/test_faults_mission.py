"""Link faults in the mission file: their shape, every rule's problem line, the schema."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmd.cli.main import main as swarmd_main
from swarmd.errors import MissionError
from swarmd.mission import LinkSilence, mission_from_data, mission_json_schema, parse_mission
from swarmd.sim.runner import simulate


def with_faults(faults: list[dict[str, Any]], count: int = 25) -> dict[str, Any]:
    return {
        "name": "faulty",
        "fleet": {"count": count, "layout": {"kind": "grid", "center": [0, 0], "spacing": 4}},
        "faults": faults,
    }


def silence(vehicle: Any = 3, start: Any = 5.0, end: Any = 10.0, **extra: Any) -> dict[str, Any]:
    return {"kind": "link_silence", "vehicle": vehicle, "start_s": start, "end_s": end, **extra}


def problems(data: object) -> list[str]:
    with pytest.raises(MissionError) as info:
        mission_from_data(data)
    return info.value.problems


def test_no_faults_by_default() -> None:
    data = with_faults([])
    del data["faults"]
    assert mission_from_data(data).faults == ()


def test_a_fault_reads_as_written_and_null_means_for_good() -> None:
    m = mission_from_data(with_faults([silence(3, 5, 10), silence(0, 0, None)]))
    assert m.faults == (
        LinkSilence(kind="link_silence", vehicle=3, start_s=5.0, end_s=10.0),
        LinkSilence(kind="link_silence", vehicle=0, start_s=0.0, end_s=None),
    )
    assert parse_mission(m.model_dump_json()) == m
    assert mission_from_data(m.model_dump()) == m


PROBLEMS = [
    (silence(vehicle=30), "faults[0].vehicle: must be < fleet.count (25), got 30"),
    (silence(vehicle=25), "faults[0].vehicle: must be < fleet.count (25), got 25"),
    (silence(vehicle=-1), "faults[0].vehicle: must be >= 0, got -1"),
    (silence(vehicle=1.5), "faults[0].vehicle: must be an integer, got 1.5"),
    (silence(start=-0.5), "faults[0].start_s: must be >= 0.0, got -0.5"),
    (silence(start=5, end=5), "faults[0].end_s: must be > start_s (5.0), got 5.0"),
    (silence(start=5, end=3), "faults[0].end_s: must be > start_s (5.0), got 3.0"),
    (silence(kind="link_flap"), "faults[0].kind: must be one of 'link_silence', got 'link_flap'"),
    (silence(drop=0.5), "faults[0].drop: unknown key"),
    (
        {"kind": "link_silence", "vehicle": 1, "start_s": 1},
        "faults[0]: required key 'end_s' is missing",
    ),
]


@pytest.mark.parametrize(("fault", "line"), PROBLEMS, ids=[line for _, line in PROBLEMS])
def test_each_broken_rule_gives_exactly_its_line(fault: dict[str, Any], line: str) -> None:
    assert problems(with_faults([silence(0, 1, 2), fault])) == [line.replace("[0]", "[1]")]


@given(count=st.integers(1, 40), vehicle=st.integers(0, 80))
def test_a_fault_names_a_vehicle_of_the_fleet(count: int, vehicle: int) -> None:
    data = with_faults([silence(vehicle)], count)
    if vehicle < count:
        assert mission_from_data(data).faults[0].vehicle == vehicle
    else:
        line = f"faults[0].vehicle: must be < fleet.count ({count}), got {vehicle}"
        assert problems(data) == [line]


finite = st.floats(0, 1e6, allow_nan=False)


@given(start=finite, end=finite)
def test_the_link_comes_back_after_it_falls_silent(start: float, end: float) -> None:
    data = with_faults([silence(0, start, end)])
    if end > start:
        assert mission_from_data(data).faults[0].end_s == end
    else:
        assert problems(data) == [f"faults[0].end_s: must be > start_s ({start!r}), got {end!r}"]


def test_every_broken_fault_is_reported_with_the_rest_of_the_file() -> None:
    data = with_faults([silence(vehicle=40), silence(start=2, end=1)], count=4)
    assert problems(data) == [
        "faults[1].end_s: must be > start_s (2.0), got 1.0",
    ]  # the fleet-wide rule waits until every fault is well formed
    data = with_faults([silence(vehicle=40), silence(vehicle=4)], count=4)
    assert problems(data) == [
        "faults[0].vehicle: must be < fleet.count (4), got 40",
        "faults[1].vehicle: must be < fleet.count (4), got 4",
    ]


def test_missions_stay_frozen_with_faults() -> None:
    m = mission_from_data(with_faults([silence()]))
    with pytest.raises(ValueError, match="frozen"):
        m.faults[0].start_s = 1.0  # type: ignore[misc]


def test_the_schema_describes_faults_and_their_clock(capsys: pytest.CaptureFixture[str]) -> None:
    assert swarmd_main(["mission", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == mission_json_schema()
    faults = schema["properties"]["faults"]
    assert faults["default"] == []
    assert faults["items"] == {"$ref": "#/$defs/LinkSilence"}
    assert "offline simulator ignores" in faults["description"]
    fault = schema["$defs"]["LinkSilence"]
    assert set(fault["required"]) == {"kind", "vehicle", "start_s", "end_s"}
    assert fault["additionalProperties"] is False
    for key in ("start_s", "end_s"):
        assert (
            "first vehicle of the fleet enters OFFBOARD" in fault["properties"][key]["description"]
        )
    assert "never comes back" in fault["properties"]["end_s"]["description"]
    assert "ignores" in fault["description"]


def test_the_offline_simulator_flies_a_faulty_mission_as_if_it_had_none() -> None:
    data = with_faults([silence(0, 0, None), silence(2, 1, 3)], count=4)
    data.update(duration=5.0, predators={"agents": [{"position": [10, 0]}]})
    clean = {**data, "faults": []}
    faulty_run = simulate(mission_from_data(data))
    clean_run = simulate(mission_from_data(clean))
    assert faulty_run.trajectory is not None
    assert clean_run.trajectory is not None
    for name in ("t", "fleet_pose", "fleet_mode", "predator_pose", "target_pose"):
        np.testing.assert_array_equal(
            getattr(faulty_run.trajectory, name), getattr(clean_run.trajectory, name)
        )
    drop = {"wall_time_s"}
    assert {k: v for k, v in faulty_run.metrics.items() if k not in drop} == {
        k: v for k, v in clean_run.metrics.items() if k not in drop
    }
