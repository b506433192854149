"""`swarmd upload` in-process against a real mosquitto, with a real MqttBridge answering in a
thread of its own (its own event loop), as a running swarmd would."""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from swarmd.cli.main import main
from swarmd.errors import MissionError
from swarmd.mission import Mission
from swarmd.mqtt.bridge import MqttBridge
from swarmd.mqtt.settings import PASSWORD_ENV, MqttSettings
from swarmd.mqtt.upload import default_id
from tests.integration.mosquitto import (
    USERS,
    WAIT_S,
    Broker,
    free_port,
    mosquitto_auth_fixture,  # noqa: F401 (fixtures)
    mosquitto_fixture,  # noqa: F401
    mosquitto_tls_fixture,  # noqa: F401
)

pytestmark = pytest.mark.integration

TINY: dict[str, Any] = {
    "name": "tiny",
    "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 90]]}},
}
FLEET = 4  # the fake swarmd flies only missions of this many UAVs
FOUR: dict[str, Any] = {
    "name": "four",
    "fleet": {"count": FLEET, "layout": {"kind": "grid", "center": [0, 0], "spacing": 10}},
}


class Swarmd:
    """What the bridge hands uploads to: takes missions of FLEET UAVs, refuses the others."""

    def __init__(self) -> None:
        self.uploads: list[tuple[str, Mission]] = []

    def on_upload(self, upload_id: str, mission: Mission) -> str:
        if mission.fleet.count != FLEET:
            raise MissionError([f"fleet.count: this swarm has {FLEET} UAVs, got "
                                f"{mission.fleet.count}"])  # fmt: skip
        self.uploads.append((upload_id, mission))
        return "queued"


@contextmanager
def swarmd_bridge(settings: MqttSettings, swarmd: Swarmd) -> Iterator[MqttBridge]:
    """A real bridge, connected, answering uploads from a thread with its own event loop."""
    ready = threading.Event()
    held: dict[str, Any] = {}

    async def serve() -> None:
        held["loop"], held["stop"] = asyncio.get_running_loop(), asyncio.Event()
        async with MqttBridge(settings, swarmd.on_upload, lambda _: None) as bridge:
            held["bridge"] = bridge
            await asyncio.wait_for(bridge.wait_connected(), WAIT_S)
            ready.set()
            await held["stop"].wait()

    thread = threading.Thread(target=asyncio.run, args=(serve(),), daemon=True)
    thread.start()
    try:
        assert ready.wait(2 * WAIT_S), "the bridge did not connect"
        yield held["bridge"]
    finally:
        if "stop" in held:
            held["loop"].call_soon_threadsafe(held["stop"].set)
        thread.join(2 * WAIT_S)
        assert not thread.is_alive()


