"""The bridge's bookkeeping without a broker: what it queues, keeps and drops, and how it
answers uploads and commands (the broker tests are in tests/integration/test_mqtt_bridge.py)."""

from __future__ import annotations

import json
import logging
from typing import Any

import pytest

from swarmd.errors import CommandError, MissionError
from swarmd.mission import Mission
from swarmd.mqtt.bridge import MqttBridge
from swarmd.mqtt.connection import Inbound
from swarmd.mqtt.payloads import Command, CommandName, Event, Summary, VehicleState
from swarmd.mqtt.settings import MqttSettings

TINY: dict[str, Any] = {
    "name": "tiny",
    "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 90]]}},
}
SETTINGS = MqttSettings.of("mqtt://127.0.0.1:1", swarm_id="s")


class Daemon:
    """A fake daemon: records uploads and commands, answers with ``answer``."""

    def __init__(self, answer: str = "queued") -> None:
        self.answer = answer
        self.uploads: list[tuple[str, Mission]] = []
        self.commands: list[CommandName] = []

    def on_upload(self, upload_id: str, mission: Mission) -> str:
        self.uploads.append((upload_id, mission))
        if self.answer == "refuse":
            raise MissionError(
                [f"fleet.count: this swarm flies 25 UAVs, got {mission.fleet.count}"]
            )
        if self.answer == "crash":
            raise RuntimeError("boom")
        return self.answer

    def on_command(self, command: Command) -> None:
        self.commands.append(command.command)
        if command.command == "abort":
            raise RuntimeError("boom")
        if command.command == "release":
            raise CommandError(f"release sysid {command.sysid} (network 0): not held")


def bridge(daemon: Daemon | None = None, **options: Any) -> MqttBridge:
    d = daemon or Daemon()
    return MqttBridge(SETTINGS, d.on_upload, d.on_command, **options)


def event(i: int) -> Event:
    return Event(kind="mode_change", t=float(i), vehicle=i, detail=str(i))


def summary(t: float) -> Summary:
    return Summary(t=t, mission_id=None, mission_state="idle", modes={}, clusters=0, survivors=0,
                   fleet=0, centroid=None)  # fmt: skip


def upload(b: MqttBridge, data: object, *, retained: bool = False) -> None:
    payload = data if isinstance(data, bytes) else json.dumps(data).encode()
    b.handle(Inbound("swarmd/s/mission", payload, retained))


def status(b: MqttBridge) -> dict[str, Any]:
    """The newest mission/status published."""
    return json.loads(b.retained()["swarmd/s/mission/status"])  # type: ignore[no-any-return]


def test_while_disconnected_the_queue_is_bounded_and_drops_the_oldest() -> None:
    b = bridge(queue_size=10)
    for i in range(25):
        b.publish(event(i))
    assert b.counts.dropped == 15
    details = [json.loads(p)["detail"] for _, p in b.queued()]
    assert details == [str(i) for i in range(15, 25)]


def test_while_disconnected_only_the_newest_retained_is_kept() -> None:
    b = bridge(queue_size=10)
    for t in range(50):
        b.publish(summary(float(t)))
    assert b.queued() == []  # not queued: kept, and sent once connected
    assert json.loads(b.retained()["swarmd/s/summary"])["t"] == 49.0
    assert b.counts.dropped == 0


def test_publish_never_raises(caplog: pytest.LogCaptureFixture) -> None:
    b = bridge()
    with caplog.at_level(logging.WARNING):
        b.publish("not a payload")  # type: ignore[arg-type]
        b.publish(3)  # type: ignore[arg-type]
        b.publish("again")  # type: ignore[arg-type]
    assert b.counts.unpublishable == 3
    assert len([r for r in caplog.records if "cannot publish" in r.message]) == 2  # once per type


def test_vehicle_topics() -> None:
    b = bridge()
    b.publish(VehicleState(t=0, index=12, sysid=13, network=0, x=0, y=0, heading=0, alt=0,
                           mode="evading", cluster=-1, in_network=False))  # fmt: skip
    assert [t for t, _ in b.queued()] == ["swarmd/s/vehicles/12"]


