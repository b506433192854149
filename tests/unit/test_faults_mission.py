"""Faults in the mission file: their shape, every rule's problem line, the schema."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmd.cli.main import main as swarmd_main
from swarmd.errors import MissionError
from swarmd.mission import (
    Duplication,
    Latency,
    LinkSilence,
    PacketLoss,
    ProcessDeath,
    mission_from_data,
    mission_json_schema,
    parse_mission,
)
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
    (
        silence(kind="link_flap"),
        "faults[0].kind: must be one of 'link_silence', 'packet_loss', 'latency', "
        "'duplication', 'process_death', got 'link_flap'",
    ),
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
    kinds = ["LinkSilence", "PacketLoss", "Latency", "Duplication", "ProcessDeath"]
    assert faults["items"]["oneOf"] == [{"$ref": f"#/$defs/{k}"} for k in kinds]
    assert faults["items"]["discriminator"]["propertyName"] == "kind"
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


def test_every_kind_reads_with_its_defaults_and_round_trips() -> None:
    m = mission_from_data(
        with_faults(
            [
                {"kind": "packet_loss", "to_vehicle": 0.2},
                {"kind": "latency", "vehicle": 2, "mean_ms": 100, "jitter_ms": 50, "end_s": 9},
                {"kind": "duplication", "probability": 0.05, "direction": "from_vehicle"},
                {"kind": "process_death", "vehicle": 1, "start_s": 3, "end_s": 8},
            ]
        )
    )
    assert m.faults == (
        PacketLoss(kind="packet_loss", vehicle=None, start_s=0, end_s=None, to_vehicle=0.2),
        Latency(kind="latency", vehicle=2, mean_ms=100.0, jitter_ms=50.0, end_s=9.0),
        Duplication(kind="duplication", probability=0.05, direction="from_vehicle"),
        ProcessDeath(kind="process_death", vehicle=1, start_s=3.0, end_s=8.0),
    )
    latency = m.faults[1]
    assert isinstance(latency, Latency)
    assert (latency.distribution, latency.direction, latency.start_s) == ("normal", "both", 0.0)
    assert parse_mission(m.model_dump_json()) == m


NEW_PROBLEMS = [
    ({"kind": "packet_loss", "to_vehicle": 1.5}, "faults[1].to_vehicle: must be <= 1.0, got 1.5"),
    (
        {"kind": "packet_loss", "vehicle": 25},
        "faults[1].vehicle: must be < fleet.count (25), got 25",
    ),
    (
        {"kind": "packet_loss", "start_s": 4, "end_s": 4},
        "faults[1].end_s: must be > start_s (4.0), got 4.0",
    ),
    ({"kind": "latency"}, "faults[1]: required key 'mean_ms' is missing"),
    ({"kind": "latency", "mean_ms": -1}, "faults[1].mean_ms: must be >= 0.0, got -1"),
    ({"kind": "latency", "mean_ms": 2e4}, "faults[1].mean_ms: must be <= 10000.0, got 20000.0"),
    (
        {"kind": "latency", "mean_ms": 10, "jitter_ms": 20, "distribution": "uniform"},
        "faults[1].jitter_ms: must be <= mean_ms (10.0) for a uniform delay, got 20.0",
    ),
    (
        {"kind": "duplication", "probability": 0.1, "direction": "up"},
        "faults[1].direction: must be one of 'both', 'to_vehicle', 'from_vehicle', got 'up'",
    ),
    ({"kind": "process_death", "start_s": 1}, "faults[1]: required key 'vehicle' is missing"),
    ({"kind": "process_death", "vehicle": None}, "faults[1].vehicle: must be an integer, got null"),
]


@pytest.mark.parametrize(("fault", "line"), NEW_PROBLEMS, ids=[line for _, line in NEW_PROBLEMS])
def test_each_new_kind_names_its_broken_rule(fault: dict[str, Any], line: str) -> None:
    assert problems(with_faults([silence(0, 1, 2), fault])) == [line]