def write(tmp_path: Path, data: dict[str, Any], name: str = "tiny.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


@pytest.fixture(autouse=True)
def _no_password_in_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(PASSWORD_ENV, raising=False)


def test_accepted_then_duplicate(
    mosquitto: Broker, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    swarmd = Swarmd()
    path = write(tmp_path, FOUR)
    upload_id = default_id(path, path.read_bytes())
    argv = ["upload", str(path), "--mqtt", mosquitto.url, "--swarm-id", "cli"]
    with swarmd_bridge(MqttSettings.of(mosquitto.url, swarm_id="cli"), swarmd):
        assert main(argv) == 0
        out, err = capsys.readouterr()
        assert out == (
            f"queued: {upload_id} accepted, queued: it flies when the current mission ends, "
            "or on start\n"
        )
        assert err == ""
        assert main(argv) == 0  # the same file again: the same id, flown once
        assert (
            capsys.readouterr().out
            == f"duplicate: {upload_id} uploaded before: flown once, not again\n"
        )
        assert main([*argv, "--id", "second-try"]) == 0  # a new id is a new upload
        assert capsys.readouterr().out.startswith("queued: second-try accepted")
    assert [i for i, _ in swarmd.uploads] == [upload_id, "second-try"]
    assert swarmd.uploads[0][1].fleet.count == FLEET


def test_rejected_by_swarmd(
    mosquitto: Broker, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    swarmd = Swarmd()
    path = write(tmp_path, TINY)  # a valid file, but not for this swarm
    with swarmd_bridge(MqttSettings.of(mosquitto.url), swarmd):
        assert main(["upload", str(path), "--mqtt", mosquitto.url, "--id", "tiny-1"]) == 2
    out, _ = capsys.readouterr()
    assert (
        out == f"rejected: tiny-1 (1 problem)\n  fleet.count: this swarm has {FLEET} UAVs, got 1\n"
    )
    assert swarmd.uploads == []


def test_a_bad_file_is_never_sent(
    mosquitto: Broker, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    swarmd = Swarmd()
    path = write(tmp_path, {**TINY, "dt": 5})
    with swarmd_bridge(MqttSettings.of(mosquitto.url), swarmd) as bridge:
        assert main(["upload", str(path), "--mqtt", mosquitto.url]) == 2
        assert bridge.counts.rejected == 0  # refused here, before the broker
    assert capsys.readouterr().err.startswith("dt: must be <= 0.5")


def test_no_answer_within_the_timeout(
    mosquitto: Broker, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, TINY)
    argv = ["upload", str(path), "--mqtt", mosquitto.url, "--swarm-id", "nobody", "--id", "t1",
            "--timeout", "0.5"]  # fmt: skip
    assert main(argv) == 1
    out, err = capsys.readouterr()
    assert out == ""
    assert err == (
        f"no answer to upload 't1' from swarm 'nobody' at {mosquitto.url} within 0.5 s "
        "(nothing on swarmd/nobody/status: no swarmd has been there)\n"
    )


def test_no_answer_from_an_offline_swarm(
    mosquitto: Broker, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with swarmd_bridge(MqttSettings.of(mosquitto.url, swarm_id="gone"), Swarmd()):
        pass  # it was there, and said offline on leaving
    path = write(tmp_path, TINY)
    argv = ["upload", str(path), "--mqtt", mosquitto.url, "--swarm-id", "gone", "--timeout", "0.5"]
    assert main(argv) == 1
    assert "(its status is offline)" in capsys.readouterr().err


def test_an_unreachable_broker(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    url = f"mqtt://127.0.0.1:{free_port()}"
    assert main(["upload", str(write(tmp_path, TINY)), "--mqtt", url]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"MQTT broker {url}: cannot connect: ")
    assert "refused" in err


def test_credentials_from_the_environment(
    mosquitto_auth: Broker,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    name, password = next(iter(USERS.items()))
    swarmd = Swarmd()
    path = write(tmp_path, FOUR)
    argv = ["upload", str(path), "--mqtt", mosquitto_auth.url, "--mqtt-username", name]
    settings = MqttSettings.of(mosquitto_auth.url, username=name, password=password)
    with swarmd_bridge(settings, swarmd):
        monkeypatch.setenv(PASSWORD_ENV, "wrong")
        assert main(argv) == 1
        assert "cannot connect: " in capsys.readouterr().err
        monkeypatch.setenv(PASSWORD_ENV, password)  # kept out of argv
        assert main(argv) == 0
        assert capsys.readouterr().out.startswith("queued: ")
    assert len(swarmd.uploads) == 1


def test_over_tls(
    mosquitto_tls: Broker, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    swarmd = Swarmd()
    ca = mosquitto_tls.ca_file
    with swarmd_bridge(MqttSettings.of(mosquitto_tls.url, ca_file=ca), swarmd):
        argv = ["upload", str(write(tmp_path, FOUR)), "--mqtt", mosquitto_tls.url]
        assert main([*argv, "--mqtt-ca", str(ca)]) == 0
        assert capsys.readouterr().out.startswith("queued: tiny-")
    assert len(swarmd.uploads) == 1
