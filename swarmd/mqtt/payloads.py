"""The JSON payloads of the MQTT topics, one frozen pydantic model each (unknown keys are errors).
World frame as in mission files: x east, y north, metres; headings in degrees counter-clockwise
from east; ``t`` in mission seconds since the mission started."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    RootModel,
    StringConstraints,
    TypeAdapter,
    ValidationError,
)

from swarmd.mission import Mission

FleetModeName = Literal["foraging", "evading", "reuniting", "pursuing", "inactive"]
"""A UAV's mode (Fig. 2), the lower-case names of ``swarmd.core.modes.FleetMode``."""

MissionPhase = Literal["idle", "starting", "flying", "held", "landing", "done", "aborted"]
"""Where the flown mission is: waiting for one or for ``start``; discovery and bring-up;
guidance flying; held by ``hold``; holding then landing at the end; ended; ended by ``abort``."""

MissionState = Literal["queued", "flying", "done", "rejected", "duplicate", "aborted"]
"""An uploaded mission's verdict, then its fate."""

EventKind = Literal[
    "mode_change",
    "inactivated",
    "left_network",
    "rejoined_network",
    "address_changed",
    "taken_over",
    "handed_back",
    "cluster_split",
    "cluster_merge",
    "mission_state",
]

CommandName = Literal["start", "hold", "resume", "abort", "takeover", "release"]
VEHICLE_COMMANDS = ("takeover", "release")
"""The commands for one vehicle, named by ``sysid`` (and ``network``, 0 by default)."""

MissionId = Annotated[
    str, StringConstraints(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:@-]+$")
]
"""An upload's id: 1-128 ASCII letters, digits and ``_.:@-``."""

MISSION_ID_RULE = "a string of 1-128 ASCII letters, digits and '_.:@-'"
_mission_id: TypeAdapter[str] = TypeAdapter(MissionId)


def is_mission_id(value: object) -> bool:
    """Whether ``value`` may be an upload's id."""
    try:
        _mission_id.validate_python(value, strict=True)
    except ValidationError:
        return False
    return True


Count = Annotated[int, Field(ge=0)]


class _Payload(BaseModel):
    """Base of every payload: immutable, unknown keys rejected, finite numbers only."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class SwarmStatus(RootModel[Literal["online", "offline"]]):
    """The JSON string "online" while swarmd is connected; "offline" once it closed, or (the
    broker's last will) once its connection was lost."""

    model_config = ConfigDict(frozen=True, json_schema_extra={"examples": ["online", "offline"]})


class Summary(_Payload):
    """The whole swarm at a glance, about twice a second."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "t": 42.5,
                    "mission_id": "attack-3f2a9c1e",
                    "mission_state": "flying",
                    "modes": {"foraging": 20, "evading": 3, "inactive": 2},
                    "clusters": 2,
                    "survivors": 23,
                    "fleet": 25,
                    "centroid": [120.4, -35.0],
                    "in_network": 23,
                    "min_separation": 3.1,
                    "spacing_compliance": 0.93,
                },
                {
                    "t": 0.0,
                    "mission_id": None,
                    "mission_state": "idle",
                    "modes": {},
                    "clusters": 0,
                    "survivors": 0,
                    "fleet": 0,
                    "centroid": None,
                },
            ]
        }
    )

    t: float = Field(description="Mission time, s.")
    mission_id: str | None = Field(description="Id of the mission flown (null: none yet).")
    mission_state: MissionPhase = Field(description="Where that mission is.")
    modes: dict[FleetModeName, Count] = Field(description="How many UAVs are in each mode.")
    clusters: Count = Field(description="Sub-networks (DBSCAN clusters) of the active fleet.")
    survivors: Count = Field(description="UAVs not inactivated by a predator.")
    fleet: Count = Field(description="UAVs flown.")
    centroid: tuple[float, float] | None = Field(
        description="[x, y] centroid of the survivors, m (null: no survivors)."
    )
    in_network: Count | None = Field(
        default=None,
        description="UAVs flown by the guidance now: heard, fresh, in OFFBOARD (null: not said).",
    )
    min_separation: float | None = Field(
        default=None,
        description="Smallest distance between two active, non-evading UAVs so far, m "
        "(metrics.json's min_separation; null: no pair yet).",
    )
    spacing_compliance: float | None = Field(
        default=None,
        ge=0.0,
        le=1.0,
        description="Share of the foraging UAV-ticks so far whose nearest neighbour was at the "
        "lattice spacing (metrics.json's spacing_compliance; null: none yet).",
    )


class VehicleState(_Payload):
    """One fleet UAV, on ``vehicles/<index>``."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "t": 42.5,
                    "index": 4,
                    "sysid": 5,
                    "network": 0,
                    "x": 101.2,
                    "y": -20.7,
                    "heading": 87.5,
                    "alt": 10.0,
                    "mode": "evading",
                    "cluster": 1,
                    "in_network": True,
                }
            ]
        }
    )

    t: float = Field(description="Mission time of this state, s.")
    index: Count = Field(description="Fleet index (the topic's last level).")
    sysid: int = Field(ge=1, le=255, description="MAVLink system id.")
    network: Count = Field(description="MAVLink network (swarmd's listen port + network).")
    x: float = Field(description="East, m.")
    y: float = Field(description="North, m.")
    heading: float = Field(description="Heading, degrees counter-clockwise from east.")
    alt: float = Field(description="Altitude above the mission's origin, m.")
    mode: FleetModeName = Field(description="Swarm mode (Fig. 2).")
    cluster: int = Field(ge=-1, description="Cluster number; -1 outside the network.")
    in_network: bool = Field(description="Flown by the guidance now (fresh, in OFFBOARD).")


