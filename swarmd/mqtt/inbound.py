"""Reading what is sent to swarmd: mission uploads and commands, from raw MQTT payloads. Pure
functions; a problem with an upload is a line led by its JSON path: ``upload...`` for the
envelope, and, for the mission, exactly the lines ``swarmd mission validate`` prints."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, get_args

from pydantic import ValidationError

from swarmd.errors import MissionError
from swarmd.mission import Mission, mission_from_data
from swarmd.mission.model import show
from swarmd.mqtt.payloads import (
    MISSION_ID_RULE,
    VEHICLE_COMMANDS,
    Command,
    CommandName,
    MissionUpload,
    is_mission_id,
)

MAX_UPLOAD_BYTES = 1 << 20
MAX_DEPTH = 64  # levels of nesting: a mission file has 6, and nothing deeper is walked
TOO_DEEP = f"nested deeper than {MAX_DEPTH} levels"
UPLOAD = "upload"  # how the envelope's root is named in problem lines
UPLOAD_KEYS = ("id", "mission")


@dataclass(frozen=True, slots=True)
class Rejection:
    """An upload that cannot be flown: its id if one could be read, and every problem."""

    id: str | None
    problems: tuple[str, ...]


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def _json(payload: bytes) -> tuple[Any, str | None]:
    """(data, None), or (None, the problem) for bytes that are not UTF-8 JSON text."""
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError as exc:
        return None, f"not UTF-8 text: {exc.reason} at byte {exc.start}"
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except RecursionError:  # the parser's own limit: a 100,000-deep array, say
        return None, TOO_DEEP
    except json.JSONDecodeError as exc:
        return None, f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
    except ValueError as exc:
        return None, f"not valid JSON: {exc}"
    if _deeper_than(data, MAX_DEPTH):  # validation and error messages recurse: not past this
        return None, TOO_DEEP
    return data, None


def _deeper_than(data: Any, limit: int) -> bool:
    """Whether JSON data nests more than `limit` arrays and objects, walked without recursion
    (and only as deep as the limit)."""
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, dict | list):
            if depth >= limit:
                return True
            children = value.values() if isinstance(value, dict) else value
            stack.extend((child, depth + 1) for child in children)
    return False


def _read_id(data: dict[str, Any]) -> tuple[str | None, list[str]]:
    if "id" not in data:
        return None, [f"{UPLOAD}: required key 'id' is missing"]
    value = data["id"]
    if not is_mission_id(value):
        return None, [f"{UPLOAD}.id: must be {MISSION_ID_RULE}, got {show(value)}"]
    return str(value), []


def read_upload(payload: bytes) -> MissionUpload | Rejection:
    """An upload ``{"id": ..., "mission": {...}}`` validated as a mission file is, or why not."""
    if len(payload) > MAX_UPLOAD_BYTES:
        return Rejection(None, (f"{UPLOAD}: larger than {MAX_UPLOAD_BYTES} bytes",))
    data, problem = _json(payload)
    if problem is not None:
        return Rejection(None, (f"{UPLOAD}: {problem}",))
    if not isinstance(data, dict):
        expected = 'an object {"id": ..., "mission": {...}}'
        return Rejection(None, (f"{UPLOAD}: must be {expected}, got {show(data)}",))
    upload_id, problems = _read_id(data)
    problems += [f"{UPLOAD}.{key}: unknown key" for key in data if key not in UPLOAD_KEYS]
    if "mission" not in data:
        problems.append(f"{UPLOAD}: required key 'mission' is missing")
    else:
        try:
            mission = mission_from_data(data["mission"], source=f"{UPLOAD}.mission")
        except MissionError as exc:
            problems += exc.problems
    if problems or upload_id is None:
        return Rejection(upload_id, tuple(problems))
    return MissionUpload(id=upload_id, mission=mission)


def read_mission(payload: bytes, source: str = "mission") -> Mission | list[str]:
    """A mission file's bytes validated as `swarmd mission validate` does (the lines led by
    `source`), or every problem, one line each."""
    if len(payload) > MAX_UPLOAD_BYTES:
        return [f"{source}: larger than {MAX_UPLOAD_BYTES} bytes"]
    data, problem = _json(payload)
    if problem is not None:
        return [f"{source}: {problem}"]
    try:
        return mission_from_data(data, source=source)
    except MissionError as exc:
        return list(exc.problems)


COMMAND_KEYS = ("command", "sysid", "network")
EXPECTED_COMMANDS = "expected " + ", ".join(get_args(CommandName)[:-1]) + " or release"
FIELD_RULES = {"sysid": "an integer in 1..254", "network": "an integer >= 0"}


def _command_shape(data: dict[str, Any]) -> str | None:
    """What is wrong with a command object's keys and name, if anything."""
    if "command" not in data:
        return "required key 'command' is missing"
    if any(key not in COMMAND_KEYS for key in data):
        return "keys other than 'command', 'sysid' and 'network'"
    name = data["command"]
    if not isinstance(name, str) or name not in get_args(CommandName):
        return f"unknown command ({EXPECTED_COMMANDS})"
    if name not in VEHICLE_COMMANDS:
        named = "sysid" in data or "network" in data
        return "'sysid' and 'network' are for takeover and release only" if named else None
    return None if "sysid" in data else f"{name}: required key 'sysid' is missing"


def read_command(payload: bytes) -> Command | str:
    """A command ``{"command": "hold"}`` or ``{"command": "takeover", "sysid": 3, "network":
    0}`` (network 0 when left out), or what is wrong with it (one short line, the same for
    every payload wrong in the same way, so that it can be logged once per kind)."""
    data, problem = _json(payload)
    if problem is not None:
        return problem.split(":")[0]
    if not isinstance(data, dict):
        return "not a JSON object"
    if (problem := _command_shape(data)) is not None:
        return problem
    vehicle = data["command"] in VEHICLE_COMMANDS
    try:
        command = Command.model_validate({"network": 0, **data} if vehicle else data, strict=True)
    except ValidationError as exc:
        where = str(exc.errors()[0]["loc"][0])
        return f"{where}: must be {FIELD_RULES.get(where, 'valid')}"
    nulls = [k for k in ("sysid", "network") if vehicle and getattr(command, k) is None]
    return f"{nulls[0]}: must be {FIELD_RULES[nulls[0]]}" if nulls else command
