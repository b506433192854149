"""docker-compose.yml's services run as local processes, as compose runs them but on 127.0.0.1
(no Docker here): mosquitto from its binary through deploy/mosquitto's entrypoint, config and
acl; swarmd and sim-autopilot with the compose file's own commands. Only what a container
changes is mapped: service names and 0.0.0.0 to 127.0.0.1, container ports to free ports,
container paths to the repository (what the image copies) and to temporary folders (volumes).

Without mosquitto these tests skip with a loud reason; under CI (CI=true), which installs it,
they fail instead."""

from __future__ import annotations

import contextlib
import getpass
import http.client
import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import threading
import time
import tomllib
import urllib.parse
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import paho.mqtt.client as mqtt
import pytest
from paho.mqtt.enums import CallbackAPIVersion

from swarmd import mavlink as mav
from swarmd.daemon.demo import free_ports
from swarmd.daemon.settings import mission_id_of
from swarmd.mission import load_mission
from swarmd.mqtt.payloads import Summary

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SCRIPTS: dict[str, str] = PYPROJECT["project"]["scripts"]  # console script -> module:function
LOOPBACK = "127.0.0.1"
SWARM = "compose-test"
MISSION_S = 240.0  # wall seconds for fig12-close at 10x (about 15 s here), with room for CI
Compose = Any  # the `compose` fixture of tests/conftest.py


def _mosquitto() -> str:
    """The broker binary; a loud skip without it, a failure under CI."""
    found = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    if os.access(found, os.X_OK):
        return found
    why = "MOSQUITTO MISSING: install it (apt-get install mosquitto) to run the compose services"
    if os.environ.get("CI") == "true":
        pytest.fail(f"{why}; CI=true, where .ci/run installs it, so this is a failure")
    pytest.skip(why)


def _free_tcp_port() -> int:
    with socket.socket() as sock:
        sock.bind((LOOPBACK, 0))
        return int(sock.getsockname()[1])


def _udp_bound(port: int) -> bool:
    """Whether some socket listens on UDP `port` (the compose healthcheck's /proc/net/udp)."""
    table = Path("/proc/net/udp").read_text().splitlines()[1:]
    return any(line.split()[1].endswith(f":{port:04X}") for line in table)