def test_accepted_then_duplicate() -> None:
    d = Daemon()
    b = bridge(d)
    upload(b, {"id": "tiny-1", "mission": TINY})
    assert [i for i, _ in d.uploads] == ["tiny-1"]
    assert d.uploads[0][1].name == "tiny"
    assert status(b) == {"id": "tiny-1", "state": "queued", "errors": []}
    upload(b, {"id": "tiny-1", "mission": TINY})
    upload(b, {"id": "tiny-1", "mission": {"name": "changed, even broken"}})
    assert len(d.uploads) == 1  # flown once
    assert status(b) == {"id": "tiny-1", "state": "duplicate", "errors": []}
    assert (b.counts.accepted, b.counts.duplicates, b.counts.rejected) == (1, 2, 0)


def test_flying_answer_is_published() -> None:
    b = bridge(Daemon("flying"))
    upload(b, {"id": "now", "mission": TINY})
    assert status(b)["state"] == "flying"


def test_rejected_uploads_never_reach_the_daemon() -> None:
    d = Daemon()
    b = bridge(d)
    upload(b, b"not json")
    assert status(b)["id"] is None
    assert status(b)["state"] == "rejected"
    upload(b, {"id": "bad", "mission": {**TINY, "fleet": {"count": 0, "layout": {"kind": "hex"}}}})
    s = status(b)
    assert (s["id"], s["state"]) == ("bad", "rejected")
    assert s["errors"][0].startswith("fleet.count: must be >= 1, got 0")
    assert d.uploads == []
    # Rejected ids are not remembered: the same id, fixed, is accepted.
    upload(b, {"id": "bad", "mission": TINY})
    assert status(b)["state"] == "queued"
    assert b.counts.rejected == 2


def test_the_daemon_may_refuse_an_upload() -> None:
    d = Daemon("refuse")
    b = bridge(d)
    upload(b, {"id": "four", "mission": TINY})
    assert status(b) == {
        "id": "four", "state": "rejected",
        "errors": ["fleet.count: this swarm flies 25 UAVs, got 1"],
    }  # fmt: skip
    d.answer = "queued"
    upload(b, {"id": "four", "mission": TINY})  # refused, so not a duplicate
    assert status(b)["state"] == "queued"


@pytest.mark.parametrize("answer", ["crash", "done", "maybe"])
def test_a_daemon_failing_an_upload_rejects_it(answer: str) -> None:
    b = bridge(Daemon(answer))
    upload(b, {"id": "x", "mission": TINY})
    could_not = "swarmd could not take the mission (see its log)"
    assert status(b) == {"id": "x", "state": "rejected", "errors": [could_not]}
    assert b.counts.callback_errors == 1


def test_retained_uploads_and_commands_act_not_but_are_answered_once() -> None:
    """A retained message is the broker replaying its store (at every reconnect): it never
    acts, and is answered rejected once, so that its sender learns why (issue 11: every
    message on mission and command gets a verdict)."""
    d = Daemon()
    b = bridge(d)
    for _ in range(2):  # the replay after a reconnect: not answered again
        upload(b, {"id": "old", "mission": TINY}, retained=True)
        b.handle(Inbound("swarmd/s/command", b'{"command": "abort"}', True))
    assert d.uploads == []
    assert d.commands == []
    assert b.counts.ignored_retained == 4
    retained = "sent retained: a replay of the broker's store never acts; send it without retain"
    assert status(b) == {"id": None, "state": "rejected", "errors": [f"upload: {retained}"]}
    assert command_answers(b) == [
        {"command": None, "state": "rejected", "error": f"command: {retained}"}
    ]


def command_answers(b: MqttBridge) -> list[dict[str, Any]]:
    """Every command/status queued, oldest first (without the vehicle's sysid and network
    when they are null: a command for the whole swarm)."""
    answers = [json.loads(p) for t, p in b.queued() if t == "swarmd/s/command/status"]
    vehicle = ("sysid", "network")
    return [{k: v for k, v in a.items() if k not in vehicle or v is not None} for a in answers]


def test_every_command_gets_an_answer() -> None:
    """Issue 11: a malformed command got no answer at all; now each gets one on
    command/status, naming what was wrong."""
    d = Daemon()
    b = bridge(d)
    for payload in [b'{"command": "hold"}', b"hold", b'{"command": "land"}', b"[1]",
                    b'{"command": "abort"}']:  # fmt: skip
        b.handle(Inbound("swarmd/s/command", payload, False))
    unknown = "command: unknown command (expected start, hold, resume, abort, takeover or release)"
    assert command_answers(b) == [
        {"command": "hold", "state": "accepted", "error": ""},
        {"command": None, "state": "rejected", "error": "command: not valid JSON"},
        {"command": None, "state": "rejected", "error": unknown},
        {"command": None, "state": "rejected", "error": "command: not a JSON object"},
        {"command": "abort", "state": "rejected",
         "error": "command: swarmd could not carry it out (see its log)"},
    ]  # fmt: skip