class Event(_Payload):
    """Something that happened to the swarm, on ``events``."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "kind": "mode_change",
                    "t": 12.0,
                    "vehicle": 3,
                    "sysid": 4,
                    "network": 0,
                    "detail": "foraging -> evading",
                },
                {
                    "kind": "inactivated",
                    "t": 30.1,
                    "vehicle": 7,
                    "sysid": 8,
                    "network": 0,
                    "detail": "caught by PRED1",
                },
                {"kind": "cluster_split", "t": 31.0, "detail": "1 -> 2 clusters"},
                {"kind": "mission_state", "t": 0.0, "detail": "attack-3f2a9c1e: flying"},
            ]
        }
    )

    kind: EventKind = Field(description="What happened.")
    t: float = Field(description="Mission time, s.")
    vehicle: Count | None = Field(
        default=None, description="Fleet index of the UAV concerned (null: the whole swarm)."
    )
    sysid: int | None = Field(
        default=None,
        ge=1,
        le=255,
        description="MAVLink system id of that UAV, as the logs and the ground stations name it.",
    )
    network: Count | None = Field(
        default=None, description="MAVLink network of that UAV (a system id is unique per network)."
    )
    detail: str = Field(default="", description="Human-readable detail.")


class MissionUpload(_Payload):
    """A mission sent to swarmd on ``mission``; flown once per id."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": "tiny-0a1b2c3d",
                    "mission": {
                        "name": "tiny",
                        "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 90]]}},
                    },
                }
            ]
        }
    )

    id: MissionId = Field(description="Names the upload; the same id is flown once.")
    mission: Mission = Field(description="A mission, exactly as in a mission file.")


class MissionStatus(_Payload):
    """An upload's verdict, then its fate, on ``mission/status``."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"id": "tiny-0a1b2c3d", "state": "queued", "errors": []},
                {
                    "id": "tiny-0a1b2c3d",
                    "state": "rejected",
                    "errors": ["fleet.count: must be >= 1, got -3"],
                },
                {"id": None, "state": "rejected", "errors": ["upload: not valid JSON: ..."]},
            ]
        }
    )

    id: str | None = Field(description="The upload's id (null: it had none that could be read).")
    state: MissionState = Field(description="Verdict or fate.")
    errors: tuple[str, ...] = Field(
        default=(),
        description="Why it was rejected (one line per problem, led by its JSON path) or "
        "aborted (one line per reason).",
    )


SystemId = Annotated[int, Field(ge=1, le=254)]


class Command(_Payload):
    """An operator's order, on ``command``: ``start`` the queued mission, ``hold`` every UAV,
    ``resume`` the guidance, ``abort``: return and land; ``takeover`` one vehicle (swarmd
    holds it in HOLD and stops flying it) and ``release`` it (swarmd flies it back into the
    swarm), named by ``sysid`` and ``network``."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"command": "hold"},
                {"command": "takeover", "sysid": 3, "network": 0},
                {"command": "release", "sysid": 3},
            ]
        }
    )

    command: CommandName = Field(description="The order.")
    sysid: SystemId | None = Field(
        default=None, description="takeover and release only (required): the vehicle's system id."
    )
    network: Count | None = Field(
        default=None, description="takeover and release only: the vehicle's network (default 0)."
    )


class CommandStatus(_Payload):
    """A command's verdict, on ``command/status``: every message on ``command`` gets one."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"command": "hold", "state": "accepted", "error": ""},
                {"command": None, "state": "rejected", "error": "command: not valid JSON"},
                {
                    "command": "takeover",
                    "state": "rejected",
                    "error": "command: takeover sysid 3 (network 0): already held over MQTT",
                    "sysid": 3,
                    "network": 0,
                },
            ]
        }
    )

    command: CommandName | None = Field(description="The order (null: none could be read).")
    state: Literal["accepted", "rejected"] = Field(description="Taken, or not.")
    error: str = Field(default="", description="Why not, led by 'command:'.")
    sysid: int | None = Field(default=None, description="The vehicle ordered (takeover, release).")
    network: int | None = Field(default=None, description="Its network (takeover, release).")


Outbound = SwarmStatus | Summary | VehicleState | Event | MissionStatus | CommandStatus
"""The payloads swarmd publishes."""
