"""The topic tree under ``swarmd/<swarm-id>/``: what goes where, retained or not, at which QoS,
and the JSON Schema of each topic's payload (``swarmd topics schema``).

| topic | way | retained | payload |
| --- | --- | --- | --- |
| ``status`` | out | yes | "online" / "offline" (the broker's last will) |
| ``summary`` | out | yes | ``Summary``, about 2 Hz |
| ``vehicles/<index>`` | out | no | ``VehicleState`` |
| ``events`` | out | no | ``Event`` |
| ``mission`` | in | no | ``MissionUpload`` |
| ``mission/status`` | out | yes | ``MissionStatus`` |
| ``command`` | in | no | ``Command`` |
| ``command/status`` | out | no | ``CommandStatus`` |

Every message on ``mission`` and ``command`` gets a verdict (on ``mission/status``,
``command/status``). Inbound messages replayed from the broker's retained store never act: an
upload or a command acts only when it is sent; each is answered rejected once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel

from swarmd.mqtt.payloads import (
    Command,
    CommandStatus,
    Event,
    MissionStatus,
    MissionUpload,
    Outbound,
    Summary,
    SwarmStatus,
    VehicleState,
)

ROOT = "swarmd"
SWARM_LEVEL = "<swarm-id>"
INDEX_LEVEL = "<index>"
JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


@dataclass(frozen=True, slots=True)
class Topic:
    """One topic of the tree; ``suffix`` follows ``swarmd/<swarm-id>/``."""

    suffix: str
    payload: type[BaseModel]
    way: Literal["out", "in"]  # published by swarmd, or sent to it
    retained: bool
    qos: int  # 0 for the high-rate state, whose next sample replaces a lost one

    def pattern(self) -> str:
        """'swarmd/<swarm-id>/vehicles/<index>'."""
        return f"{ROOT}/{SWARM_LEVEL}/{self.suffix}"


STATUS = Topic("status", SwarmStatus, "out", retained=True, qos=1)
SUMMARY = Topic("summary", Summary, "out", retained=True, qos=0)
VEHICLE = Topic(f"vehicles/{INDEX_LEVEL}", VehicleState, "out", retained=False, qos=0)
EVENTS = Topic("events", Event, "out", retained=False, qos=1)
MISSION = Topic("mission", MissionUpload, "in", retained=False, qos=1)
MISSION_STATUS = Topic("mission/status", MissionStatus, "out", retained=True, qos=1)
COMMAND = Topic("command", Command, "in", retained=False, qos=1)
COMMAND_STATUS = Topic("command/status", CommandStatus, "out", retained=False, qos=1)

TOPICS = (STATUS, SUMMARY, VEHICLE, EVENTS, MISSION, MISSION_STATUS, COMMAND, COMMAND_STATUS)

_OUT_BY_TYPE: dict[type[BaseModel], Topic] = {t.payload: t for t in TOPICS if t.way == "out"}


def topic_name(prefix: str, suffix: str) -> str:
    """'swarmd/default' + 'summary' -> 'swarmd/default/summary'."""
    return f"{prefix}/{suffix}"


def route(payload: Outbound) -> tuple[str, Topic]:
    """The suffix an outbound payload goes to, and its topic."""
    topic = _OUT_BY_TYPE[type(payload)]
    if isinstance(payload, VehicleState):
        return f"vehicles/{payload.index}", topic
    return topic.suffix, topic


def payload_schema(topic: Topic) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of one topic's payload, with how it is published."""
    out = topic.way == "out"
    schema: dict[str, Any] = {"$schema": JSON_SCHEMA_DIALECT}
    schema.update(topic.payload.model_json_schema(mode="serialization" if out else "validation"))
    schema["x-mqtt"] = {
        "direction": "published by swarmd" if out else "sent to swarmd",
        "retained": topic.retained,
        "qos": topic.qos,
    }
    return schema


def topics_json_schema() -> dict[str, dict[str, Any]]:
    """Topic pattern -> JSON Schema of its payload, for every topic of the tree."""
    return {t.pattern(): payload_schema(t) for t in TOPICS}
