"""The MQTT payloads and their published JSON Schemas: each schema is valid draft 2020-12, takes
its own examples and every payload the models write, and refuses what the models refuse."""

from __future__ import annotations

import json
from typing import Any, get_args

import pytest
from hypothesis import given
from hypothesis import strategies as st
from jsonschema import Draft202012Validator
from pydantic import BaseModel, ValidationError

from swarmd.core.modes import FleetMode
from swarmd.mqtt.payloads import (
    Command,
    Event,
    FleetModeName,
    MissionStatus,
    MissionUpload,
    Summary,
    SwarmStatus,
    VehicleState,
    is_mission_id,
)
from swarmd.mqtt.topics import (
    COMMAND,
    EVENTS,
    MISSION,
    MISSION_STATUS,
    STATUS,
    SUMMARY,
    TOPICS,
    VEHICLE,
    Topic,
    payload_schema,
    route,
    topics_json_schema,
)

SCHEMAS = topics_json_schema()


def validator(topic: Topic) -> Draft202012Validator:
    return Draft202012Validator(SCHEMAS[topic.pattern()])


def test_the_tree() -> None:
    assert list(SCHEMAS) == [
        "swarmd/<swarm-id>/status",
        "swarmd/<swarm-id>/summary",
        "swarmd/<swarm-id>/vehicles/<index>",
        "swarmd/<swarm-id>/events",
        "swarmd/<swarm-id>/mission",
        "swarmd/<swarm-id>/mission/status",
        "swarmd/<swarm-id>/command",
        "swarmd/<swarm-id>/command/status",
    ]
    retained = {t.suffix for t in TOPICS if t.retained}
    assert retained == {"status", "summary", "mission/status"}
    assert {t.suffix for t in TOPICS if t.way == "in"} == {"mission", "command"}


@pytest.mark.parametrize("topic", TOPICS, ids=lambda t: t.suffix)
def test_schemas_are_valid_and_take_their_examples(topic: Topic) -> None:
    schema = SCHEMAS[topic.pattern()]
    Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["x-mqtt"]["retained"] is topic.retained
    examples = schema["examples"]
    assert examples
    for example in examples:
        validator(topic).validate(example)
        parsed = topic.payload.model_validate_json(json.dumps(example))
        # What the model writes back is the example (defaults filled in) and fits the schema.
        written = json.loads(parsed.model_dump_json())
        validator(topic).validate(written)


@pytest.mark.parametrize("topic", [t for t in TOPICS if t is not STATUS], ids=lambda t: t.suffix)
def test_unknown_keys_are_refused_by_schema_and_model(topic: Topic) -> None:
    example = {**SCHEMAS[topic.pattern()]["examples"][0], "colour": "red"}
    assert not validator(topic).is_valid(example)
    with pytest.raises(ValidationError, match="colour"):
        topic.payload.model_validate(example)


def test_every_field_is_described() -> None:
    for topic in TOPICS:
        model = topic.payload
        assert model.__doc__
        for name, info in model.model_fields.items():
            if model is not SwarmStatus:
                assert info.description, (model.__name__, name)


def test_payloads_are_frozen() -> None:
    command = Command(command="hold")
    with pytest.raises(ValidationError):
        command.command = "abort"  # type: ignore[misc]


def test_mode_names_are_the_cores() -> None:
    assert list(get_args(FleetModeName)) == [m.name.lower() for m in FleetMode]


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_numbers_are_finite(value: float) -> None:
    with pytest.raises(ValidationError):
        Event(kind="mode_change", t=value)
    with pytest.raises(ValidationError):
        Summary(t=0, mission_id=None, mission_state="idle", modes={}, clusters=0, survivors=0,
                fleet=0, centroid=(value, 0.0))  # fmt: skip


