"""A real mosquitto broker for the MQTT tests, started from its binary on a free loopback port
with a generated config file, and stopped (or restarted on the same port) at will.

Without the binary the tests skip with a loud reason; under CI (CI=true, which installs it) a
missing broker fails them instead, so that CI can never pass by skipping them.
"""

from __future__ import annotations

import asyncio
import contextlib
import getpass
import json
import os
import random
import shutil
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import aiomqtt
import pytest

HOST = "127.0.0.1"
START_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 10.0


def mosquitto_binary() -> str | None:
    """mosquitto on PATH, or where Debian puts it (/usr/sbin is not on every PATH)."""
    found = shutil.which("mosquitto")
    if found is not None:
        return found
    return "/usr/sbin/mosquitto" if os.access("/usr/sbin/mosquitto", os.X_OK) else None


def require_mosquitto() -> str:
    """The broker binary; skip loudly without it, but fail under CI."""
    binary = mosquitto_binary()
    if binary is None:
        why = (
            "MQTT BROKER MISSING: no mosquitto on PATH or at /usr/sbin/mosquitto; "
            "install it (apt-get install mosquitto) to run the MQTT integration tests"
        )
        if os.environ.get("CI") == "true":
            pytest.fail(f"{why} (CI=true: a missing broker is a failure, not a skip)")
        pytest.skip(why)
    return binary