@pytest.mark.parametrize(
    "payload",
    [
        b"[" * 100_000 + b"]" * 100_000,
        b'{"id": "deep", "mission": ' + b'{"a": ' * 100_000 + b"1" + b"}" * 100_001,
        b'{"command": ' + b"[" * 100_000 + b"]" * 100_000 + b"}",
    ],
    ids=["array", "in-envelope", "in-command"],
)
def test_a_100000_deep_payload_gets_a_verdict_and_the_bridge_goes_on(payload: bytes) -> None:
    """Issue 11: a 100,000-deep JSON upload raised RecursionError in the bridge, which
    reconnected, and the upload got no verdict. On either inbound topic it is rejected,
    saying it is nested too deep, and the next message is handled as ever."""
    d = Daemon()
    b = bridge(d)
    deep = "nested deeper than 64 levels"
    upload(b, payload)
    assert status(b) == {"id": None, "state": "rejected", "errors": [f"upload: {deep}"]}
    b.handle(Inbound("swarmd/s/command", payload, False))
    assert command_answers(b)[-1] == {"command": None, "state": "rejected",
                                      "error": f"command: {deep}"}  # fmt: skip
    upload(b, {"id": "next", "mission": TINY})
    assert status(b)["state"] == "queued"


def test_a_deep_but_parsable_upload_is_rejected_by_its_depth() -> None:
    """Below the parser's own limit, a mission nested deeper than any mission file is still
    refused before validation walks it."""
    b = bridge()
    upload(b, b'{"id": "deep", "mission": {"name": ' + b"[" * 500 + b"]" * 500 + b"}}")
    deep = "upload: nested deeper than 64 levels"
    assert status(b) == {"id": None, "state": "rejected", "errors": [deep]}


def test_commands(caplog: pytest.LogCaptureFixture) -> None:
    d = Daemon()
    b = bridge(d)
    with caplog.at_level(logging.WARNING):
        for payload in [
            b'{"command": "hold"}',
            b'{"command": "resume"}',
            b"hold",
            b"hold!",
            b'{"command": "land"}',
            b'{"command": "start"}',
            b'{"command": "fly"}',
        ]:
            b.handle(Inbound("swarmd/s/command", payload, False))  # fmt: skip
        b.handle(Inbound("swarmd/s/command", b'{"command": "abort"}', False))  # raises inside
    assert d.commands == ["hold", "resume", "start", "abort"]
    assert b.counts.commands == 4
    assert b.counts.bad_commands == {
        "not valid JSON": 2,
        "unknown command (expected start, hold, resume, abort, takeover or release)": 2,
    }
    bad_lines = [r for r in caplog.records if "bad command" in r.message]
    assert len(bad_lines) == 2  # once per kind
    assert b.counts.callback_errors == 1


def test_other_topics_are_left_alone() -> None:
    d = Daemon()
    b = bridge(d)
    b.handle(Inbound("swarmd/other/command", b'{"command": "hold"}', False))
    b.handle(Inbound("swarmd/s/mission/status", b"{}", False))
    assert d.commands == []
    assert b.retained() == {}


def test_set_mission_state() -> None:
    b = bridge()
    b.set_mission_state("tiny-1", "done")
    assert status(b) == {"id": "tiny-1", "state": "done", "errors": []}


def test_a_vehicle_command_is_answered_naming_the_vehicle_and_a_refusal_says_why() -> None:
    d = Daemon()
    b = bridge(d)
    for payload in [b'{"command": "takeover", "sysid": 3}',
                    b'{"command": "release", "sysid": 3, "network": 0}']:  # fmt: skip
        b.handle(Inbound("swarmd/s/command", payload, False))
    assert command_answers(b) == [
        {"command": "takeover", "state": "accepted", "error": "", "sysid": 3, "network": 0},
        {"command": "release", "state": "rejected", "sysid": 3, "network": 0,
         "error": "command: release sysid 3 (network 0): not held"},
    ]  # fmt: skip
    assert (b.counts.commands, b.counts.refused_commands, b.counts.callback_errors) == (2, 1, 0)
    assert b.counts.bad_commands == {}