@pytest.mark.parametrize(
    ("topic", "bad"),
    [
        (SUMMARY, {"modes": {"dancing": 1}}),
        (SUMMARY, {"clusters": -1}),
        (SUMMARY, {"centroid": [1.0]}),
        (SUMMARY, {"mission_state": "queued"}),
        (VEHICLE, {"sysid": 0}),
        (VEHICLE, {"sysid": 256}),
        (VEHICLE, {"cluster": -2}),
        (VEHICLE, {"mode": "FORAGING"}),
        (EVENTS, {"kind": "explosion"}),
        (EVENTS, {"vehicle": -1}),
        (MISSION, {"id": ""}),
        (MISSION, {"id": "has space"}),
        (MISSION, {"id": "x" * 129}),
        (MISSION, {"mission": {"name": "no fleet"}}),
        (MISSION_STATUS, {"state": "accepted"}),
        (COMMAND, {"command": "land"}),
    ],
)
def test_schema_and_model_refuse_the_same(topic: Topic, bad: dict[str, Any]) -> None:
    example = {**SCHEMAS[topic.pattern()]["examples"][0], **bad}
    assert not validator(topic).is_valid(example)
    with pytest.raises(ValidationError):
        topic.payload.model_validate_json(json.dumps(example))


def test_status_is_a_json_string() -> None:
    assert SwarmStatus("online").model_dump_json() == '"online"'
    assert validator(STATUS).is_valid("offline")
    assert not validator(STATUS).is_valid("asleep")
    assert not validator(STATUS).is_valid({"status": "online"})


def test_upload_schema_holds_the_mission_schema() -> None:
    schema = SCHEMAS[MISSION.pattern()]
    assert schema["required"] == ["id", "mission"]
    assert schema["properties"]["mission"]["$ref"] == "#/$defs/Mission"
    assert "Fleet" in schema["$defs"]


@pytest.mark.parametrize("good", ["a", "fig10-formation-1a2b3c4d", "x" * 128, "a_b.c:d@e"])
def test_mission_ids(good: str) -> None:
    assert is_mission_id(good)


@pytest.mark.parametrize("bad", ["", "a b", "x" * 129, "é", 5, None, "a/b"])
def test_bad_mission_ids(bad: object) -> None:
    assert not is_mission_id(bad)


def _vehicle(index: int) -> VehicleState:
    return VehicleState(t=1.0, index=index, sysid=index % 254 + 1, network=index // 254, x=0.0,
                        y=0.0, heading=0.0, alt=10.0, mode="foraging", cluster=0,
                        in_network=True)  # fmt: skip


def test_routes() -> None:
    summary = Summary.model_validate(SCHEMAS[SUMMARY.pattern()]["examples"][0])
    assert route(summary) == ("summary", SUMMARY)
    assert route(_vehicle(7)) == ("vehicles/7", VEHICLE)
    assert route(Event(kind="cluster_merge", t=3.0)) == ("events", EVENTS)
    assert route(MissionStatus(id="a", state="queued")) == ("mission/status", MISSION_STATUS)
    assert route(SwarmStatus("online")) == ("status", STATUS)


finite = st.floats(allow_nan=False, allow_infinity=False, width=32)
counts = st.integers(min_value=0, max_value=10_000)


@given(
    st.builds(
        Summary,
        t=finite,
        mission_id=st.none() | st.text(max_size=20),
        modes=st.dictionaries(st.sampled_from(get_args(FleetModeName)), counts),
        clusters=counts,
        survivors=counts,
        fleet=counts,
        centroid=st.none() | st.tuples(finite, finite),
    )
    | st.builds(
        VehicleState,
        t=finite,
        index=counts,
        sysid=st.integers(1, 255),
        network=counts,
        x=finite,
        y=finite,
        heading=finite,
        alt=finite,
        cluster=st.integers(-1, 100),
    )
    | st.builds(Event, t=finite, vehicle=st.none() | counts, detail=st.text(max_size=40))
    | st.builds(MissionStatus, errors=st.lists(st.text(max_size=40), max_size=3).map(tuple))
)
def test_whatever_swarmd_publishes_fits_its_schema(payload: BaseModel) -> None:
    _, topic = route(payload)  # type: ignore[arg-type]
    written = json.loads(payload.model_dump_json())
    validator(topic).validate(written)
    assert type(payload).model_validate(written) == payload


def test_upload_example_is_a_mission() -> None:
    example = SCHEMAS[MISSION.pattern()]["examples"][0]
    upload = MissionUpload.model_validate(example)
    assert upload.mission.fleet.count == 1


def test_payload_schema_marks_direction() -> None:
    assert payload_schema(MISSION)["x-mqtt"] == {
        "direction": "sent to swarmd", "retained": False, "qos": 1,
    }  # fmt: skip
    assert payload_schema(SUMMARY)["x-mqtt"]["direction"] == "published by swarmd"
