"""The one door to aiomqtt: a session with the broker as ``async with connect(...) as conn``,
every aiomqtt error turned into a ``LinkError`` naming the broker."""

from __future__ import annotations

import uuid
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager, suppress
from typing import NamedTuple

import aiomqtt

from swarmd.errors import LinkError
from swarmd.mqtt.settings import MqttSettings

KEEPALIVE_S = 10  # a silently dead broker is noticed within 1.5 keepalives, and we by it
TIMEOUT_S = 10.0  # for the broker's answer to a connect, subscribe or QoS 1 publish


class Inbound(NamedTuple):
    """A message from the broker; ``retained`` if replayed from its retained store."""

    topic: str
    payload: bytes
    retained: bool


class Will(NamedTuple):
    """What the broker publishes (retained, QoS 1) if the connection is lost, not closed."""

    topic: str
    payload: bytes


class Connection:
    """An open session; every method raises ``LinkError`` once the session is broken."""

    def __init__(self, client: aiomqtt.Client, url: str) -> None:
        self._client = client
        self.url = url

    def _error(self, what: str, exc: aiomqtt.MqttError) -> LinkError:
        return LinkError(f"MQTT broker {self.url}: {what}: {exc}")

    async def publish(self, topic: str, payload: bytes, *, qos: int, retain: bool) -> None:
        """Send one message; QoS 1 waits for the broker's acknowledgement."""
        try:
            await self._client.publish(topic, payload, qos=qos, retain=retain)
        except aiomqtt.MqttError as exc:
            raise self._error(f"publishing to {topic}", exc) from None

    async def subscribe(self, *topics: str, qos: int = 1) -> None:
        try:
            await self._client.subscribe([(t, qos) for t in topics])
        except aiomqtt.MqttError as exc:
            raise self._error(f"subscribing to {', '.join(topics)}", exc) from None

    async def messages(self) -> AsyncIterator[Inbound]:
        """The subscribed messages as they come, until the session breaks (``LinkError``)."""
        try:
            async for msg in self._client.messages:
                payload = msg.payload if isinstance(msg.payload, bytes) else b""
                yield Inbound(msg.topic.value, payload, bool(msg.retain))
        except aiomqtt.MqttError as exc:
            raise self._error("connection lost", exc) from None


def client_id(settings: MqttSettings, role: str) -> str:
    """The settings' client id, or a new one that says who connects ('swarmd-daemon-<swarm>-<8
    hex>'); one per bridge, kept across its reconnects."""
    return settings.client_id or f"swarmd-{role}-{settings.swarm_id}-{uuid.uuid4().hex[:8]}"


@asynccontextmanager
async def connect(
    settings: MqttSettings, identifier: str, will: Will | None = None
) -> AsyncIterator[Connection]:
    """A session with the broker of ``settings`` as client ``identifier``, closed cleanly on
    exit. Reconnect with the same identifier: the broker then ends a stale session of ours at
    once (sending its will before our new "online") instead of at its keepalive timeout."""
    url = settings.url
    tls = aiomqtt.TLSParameters(ca_certs=str(settings.ca_file) if settings.ca_file else None)
    client = aiomqtt.Client(
        url.host,
        url.port,
        username=settings.username,
        password=settings.password,
        identifier=identifier,
        will=None if will is None else aiomqtt.Will(will.topic, will.payload, qos=1, retain=True),
        tls_params=tls if url.tls else None,
        keepalive=KEEPALIVE_S,
        timeout=TIMEOUT_S,
    )
    try:
        await client.__aenter__()
    except aiomqtt.MqttError as exc:
        raise LinkError(f"MQTT broker {url}: cannot connect: {exc}") from None
    # Leaving sends DISCONNECT (unless the session is already broken): the broker drops the will.
    try:
        yield Connection(client, str(url))
    except BaseException:
        with suppress(aiomqtt.MqttError):
            await client.__aexit__(None, None, None)
        raise
    try:
        await client.__aexit__(None, None, None)
    except aiomqtt.MqttError as exc:
        raise LinkError(f"MQTT broker {url}: closing: {exc}") from None