def free_port() -> int:
    """A TCP port nothing listens on right now (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((HOST, 0))
        return int(sock.getsockname()[1])


def closed_port() -> int:
    """A TCP port nothing listens on, outside the kernel's ephemeral range, for a port that
    stays closed while clients try it: a connect to a closed port inside that range can be
    given that very port as its own source and connect to itself (TCP simultaneous open),
    which then holds the port and fails a later bind with "address already in use"."""
    try:
        low = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        low = 32768  # Linux's default
    rng = random.Random()
    for _ in range(200):
        port = rng.randrange(max(1024, low - 12000), low)
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            try:
                sock.bind((HOST, port))
            except OSError:
                continue
            return port
    return free_port()


def _accepts(port: int) -> bool:
    try:
        with socket.create_connection((HOST, port), timeout=0.5):
            return True
    except OSError:
        return False


@dataclass
class Broker:
    """A mosquitto process on HOST:port; ``users`` name -> password when authentication is on."""

    binary: str
    directory: Path
    port: int = field(default_factory=free_port)
    users: dict[str, str] = field(default_factory=dict)
    tls: bool = False  # a listener for mqtts:// only, its certificate self-signed (ca_file)
    process: subprocess.Popen[bytes] | None = None
    starts: int = 0

    @property
    def url(self) -> str:
        return f"{'mqtts' if self.tls else 'mqtt'}://{HOST}:{self.port}"

    @property
    def ca_file(self) -> Path:
        """The certificate to trust the TLS listener by (it is its own CA)."""
        return self.directory / "broker-cert.pem"

    @property
    def log_path(self) -> Path:
        return self.directory / "mosquitto.log"

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def _config(self) -> Path:
        lines = [
            f"listener {self.port} {HOST}",
            "persistence false",  # a restart loses the retained messages: the bridge resends
            "log_dest stderr",
            "log_type all",
            # Run as root (a CI container), mosquitto would switch to the user 'mosquitto',
            # who cannot read the password file in the test's private directory.
            f"user {getpass.getuser()}",
        ]
        if self.users:
            passwords = self.directory / "passwords"
            passwords.write_text("")
            for name, password in self.users.items():
                subprocess.run(
                    ["mosquitto_passwd", "-b", str(passwords), name, password],
                    check=True,
                    capture_output=True,
                    timeout=10,
                )
            lines += ["allow_anonymous false", f"password_file {passwords}"]
        else:
            lines.append("allow_anonymous true")
        if self.tls:
            key = self.directory / "broker-key.pem"
            if not self.ca_file.exists():
                subprocess.run(
                    ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
                     "-subj", f"/CN={HOST}", "-addext", f"subjectAltName=IP:{HOST}",
                     "-keyout", str(key), "-out", str(self.ca_file)],
                    check=True, capture_output=True, timeout=30,
                )  # fmt: skip
            lines += [f"certfile {self.ca_file}", f"keyfile {key}"]
        path = self.directory / "mosquitto.conf"
        path.write_text("\n".join(lines) + "\n")
        return path

    def start(self) -> None:
        """Start it (again, on the same port) and wait until it accepts connections."""
        assert self.process is None, "already running"
        config = self._config()
        log = self.log_path.open("ab")
        self.process = subprocess.Popen(
            [self.binary, "-c", str(config)], stdout=log, stderr=log, stdin=subprocess.DEVNULL
        )
        log.close()
        self.starts += 1
        end = time.monotonic() + START_TIMEOUT_S
        while not _accepts(self.port):
            if self.process.poll() is not None:
                self.process = None
                raise AssertionError(f"mosquitto exited at start:\n{self.log()}")
            if time.monotonic() > end:
                self.stop()
                raise AssertionError(f"mosquitto not listening after {START_TIMEOUT_S} s")
            time.sleep(0.05)

    def stop(self) -> None:
        """SIGTERM, then SIGKILL if it lingers; the port is free afterwards."""
        proc, self.process = self.process, None
        if proc is None:
            return
        proc.terminate()
        try:
            proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(STOP_TIMEOUT_S)


def _broker(
    tmp_path: Path, users: dict[str, str] | None = None, tls: bool = False
) -> Iterator[Broker]:
    broker = Broker(require_mosquitto(), tmp_path, users=dict(users or {}), tls=tls)
    broker.start()
    try:
        yield broker
    finally:
        broker.stop()


# The fixtures: import them by these names into a test module (`from tests.integration.mosquitto
# import mosquitto_fixture`); tests ask for them as `mosquitto`, `mosquitto_auth`, `stopped_broker`.


@pytest.fixture(name="mosquitto")
def mosquitto_fixture(tmp_path: Path) -> Iterator[Broker]:
    """An anonymous broker on a free loopback port, for one test."""
    yield from _broker(tmp_path)


USERS = {"swarm": "s3cret-pass"}


@pytest.fixture(name="mosquitto_auth")
def mosquitto_auth_fixture(tmp_path: Path) -> Iterator[Broker]:
    """A broker that lets in only the users of ``USERS`` (mosquitto_passwd -b)."""
    if shutil.which("mosquitto_passwd") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("mosquitto_passwd missing (CI=true: a failure, not a skip)")
        pytest.skip("MQTT PASSWORD TOOL MISSING: no mosquitto_passwd to make a password file")
    yield from _broker(tmp_path, USERS)


@pytest.fixture(name="mosquitto_tls")
def mosquitto_tls_fixture(tmp_path: Path) -> Iterator[Broker]:
    """A broker with a TLS listener only (mqtts://), its certificate made by openssl."""
    if shutil.which("openssl") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("openssl missing (CI=true: a failure, not a skip)")
        pytest.skip("OPENSSL MISSING: no openssl to make the broker's TLS certificate")
    yield from _broker(tmp_path, tls=True)


@pytest.fixture(name="stopped_broker")
def stopped_broker_fixture(tmp_path: Path) -> Iterator[Broker]:
    """A broker chosen (binary, port) but not started: the test starts it when it wants."""
    broker = Broker(require_mosquitto(), tmp_path)
    try:
        yield broker
    finally:
        broker.stop()


# Clients of the broker for the tests: an observer, a relay that can cut the line, a poller.

WAIT_S = 10.0  # the bound on every wait for the network


class Seen(NamedTuple):
    topic: str
    payload: bytes
    retained: bool

    def json(self) -> Any:
        return json.loads(self.payload)


class Watcher:
    """An MQTT client of its own (aiomqtt, not swarmd's code) recording what arrives on
    ``topic_filter``: ``async with Watcher(broker, "swarmd/x/#") as w: await w.until(...)``."""

    def __init__(self, broker: Broker, topic_filter: str, **client: Any) -> None:
        self.broker = broker
        self.filter = topic_filter
        self.client_options = client
        self.seen: list[Seen] = []
        self._arrived = asyncio.Event()
        self._stack = contextlib.AsyncExitStack()

    async def __aenter__(self) -> Watcher:
        client = aiomqtt.Client(HOST, self.broker.port, timeout=WAIT_S, **self.client_options)
        await self._stack.enter_async_context(client)
        await client.subscribe(self.filter, qos=1)
        task = asyncio.create_task(self._collect(client))
        self._stack.push_async_callback(_cancel, task)
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._stack.aclose()

    async def _collect(self, client: aiomqtt.Client) -> None:
        async for message in client.messages:
            payload = message.payload if isinstance(message.payload, bytes) else b""
            self.seen.append(Seen(message.topic.value, payload, bool(message.retain)))
            self._arrived.set()

    async def until(self, match: Callable[[Seen], bool], what: str = "") -> Seen:
        """The first message (seen so far or arriving within WAIT_S) that matches."""

        async def first() -> Seen:
            while True:
                for seen in self.seen:
                    if match(seen):
                        return seen
                self._arrived.clear()
                await self._arrived.wait()

        try:
            return await asyncio.wait_for(first(), WAIT_S)
        except TimeoutError:
            raise AssertionError(f"never seen: {what or match}; seen {self.seen}") from None

    def on(self, suffix_end: str) -> list[Seen]:
        """Everything seen on topics ending in ``suffix_end``."""
        return [s for s in self.seen if s.topic.endswith(suffix_end)]


async def _cancel(task: asyncio.Task[None]) -> None:
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError, aiomqtt.MqttError):
        await task


