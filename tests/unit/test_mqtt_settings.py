"""MQTT settings: the broker URL, the swarm id and the command-line options, each bad value
reported by its flag."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from swarmd.errors import ConfigError
from swarmd.mqtt.settings import (
    PASSWORD_ENV,
    MqttSettings,
    MqttUrl,
    add_mqtt_options,
    mqtt_settings,
    parse_mqtt_url,
)


@pytest.mark.parametrize(
    ("text", "url"),
    [
        ("mqtt://127.0.0.1:1883", MqttUrl("127.0.0.1", 1883, tls=False)),
        ("mqtt://broker.local", MqttUrl("broker.local", 1883, tls=False)),
        ("mqtts://broker.local", MqttUrl("broker.local", 8883, tls=True)),
        ("mqtts://broker.local:18883", MqttUrl("broker.local", 18883, tls=True)),
        ("mqtt://[::1]:1884", MqttUrl("::1", 1884, tls=False)),
        ("mqtt://localhost:1883/", MqttUrl("localhost", 1883, tls=False)),
        ("MQTT://Host:1", MqttUrl("host", 1, tls=False)),
    ],
)
def test_urls(text: str, url: MqttUrl) -> None:
    assert parse_mqtt_url(text) == url


def test_url_prints_back() -> None:
    assert str(parse_mqtt_url("mqtts://h")) == "mqtts://h:8883"
    assert str(parse_mqtt_url("mqtt://[::1]:9")) == "mqtt://[::1]:9"


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("x", ""),
        ("127.0.0.1:1883", ""),
        ("tcp://host:1883", ""),
        ("http://host:1883", ""),
        ("mqtt://", ""),
        ("mqtt://host:0", " (the port must be an integer in 1..65535)"),
        ("mqtt://host:65536", " (the port must be an integer in 1..65535)"),
        ("mqtt://host:port", " (the port must be an integer in 1..65535)"),
        ("mqtt://:1883", " (no host)"),
        ("mqtt://host:1883/topic", " (no path or query)"),
        ("mqtt://host:1883?x=1", " (no path or query)"),
        (
            "mqtt://user:pw@host:1883",
            " (give credentials with --mqtt-username and --mqtt-password)",
        ),
    ],
)
def test_bad_urls_name_the_flag_and_the_value(text: str, why: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_mqtt_url(text)
    expected = f"--mqtt: expected mqtt://HOST:PORT or mqtts://HOST:PORT, got {text!r}{why}"
    assert str(info.value) == expected


def test_the_flag_named_is_the_callers() -> None:
    with pytest.raises(ConfigError, match=r"^--broker: expected"):
        parse_mqtt_url("x", flag="--broker")


@pytest.mark.parametrize("swarm_id", ["default", "blue-team", "a.b_c", "ÆØÅ", "$x"])
def test_swarm_ids(swarm_id: str) -> None:
    assert MqttSettings.of("mqtt://h", swarm_id=swarm_id).prefix == f"swarmd/{swarm_id}"


@pytest.mark.parametrize("swarm_id", ["", "a/b", "a+", "#", "tab\there", "nul\x00", "x" * 129])
def test_bad_swarm_ids(swarm_id: str) -> None:
    with pytest.raises(ConfigError) as info:
        MqttSettings.of("mqtt://h", swarm_id=swarm_id)
    assert str(info.value).startswith("--swarm-id: must be one MQTT topic level")
    assert str(info.value).endswith(f"got {swarm_id!r}")


def test_a_password_needs_a_user() -> None:
    with pytest.raises(ConfigError, match=r"^--mqtt-password \(or \$SWARMD_MQTT_PASSWORD\): needs"):
        MqttSettings.of("mqtt://h", password="pw")


def test_a_ca_file_needs_tls(tmp_path: Path) -> None:
    with pytest.raises(
        ConfigError, match=r"^--mqtt-ca: needs an mqtts:// URL, got 'mqtt://h:1883'"
    ):
        MqttSettings.of("mqtt://h", ca_file=tmp_path / "ca.pem")


def parse(argv: list[str]) -> MqttSettings | None:
    parser = argparse.ArgumentParser()
    add_mqtt_options(parser)
    return mqtt_settings(parser.parse_args(argv))


def test_no_mqtt_flag_no_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(PASSWORD_ENV, "from-env")  # a password alone does not turn MQTT on
    assert parse([]) is None


def test_every_option(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(PASSWORD_ENV, raising=False)
    ca = tmp_path / "ca.pem"
    ca.write_text("-----BEGIN CERTIFICATE-----\n")
    argv = ["--mqtt", "mqtts://b:8884", "--mqtt-username", "u", "--mqtt-password", "p",
            "--mqtt-ca", str(ca), "--swarm-id", "blue"]  # fmt: skip
    assert parse(argv) == MqttSettings(
        MqttUrl("b", 8884, tls=True), username="u", password="p", ca_file=ca, swarm_id="blue"
    )


def test_defaults(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(PASSWORD_ENV, raising=False)
    settings = parse(["--mqtt", "mqtt://127.0.0.1"])
    assert settings == MqttSettings(MqttUrl("127.0.0.1", 1883))
    assert settings.swarm_id == "default"
    assert settings.username is settings.password is settings.ca_file is settings.client_id is None


def test_password_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(PASSWORD_ENV, "from-env")
    settings = parse(["--mqtt", "mqtt://h", "--mqtt-username", "u"])
    assert settings is not None
    assert settings.password == "from-env"
    explicit = parse(["--mqtt", "mqtt://h", "--mqtt-username", "u", "--mqtt-password", "flag"])
    assert explicit is not None
    assert explicit.password == "flag"


def test_bad_url_from_the_command_line() -> None:
    with pytest.raises(ConfigError, match=r"^--mqtt: expected .*, got 'localhost:1883'$"):
        parse(["--mqtt", "localhost:1883"])


@pytest.mark.parametrize(
    ("argv", "flag"),
    [(["--mqtt-username", "u"], "--mqtt-username"), (["--swarm-id", "s"], "--swarm-id"),
     (["--mqtt-ca", "ca.pem"], "--mqtt-ca")],
)  # fmt: skip
def test_companions_without_mqtt_are_an_error(argv: list[str], flag: str) -> None:
    with pytest.raises(ConfigError, match=rf"^{flag}: needs --mqtt URL$"):
        parse(argv)


def test_missing_ca_file(tmp_path: Path) -> None:
    missing = str(tmp_path / "nope.pem")
    with pytest.raises(ConfigError, match=r"^--mqtt-ca: no such file: "):
        parse(["--mqtt", "mqtts://h", "--mqtt-ca", missing])


def test_bad_swarm_id_from_the_command_line() -> None:
    with pytest.raises(ConfigError, match=r"^--swarm-id: .*got 'a/b'$"):
        parse(["--mqtt", "mqtt://h", "--swarm-id", "a/b"])


def test_required_mqtt() -> None:
    parser = argparse.ArgumentParser()
    add_mqtt_options(parser, required=True)
    with pytest.raises(SystemExit):
        parser.parse_args([])
