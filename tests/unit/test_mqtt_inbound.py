"""Reading uploads and commands from raw payloads: every problem a line led by its JSON path,
the mission's problems exactly those of `swarmd mission validate`."""

from __future__ import annotations

import json
from typing import Any

import pytest

from swarmd.errors import MissionError
from swarmd.mission import mission_from_data
from swarmd.mqtt.inbound import MAX_UPLOAD_BYTES, Rejection, read_command, read_upload
from swarmd.mqtt.payloads import Command, MissionUpload

TINY: dict[str, Any] = {
    "name": "tiny",
    "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 90]]}},
}


def raw(data: object) -> bytes:
    return json.dumps(data).encode()


def test_a_good_upload() -> None:
    upload = read_upload(raw({"id": "tiny-1", "mission": TINY}))
    assert isinstance(upload, MissionUpload)
    assert upload.id == "tiny-1"
    assert upload.mission == mission_from_data(TINY)


@pytest.mark.parametrize(
    ("payload", "problem"),
    [
        (b"{", "upload: not valid JSON: Expecting property name enclosed in double quotes "
               "(line 1, column 2)"),
        (b"\xff", "upload: not UTF-8 text: invalid start byte at byte 0"),
        (b'{"id": "a", "mission": {"dt": NaN}}', "upload: not valid JSON: NaN is not JSON"),
        (raw([1, 2]), 'upload: must be an object {"id": ..., "mission": {...}}, got [1, 2]'),
        (raw("hello"), "upload: must be an object {\"id\": ..., \"mission\": {...}}, got 'hello'"),
    ],
)  # fmt: skip
def test_unreadable_uploads(payload: bytes, problem: str) -> None:
    assert read_upload(payload) == Rejection(None, (problem,))


def test_too_large() -> None:
    payload = raw({"id": "big", "mission": TINY, "pad": "x" * MAX_UPLOAD_BYTES})
    assert read_upload(payload) == Rejection(
        None, (f"upload: larger than {MAX_UPLOAD_BYTES} bytes",)
    )


@pytest.mark.parametrize(
    ("data", "upload_id", "problems"),
    [
        ({"mission": TINY}, None, ["upload: required key 'id' is missing"]),
        ({"id": 5, "mission": TINY}, None,
         ["upload.id: must be a string of 1-128 ASCII letters, digits and '_.:@-', got 5"]),
        ({"id": "a b", "mission": TINY}, None,
         ["upload.id: must be a string of 1-128 ASCII letters, digits and '_.:@-', got 'a b'"]),
        ({"id": "x"}, "x", ["upload: required key 'mission' is missing"]),
        ({"id": "x", "mission": TINY, "when": 3}, "x", ["upload.when: unknown key"]),
        ({"id": "x", "mission": 7}, "x", ["mission: must be an object, got 7"]),
        ({}, None, ["upload: required key 'id' is missing",
                    "upload: required key 'mission' is missing"]),
    ],
)  # fmt: skip
def test_bad_envelopes(data: dict[str, Any], upload_id: str | None, problems: list[str]) -> None:
    assert read_upload(raw(data)) == Rejection(upload_id, tuple(problems))


def test_mission_problems_are_those_of_mission_validate() -> None:
    bad = {**TINY, "fleet": {"count": -3, "layout": {"kind": "hex"}}, "spacing": {"eps": 5}}
    with pytest.raises(MissionError) as info:
        mission_from_data(bad)
    assert len(info.value.problems) >= 2
    result = read_upload(raw({"id": "bad-1", "mission": bad}))
    assert result == Rejection("bad-1", tuple(info.value.problems))
    assert all(":" in line for line in info.value.problems)  # each led by its JSON path


def test_envelope_and_mission_problems_together() -> None:
    result = read_upload(raw({"id": "", "mission": {"name": "x"}, "extra": 1}))
    assert isinstance(result, Rejection)
    assert result.id is None
    assert result.problems[0].startswith("upload.id: must be")
    assert result.problems[1] == "upload.extra: unknown key"
    assert result.problems[2] == "mission: required key 'fleet' is missing"


EXPECTED = "expected start, hold, resume, abort, takeover or release"


@pytest.mark.parametrize("name", ["start", "hold", "resume", "abort"])
def test_commands(name: str) -> None:
    assert read_command(raw({"command": name})) == Command(command=name)  # type: ignore[arg-type]


def test_a_vehicle_is_named_by_system_id_and_network_zero_by_default() -> None:
    took = read_command(raw({"command": "takeover", "sysid": 3, "network": 1}))
    assert took == Command(command="takeover", sysid=3, network=1)
    assert read_command(raw({"command": "release", "sysid": 254})) == Command(
        command="release", sysid=254, network=0
    )


@pytest.mark.parametrize(
    ("payload", "kind"),
    [
        (b"hold", "not valid JSON"),
        (b"\xfe", "not UTF-8 text"),
        (raw(["hold"]), "not a JSON object"),
        (raw({}), "required key 'command' is missing"),
        (raw({"command": "hold", "now": True}), "keys other than 'command', 'sysid' and 'network'"),
        (raw({"command": "land"}), f"unknown command ({EXPECTED})"),
        (raw({"command": 1}), f"unknown command ({EXPECTED})"),
        (
            raw({"command": "hold", "sysid": 3}),
            "'sysid' and 'network' are for takeover and release only",
        ),
        (raw({"command": "takeover"}), "takeover: required key 'sysid' is missing"),
        (raw({"command": "release", "network": 0}), "release: required key 'sysid' is missing"),
        (raw({"command": "takeover", "sysid": 0}), "sysid: must be an integer in 1..254"),
        (raw({"command": "takeover", "sysid": 255}), "sysid: must be an integer in 1..254"),
        (raw({"command": "takeover", "sysid": "3"}), "sysid: must be an integer in 1..254"),
        (raw({"command": "takeover", "sysid": True}), "sysid: must be an integer in 1..254"),
        (raw({"command": "takeover", "sysid": 3.0}), "sysid: must be an integer in 1..254"),
        (raw({"command": "takeover", "sysid": None}), "sysid: must be an integer in 1..254"),
        (
            raw({"command": "release", "sysid": 3, "network": -1}),
            "network: must be an integer >= 0",
        ),
        (
            raw({"command": "release", "sysid": 3, "network": None}),
            "network: must be an integer >= 0",
        ),
    ],
)
def test_bad_commands_have_a_kind(payload: bytes, kind: str) -> None:
    assert read_command(payload) == kind