async def eventually(condition: Callable[[], bool], what: str) -> None:
    """Until ``condition()`` holds, for at most WAIT_S."""
    end = asyncio.get_running_loop().time() + WAIT_S
    while not condition():
        if asyncio.get_running_loop().time() > end:
            raise AssertionError(f"not within {WAIT_S} s: {what}")
        await asyncio.sleep(0.02)


class Relay:
    """A TCP relay from a port of its own to the broker, a wire the test controls: closed, the
    broker is unreachable (connections refused); ``cut()`` resets every connection through it,
    as a network failure does (the broker sees the client vanish and sends its last will);
    ``cut(broker_notices=False)`` resets only the client's side and leaves the broker's side
    open and silent, as a broken route does (the broker only notices at its keepalive)."""

    def __init__(self, broker: Broker) -> None:
        self.broker = broker
        self.port = closed_port()  # closed until open(): clients are refused meanwhile
        self._server: asyncio.Server | None = None
        self._links: list[_Link] = []
        self._stale: list[asyncio.StreamWriter] = []  # broker sides left open by a cut

    @property
    def url(self) -> str:
        return f"mqtt://{HOST}:{self.port}"

    async def open(self) -> None:
        self._server = await asyncio.start_server(self._accept, HOST, self.port)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()
            self._server = None
        await self.cut()
        for writer in self._stale:
            writer.transport.abort()
        self._stale.clear()

    async def cut(self, broker_notices: bool = True) -> None:
        links, self._links = self._links, []
        for link in links:
            for pipe in link.pipes:
                await _cancel(pipe)
            link.client.transport.abort()  # RST, no FIN: the peer learns it from the reset
            if broker_notices:
                link.broker.transport.abort()
            else:
                self._stale.append(link.broker)

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        up_reader, up_writer = await asyncio.open_connection(HOST, self.broker.port)
        pipes = (
            asyncio.create_task(_pipe(reader, up_writer)),
            asyncio.create_task(_pipe(up_reader, writer)),
        )
        self._links.append(_Link(writer, up_writer, pipes))


class _Link(NamedTuple):
    """One connection through the relay; holding the writers keeps them from being collected
    (and warned about) before they are closed."""

    client: asyncio.StreamWriter
    broker: asyncio.StreamWriter
    pipes: tuple[asyncio.Task[None], asyncio.Task[None]]


async def _pipe(source: asyncio.StreamReader, sink: asyncio.StreamWriter) -> None:
    """Copy one way; when one side ends, end the other."""
    with contextlib.suppress(ConnectionError, OSError):
        while data := await source.read(65536):
            sink.write(data)
            await sink.drain()
    sink.transport.abort()
