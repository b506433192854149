"""`swarmd topics schema`, and `swarmd upload` before it reaches a broker: the file is checked
locally first, the flags are checked, and nothing is sent when either is wrong (the broker tests
are in tests/integration/test_mqtt_upload.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarmd.cli.main import main
from swarmd.mqtt.settings import PASSWORD_ENV
from swarmd.mqtt.topics import topics_json_schema
from swarmd.mqtt.upload import default_id

TINY = {"name": "tiny", "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 90]]}}}
NOWHERE = "mqtt://127.0.0.1:1"  # nothing is sent in these tests: the checks come first


@pytest.fixture(autouse=True)
def _no_password_in_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(PASSWORD_ENV, raising=False)


def write(tmp_path: Path, data: object, name: str = "tiny.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
    return path


def test_topics_schema_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["topics", "schema"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out) == json.loads(json.dumps(topics_json_schema()))
    assert err == ""


def test_topics_without_action_shows_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["topics"]) == 2
    assert "schema" in capsys.readouterr().err


def test_a_bad_file_gets_the_lines_of_mission_validate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, {**TINY, "fleet": {"count": -3, "layout": {"kind": "hex"}}})
    assert main(["mission", "validate", str(path)]) == 2
    expected = capsys.readouterr().err
    assert main(["upload", str(path), "--mqtt", NOWHERE]) == 2
    out, err = capsys.readouterr()
    assert (out, err) == ("", expected)
    assert "fleet.count: must be >= 1, got -3" in err


def test_a_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.json"
    assert main(["upload", str(missing), "--mqtt", NOWHERE]) == 2
    assert capsys.readouterr().err == f"{missing}: cannot read: No such file or directory\n"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--mqtt", "localhost:1883"],
         "--mqtt: expected mqtt://HOST:PORT or mqtts://HOST:PORT, got 'localhost:1883'"),
        (["--mqtt", NOWHERE, "--id", "has space"],
         "--id: must be a string of 1-128 ASCII letters, digits and '_.:@-', got 'has space'"),
        (["--mqtt", NOWHERE, "--swarm-id", "a/b"], "--swarm-id: must be one MQTT topic level"),
        (["--mqtt", NOWHERE, "--mqtt-password", "p"], "--mqtt-password (or $SWARMD_MQTT_PASSWORD)"),
    ],
)  # fmt: skip
def test_bad_flags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    path = write(tmp_path, TINY)
    assert main(["upload", str(path), *argv]) == 2
    assert capsys.readouterr().err.startswith(message)


@pytest.mark.parametrize("timeout", ["0", "-1", "soon", "3601"])
def test_bad_timeouts(tmp_path: Path, capsys: pytest.CaptureFixture[str], timeout: str) -> None:
    path = write(tmp_path, TINY)
    assert main(["upload", str(path), "--mqtt", NOWHERE, "--timeout", timeout]) == 2
    assert "--timeout" in capsys.readouterr().err


def test_mqtt_is_required(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["upload", str(write(tmp_path, TINY))]) == 2
    assert "--mqtt" in capsys.readouterr().err


def test_default_ids() -> None:
    content = b'{"name": "x"}'
    first = default_id(Path("missions/fig10-formation.json"), content)
    assert first.startswith("fig10-formation-")
    assert len(first) == len("fig10-formation-") + 8
    assert default_id(Path("fig10-formation.json"), content) == first  # same file, same id
    assert default_id(Path("fig10-formation.json"), content + b" ") != first  # edited: new
    assert default_id(Path("my mission (2).json"), content).startswith("my-mission-2-")
    assert default_id(Path("ÆØÅ.json"), content).startswith("mission-")


def test_serve_needs_a_broker(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`swarmd run --serve` flies uploads, which come over MQTT: refused before it listens."""
    path = write(tmp_path, TINY)
    assert main(["run", "--mission", str(path), "--serve", "--quiet"]) == 2
    assert "--serve: needs --mqtt URL" in capsys.readouterr().err
