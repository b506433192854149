"""MQTT settings from the command line: the broker URL, credentials, TLS and the swarm id, built
once at the edge (``mqtt_settings(args)``) and passed down. Every problem is a ``ConfigError``
naming the flag and the bad value."""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple
from urllib.parse import urlsplit

from swarmd.errors import ConfigError

PASSWORD_ENV = "SWARMD_MQTT_PASSWORD"
DEFAULT_PORTS = {"mqtt": 1883, "mqtts": 8883}
DEFAULT_SWARM_ID = "default"
NOT_IN_A_LEVEL = "/+#"  # a topic level may not hold the separator or the wildcards
URL_FORM = "mqtt://HOST:PORT or mqtts://HOST:PORT"


class MqttUrl(NamedTuple):
    """Where the broker is; ``tls`` for mqtts://."""

    host: str
    port: int
    tls: bool = False

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{'mqtts' if self.tls else 'mqtt'}://{host}:{self.port}"


def parse_mqtt_url(text: str, flag: str = "--mqtt") -> MqttUrl:
    """'mqtt://HOST[:PORT]' (default port 1883) or 'mqtts://HOST[:PORT]' (TLS, 8883)."""

    def bad(why: str = "") -> ConfigError:
        return ConfigError(f"{flag}: expected {URL_FORM}, got {text!r}{why}")

    parts = urlsplit(text.strip())
    if parts.scheme not in DEFAULT_PORTS or not parts.netloc:
        raise bad()
    if parts.username is not None or parts.password is not None:
        raise bad(" (give credentials with --mqtt-username and --mqtt-password)")
    if parts.path not in ("", "/") or parts.query or parts.fragment:
        raise bad(" (no path or query)")
    try:
        port = parts.port
    except ValueError:
        raise bad(" (the port must be an integer in 1..65535)") from None
    if port == 0:
        raise bad(" (the port must be an integer in 1..65535)")
    if not parts.hostname:
        raise bad(" (no host)")
    return MqttUrl(parts.hostname, port or DEFAULT_PORTS[parts.scheme], parts.scheme == "mqtts")


def check_swarm_id(swarm_id: str, flag: str = "--swarm-id") -> str:
    """A swarm id is one MQTT topic level: non-empty, no '/', '+', '#' or control characters."""
    if (
        not swarm_id
        or any(c in NOT_IN_A_LEVEL for c in swarm_id)
        or not swarm_id.isprintable()
        or len(swarm_id.encode()) > 128
    ):
        raise ConfigError(
            f"{flag}: must be one MQTT topic level (1..128 bytes, no '/', '+', '#' or control "
            f"characters), got {swarm_id!r}"
        )
    return swarm_id


@dataclass(frozen=True, slots=True)
class MqttSettings:
    """How to reach the broker and under which ``swarmd/<swarm_id>/`` topics to speak."""

    url: MqttUrl
    username: str | None = None
    password: str | None = None
    ca_file: Path | None = None  # CA certificates for TLS; None: the system's
    swarm_id: str = DEFAULT_SWARM_ID
    client_id: str | None = None  # None: one made up per bridge; two clients must not share one

    def __post_init__(self) -> None:
        check_swarm_id(self.swarm_id)
        if self.password is not None and self.username is None:
            raise ConfigError(
                f"--mqtt-password (or ${PASSWORD_ENV}): needs --mqtt-username; MQTT sends no "
                "password without a user name"
            )
        if self.ca_file is not None and not self.url.tls:
            raise ConfigError(f"--mqtt-ca: needs an mqtts:// URL, got {str(self.url)!r}")

    @classmethod
    def of(
        cls,
        url: str,
        *,
        username: str | None = None,
        password: str | None = None,
        ca_file: Path | None = None,
        swarm_id: str = DEFAULT_SWARM_ID,
        client_id: str | None = None,
    ) -> MqttSettings:
        """Settings from a URL string (for callers in code and tests)."""
        return cls(parse_mqtt_url(url), username, password, ca_file, swarm_id, client_id)

    @property
    def prefix(self) -> str:
        """The topic root of this swarm: 'swarmd/<swarm_id>'."""
        return f"swarmd/{self.swarm_id}"


def add_mqtt_options(parser: argparse.ArgumentParser, *, required: bool = False) -> None:
    """--mqtt URL and its companions, in an argument group of their own."""
    group = parser.add_argument_group("MQTT")
    group.add_argument(
        "--mqtt",
        metavar="URL",
        required=required,
        help=f"the broker, {URL_FORM} (TLS; default ports 1883, 8883)"
        + ("" if required else "; without it, no MQTT"),
    )
    group.add_argument("--mqtt-username", metavar="NAME", help="user name at the broker")
    group.add_argument(
        "--mqtt-password",
        metavar="TEXT",
        default=os.environ.get(PASSWORD_ENV),
        help=f"password at the broker; default from ${PASSWORD_ENV}, which keeps it out of argv",
    )
    group.add_argument(
        "--mqtt-ca", metavar="FILE", help="CA certificates (PEM) to check an mqtts:// broker by"
    )
    group.add_argument(
        "--swarm-id",
        metavar="ID",
        help=f"topics go under swarmd/ID/ (default {DEFAULT_SWARM_ID!r})",
    )


def mqtt_settings(args: argparse.Namespace) -> MqttSettings | None:
    """The settings of the options ``add_mqtt_options`` added; None without --mqtt."""
    if args.mqtt is None:
        given = [
            flag
            for flag, value in (
                ("--mqtt-username", args.mqtt_username),
                ("--mqtt-ca", args.mqtt_ca),
                ("--swarm-id", args.swarm_id),
            )
            if value is not None
        ]
        if given:
            raise ConfigError(f"{given[0]}: needs --mqtt URL")
        return None
    ca_file = None
    if args.mqtt_ca is not None:
        ca_file = Path(args.mqtt_ca)
        if not ca_file.is_file():
            raise ConfigError(f"--mqtt-ca: no such file: {args.mqtt_ca!r}")
    return MqttSettings(
        parse_mqtt_url(args.mqtt),
        username=args.mqtt_username,
        password=args.mqtt_password,
        ca_file=ca_file,
        swarm_id=DEFAULT_SWARM_ID if args.swarm_id is None else check_swarm_id(args.swarm_id),
    )