def _wait(what: str, ready: Any, proc: subprocess.Popen[bytes], timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None:
            raise AssertionError(f"{what}: exited with {proc.returncode} before it was ready")
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not ready within {timeout:g} s")
        time.sleep(0.05)


@dataclass
class Host:
    """Where the containers' names, ports and paths are on this machine."""

    services: set[str]
    ports: dict[tuple[str, int], int] = field(default_factory=dict)  # (service, port) -> port
    paths: dict[str, Path] = field(default_factory=dict)  # container path -> local path

    def address(self, service: str, host: str, port: int) -> tuple[str, int]:
        """A host and port as `service` names them, seen from this machine."""
        target = service if host == "0.0.0.0" else host
        if target not in self.services:
            return host, port  # outside the compose network (the test's ground station)
        key = (target, port)
        if key not in self.ports:
            self.ports[key] = free_ports(1, 23540 + 10 * len(self.ports))
        return LOOPBACK, self.ports[key]

    def path(self, text: str) -> str:
        for inside, local in self.paths.items():
            if text == inside or text.startswith(inside + "/"):
                return str(local) + text[len(inside) :]
        return text

    def arg(self, service: str, text: str) -> str:
        def address(match: re.Match[str]) -> str:
            host, port = self.address(service, match["host"], int(match["port"]))
            return f"{match['scheme']}{host}:{port}"

        text = re.sub(
            r"^(?P<scheme>udp:|mqtt://|)(?P<host>[^:/]+):(?P<port>\d+)$", address, text
        )  # a bare HOST:PORT too (the console's --web)
        return self.path(text)

    def argv(self, service: str, argv: list[str]) -> list[str]:
        """The container's argv here: a console script from this environment's bin."""
        head = argv[0]
        if head in SCRIPTS:
            head = shutil.which(head, path=str(Path(sys.executable).parent)) or head
        return [head, *(self.arg(service, a) for a in argv[1:])]


def _environment(spec: dict[str, Any], passed: set[str]) -> dict[str, str]:
    """This process's environment with the service's on top; the pass-through entries unset."""
    env = {k: v for k, v in os.environ.items() if k not in passed}
    env.update({k: str(v) for k, v in spec.get("environment", {}).items() if v is not None})
    return env


@contextlib.contextmanager
def _process(argv: list[str], env: dict[str, str], log: Path) -> Iterator[subprocess.Popen[bytes]]:
    with log.open("wb") as out:
        proc = subprocess.Popen(argv, env=env, stdout=out, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@contextlib.contextmanager
def _broker(compose: Compose, resolved: dict[str, Any], host: Host, tmp: Path) -> Iterator[int]:
    """The mosquitto service: its entrypoint writes the password file, then the broker runs
    deploy/mosquitto's config with its port and paths mapped here; yields the port."""
    spec = resolved["services"]["mosquitto"]
    config = tmp / "mosquitto-config"
    shutil.copytree(ROOT / "deploy" / "mosquitto", config)
    host.paths["/mosquitto/config"] = config  # the bind mount of deploy/mosquitto
    host.paths["/mosquitto/data"] = tmp / "mosquitto-data"  # the volume
    host.paths["/mosquitto/secrets"] = tmp / "mosquitto-secrets"  # in the container's own fs
    assert {entry.split(":")[1] for entry in spec["volumes"]} == {
        "/mosquitto/config",
        "/mosquitto/data",
    }
    port = _free_tcp_port()
    lines = []
    for line in (config / "mosquitto.conf").read_text().splitlines():
        key, _, value = line.partition(" ")
        if key == "listener":
            host.ports[("mosquitto", int(value))] = port
            lines.append(f"listener {port} {LOOPBACK}")
        elif key in ("password_file", "acl_file", "persistence_location"):
            assert host.path(value) != value, f"{value}: no local place for it"
            lines.append(f"{key} {host.path(value)}")
        else:
            lines.append(line)
    # Started as root, mosquitto would drop to its own user, which cannot read pytest's tmp.
    lines.append(f"user {getpass.getuser()}")
    (config / "mosquitto.conf").write_text("\n".join(lines) + "\n")
    (tmp / "mosquitto-data").mkdir(exist_ok=True)

    argv = compose.argv(resolved, "mosquitto")
    assert argv[:3] == ["/bin/sh", "/mosquitto/config/entrypoint.sh", "mosquitto"]
    argv = [argv[0], host.path(argv[1]), _mosquitto(), *map(host.path, argv[3:])]
    env = _environment(spec, compose.passed_through())
    (password_file,) = (line.split()[1] for line in lines if line.startswith("password_file"))
    env["MOSQUITTO_PASSWORD_FILE"] = password_file
    with _process(argv, env, tmp / "mosquitto.log") as proc:
        # The healthcheck's test: the swarmd user logs in.
        _wait("mosquitto", lambda: _login("swarmd", env["MQTT_SWARMD_PASSWORD"], port), proc)
        yield port


class Subscriber:
    """An MQTT client on the broker (MQTT 5, for its reason codes), keeping what it hears."""

    def __init__(self, user: str | None, password: str | None, port: int) -> None:
        self.client = mqtt.Client(CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
        if user is not None:
            self.client.username_pw_set(user, password)
        self.connected = threading.Event()
        self.reason: Any = None
        self.messages: list[tuple[str, bytes, bool]] = []
        self.acks: dict[int, Any] = {}
        self.client.on_connect = self._on_connect
        self.client.on_message = self._on_message
        self.client.on_publish = self._on_publish
        self.client.connect(LOOPBACK, port)
        self.client.loop_start()
        self.connected.wait(5.0)

    def _on_connect(self, _c: Any, _u: Any, _flags: Any, reason: Any, _props: Any) -> None:
        self.reason = reason
        self.connected.set()

    def _on_message(self, _c: Any, _u: Any, msg: mqtt.MQTTMessage) -> None:
        self.messages.append((msg.topic, msg.payload, bool(msg.retain)))

    def _on_publish(self, _c: Any, _u: Any, mid: int, reason: Any, _props: Any) -> None:
        self.acks[mid] = reason

    @property
    def accepted(self) -> bool:
        return self.reason is not None and not self.reason.is_failure

    def subscribe(self, topic: str) -> None:
        self.client.subscribe(topic, qos=1)

    def publish(self, topic: str, payload: bytes) -> str:
        """Publish at QoS 1; the broker's PUBACK reason ('Success', 'Not authorized')."""
        info = self.client.publish(topic, payload, qos=1)
        info.wait_for_publish(5.0)
        end = time.monotonic() + 5.0
        while info.mid not in self.acks and time.monotonic() < end:
            time.sleep(0.01)
        return str(self.acks[info.mid])

    def topics(self) -> set[str]:
        return {topic for topic, _, _ in self.messages}

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()


def _login(user: str | None, password: str | None, port: int) -> bool:
    with contextlib.suppress(OSError):
        client = Subscriber(user, password, port)
        client.close()
        return client.accepted
    return False


class Station:
    """A ground station's UDP socket (where QGroundControl listens), collecting datagrams."""

    def __init__(self) -> None:
        self.port = free_ports(1, 24550)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind((LOOPBACK, self.port))
        self.sock.settimeout(0.2)
        self.datagrams: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            with contextlib.suppress(TimeoutError):
                self.datagrams.append(self.sock.recv(65536))

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()

    def heartbeats(self) -> set[int]:
        """System ids of the autopilots (component 1) whose heartbeats arrived."""
        codec = mav.Codec(255, 190)
        return {
            msg.get_srcSystem()
            for data in self.datagrams
            for msg in codec.parse(data).messages
            if msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1
        }

    def signed(self) -> bool:
        """Whether every frame that arrived carried a MAVLink 2 signature (incompat flag 1)."""
        frames = [msg for data in self.datagrams for msg in mav.Codec(0, 0).parse(data).messages]
        return bool(frames) and all(mav.frame_bytes(m)[2] & 1 for m in frames)


UPLOAD_ID = "again-1"


def _state(operator: Subscriber, mission_id: str) -> str | None:
    """The newest mission/status state the operator heard for `mission_id`."""
    states = [
        json.loads(payload)["state"]
        for topic, payload, _ in operator.messages
        if topic == f"swarmd/{SWARM}/mission/status" and json.loads(payload)["id"] == mission_id
    ]
    return states[-1] if states else None


def _upload(port: int, password: str, tmp: Path) -> subprocess.CompletedProcess[str]:
    """`swarmd upload` of fig12-close as the operator, from this machine."""
    argv = [
        shutil.which("swarmd", path=str(Path(sys.executable).parent)) or "swarmd",
        "upload", str(ROOT / "missions" / "fig12-close.json"), "--id", UPLOAD_ID,
        "--mqtt", f"mqtt://{LOOPBACK}:{port}", "--mqtt-username", "operator",
        "--swarm-id", SWARM,
    ]  # fmt: skip
    env = {**os.environ, "SWARMD_MQTT_PASSWORD": password}
    return subprocess.run(
        argv, env=env, capture_output=True, text=True, timeout=60, check=False, cwd=tmp
    )


def _console(port: int, password: str) -> bool:
    """Whether the console on 127.0.0.1:port sends a stranger to /login and signs the
    operator in (False while it is not up yet)."""
    try:
        conn = http.client.HTTPConnection(LOOPBACK, port, timeout=2)
        conn.request("GET", "/")
        stranger = conn.getresponse()
        stranger.read()
        body = urllib.parse.urlencode({"user": "operator", "password": password})
        kind = {"content-type": "application/x-www-form-urlencoded"}
        conn.request("POST", "/login", body=body, headers=kind)
        operator = conn.getresponse()
        operator.read()
        conn.close()
    except OSError:
        return False
    return (stranger.status, stranger.getheader("location")) == (303, "/login") and (
        operator.status == 303 and "swarmd_console=" in (operator.getheader("set-cookie") or "")
    )


def _env(compose: Compose, **settings: str) -> dict[str, str]:
    """The variables compose would read from .env: fresh passwords, then `settings`."""
    env = {name: secrets.token_urlsafe(12) for name in compose.placeholders()}
    env.update(settings)
    return env


def test_compose_services_fly_the_mission_and_report_over_mqtt(
    compose: Compose, tmp_path: Path
) -> None:
    _mosquitto()
    station = Station()
    env = _env(
        compose,
        SWARMD_MISSION="fig12-close.json",
        SWARMD_TIME_SCALE="10",
        SWARMD_SWARM_ID=SWARM,
        GCS_HOST=LOOPBACK,
        GCS_PORT=str(station.port),
    )
    resolved = compose.resolved(env)
    services = resolved["services"]
    host = Host(set(services))
    # What the image copies (missions/ at /app/missions) and the volumes, here.
    host.paths["/app/missions"] = ROOT / "missions"
    host.paths["/data"] = tmp_path / "swarmd-out"
    passed = compose.passed_through()
    first = mission_id_of(load_mission(ROOT / "missions" / "fig12-close.json"))
    try:
        with _broker(compose, resolved, host, tmp_path) as port:
            operator = Subscriber("operator", env["MQTT_OPERATOR_PASSWORD"], port)
            assert operator.accepted
            operator.subscribe(f"swarmd/{SWARM}/#")
            swarmd_argv = host.argv("swarmd", compose.argv(resolved, "swarmd"))
            fleet_argv = host.argv("fleet", compose.argv(resolved, "fleet"))
            swarmd_env = _environment(services["swarmd"], passed)
            fleet_env = _environment(services["fleet"], passed)
            listen = host.ports[("swarmd", 14540)]
            # depends_on: swarmd starts after the fleet, so `down` stops it first.
            with (
                _process(fleet_argv, fleet_env, tmp_path / "fleet.log") as fleet,
                _process(swarmd_argv, swarmd_env, tmp_path / "swarmd.log") as swarmd,
            ):
                _wait("swarmd", lambda: _udp_bound(listen), swarmd)
                web = host.ports[("swarmd", 8080)]
                password = env["CONSOLE_OPERATOR_PASSWORD"]
                _wait("the console", lambda: _console(web, password), swarmd)
                # swarmd serves: once the default mission is done, the operator uploads
                # the next (the command the compose file's comment gives) and it flies.
                _wait("the first mission", lambda: _state(operator, first) == "done",
                      swarmd, MISSION_S)  # fmt: skip
                upload = _upload(port, env["MQTT_OPERATOR_PASSWORD"], tmp_path)
                _wait("the upload", lambda: _state(operator, UPLOAD_ID) == "done",
                      swarmd, MISSION_S)  # fmt: skip
                swarmd.terminate()  # docker compose down: swarmd first
                code = swarmd.wait(timeout=30)
                fleet_up = fleet.poll() is None  # what it held is still there
            time.sleep(0.5)  # the last retained messages
            operator.close()
    finally:
        station.close()
    log = (tmp_path / "swarmd.log").read_text()
    assert code == 0, log
    assert fleet_up
    assert upload.returncode == 0, upload.stdout + upload.stderr
    assert upload.stdout.startswith((f"flying: {UPLOAD_ID}", f"queued: {UPLOAD_ID}"))
    out = tmp_path / "swarmd-out" / SWARM
    metrics = json.loads((out / first / "metrics.json").read_text())
    assert metrics["ended"] == "gathered on the target", log
    assert metrics["vehicles_flown"] == 4
    assert metrics["survivors"] == 4
    again = json.loads((out / UPLOAD_ID / "metrics.json").read_text())
    assert again["mission"] == "fig12-close"
    assert again["ended"] == "gathered on the target", log
    assert (out / "flight.tlog").stat().st_size > 0
    # swarmd forwarded every vehicle to the ground station of --gcs.
    assert station.heartbeats() == {1, 2, 3, 4}
    assert station.signed()  # signing is on in compose: every frame of the fleet is signed
    assert metrics["telemetry"]["bad_signatures"] == 0
    # The operator, logged in on the broker's port, heard the swarm's summary while it flew.
    summaries = [
        Summary.model_validate_json(payload)
        for topic, payload, _ in operator.messages
        if topic == f"swarmd/{SWARM}/summary"
    ]
    assert summaries, f"the operator heard only {sorted(operator.topics())}"
    assert any(s.mission_state == "flying" and s.fleet == 4 for s in summaries)


def test_the_broker_takes_only_its_users_each_on_its_own_topics(
    compose: Compose, tmp_path: Path
) -> None:
    _mosquitto()
    env = _env(compose)
    resolved = compose.resolved(env)
    host = Host(set(resolved["services"]))
    with _broker(compose, resolved, host, tmp_path) as port:
        assert not _login(None, None, port)  # allow_anonymous false
        assert not _login("operator", env["MQTT_SWARMD_PASSWORD"], port)
        assert not _login("someone", env["MQTT_OPERATOR_PASSWORD"], port)
        daemon = Subscriber("swarmd", env["MQTT_SWARMD_PASSWORD"], port)
        operator = Subscriber("operator", env["MQTT_OPERATOR_PASSWORD"], port)
        try:
            daemon.subscribe("swarmd/#")
            operator.subscribe("swarmd/#")
            time.sleep(0.3)
            assert daemon.publish("swarmd/s1/summary", b"{}") == "Success"
            assert daemon.publish("swarmd/s1/mission/status", b"{}") == "Success"
            assert operator.publish("swarmd/s1/mission", b"{}") == "Success"
            assert operator.publish("swarmd/s1/command", b"{}") == "Success"
            assert operator.publish("swarmd/s1/summary", b"forged") == "Not authorized"
            assert operator.publish("swarmd/s1/status", b"offline") == "Not authorized"
            assert operator.publish("elsewhere", b"{}") == "Not authorized"
            assert daemon.publish("elsewhere", b"{}") == "Not authorized"
            time.sleep(0.3)
            heard = {"swarmd/s1/summary", "swarmd/s1/mission/status"}
            heard |= {"swarmd/s1/mission", "swarmd/s1/command"}
            assert daemon.topics() == heard
            assert operator.topics() == heard
            assert b"forged" not in [payload for _, payload, _ in daemon.messages]
        finally:
            daemon.close()
            operator.close()
