"""The MQTT bridge: the swarm's state out to the broker, uploads and commands in, without the
flight ever waiting on the broker.

``publish`` only queues (bounded; when full the oldest non-retained message is dropped and
counted); a background task owns the session: it connects with a last will of "offline" on
``status``, says "online", subscribes to ``mission`` and ``command``, sends the queue, and on
any broker error reconnects with exponential backoff. The newest retained message of every
topic (summary, mission/status) is kept and published again after a reconnect, so a broker
that restarted empty learns the state back; while disconnected only that newest one is kept.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import logging
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, NamedTuple

from swarmd.errors import CommandError, LinkError, MissionError
from swarmd.mission import Mission
from swarmd.mqtt.connection import Connection, Inbound, Will, client_id, connect
from swarmd.mqtt.inbound import Rejection, read_command, read_upload
from swarmd.mqtt.payloads import (
    Command,
    CommandName,
    CommandStatus,
    MissionState,
    MissionStatus,
    Outbound,
    SwarmStatus,
)
from swarmd.mqtt.settings import MqttSettings
from swarmd.mqtt.topics import COMMAND, MISSION, STATUS, route, topic_name

log = logging.getLogger(__name__)

QUEUE_SIZE = 1000
BACKOFF_S = (0.5, 10.0)  # first delay before reconnecting, doubled up to the second
CLOSE_TIMEOUT_S = 5.0  # to send what is queued and "offline" when closing
ACCEPTED_STATES = ("queued", "flying")  # what on_upload may answer
RETAINED = "sent retained: a replay of the broker's store never acts; send it without retain"
MAX_REPLAYS_ANSWERED = 1000  # distinct retained messages answered, at most (memory bound)

OnUpload = Callable[[str, Mission], str]
"""(upload id, mission) -> "queued" or "flying"; raise ``MissionError`` to reject it."""
OnCommand = Callable[[Command], None]
"""A command, validated; raise ``CommandError`` to refuse it (unknown vehicle, already held ...)."""

ONLINE = SwarmStatus("online").model_dump_json().encode()
OFFLINE = SwarmStatus("offline").model_dump_json().encode()


@dataclass(slots=True)
class BridgeCounts:
    """What the bridge did and refused, for metrics."""

    published: int = 0  # messages the broker took
    dropped: int = 0  # queued messages dropped because the queue was full
    unpublishable: int = 0  # payloads publish() could not route or serialise
    connects: int = 0  # sessions opened
    reconnects: int = 0  # sessions opened after the first
    connect_failures: int = 0  # attempts that did not open a session
    lost: int = 0  # sessions that broke
    accepted: int = 0  # uploads passed to on_upload
    rejected: int = 0  # uploads refused (bad payload, or on_upload refused it)
    duplicates: int = 0  # uploads of an id accepted before
    commands: int = 0  # good commands passed to on_command
    refused_commands: int = 0  # good commands on_command refused (CommandError)
    bad_commands: dict[str, int] = field(default_factory=dict)  # what was wrong -> how often
    ignored_retained: int = 0  # uploads and commands replayed from the broker's retained store
    callback_errors: int = 0  # on_upload or on_command raised


class _Out(NamedTuple):
    topic: str
    payload: bytes
    qos: int
    retain: bool


class MqttBridge:
    """``async with MqttBridge(settings, on_upload, on_command) as bridge:`` then
    ``bridge.publish(payload)`` from the event loop's thread; callbacks run in that loop."""

    def __init__(
        self,
        settings: MqttSettings,
        on_upload: OnUpload,
        on_command: OnCommand,
        *,
        queue_size: int = QUEUE_SIZE,
        backoff: tuple[float, float] = BACKOFF_S,
        close_timeout: float = CLOSE_TIMEOUT_S,
    ) -> None:
        self.settings = settings
        self.client_id = client_id(settings, "daemon")  # the same across reconnects
        self.on_upload = on_upload
        self.on_command = on_command
        self.queue_size = queue_size
        self.backoff = backoff
        self.close_timeout = close_timeout
        self.counts = BridgeCounts()
        self._queue: deque[_Out] = deque()
        self._retained: dict[str, _Out] = {}  # topic -> its newest retained message
        self._accepted: set[str] = set()  # upload ids passed on, each flown once
        self._logged: set[str] = set()
        self._replays: set[tuple[str, bytes]] = set()  # retained messages answered, by digest
        self._wake = asyncio.Event()
        self._connected = asyncio.Event()
        self._closing = asyncio.Event()
        self._delay = backoff[0]
        self._task: asyncio.Task[None] | None = None
        # Told every answer the bridge publishes (uploads' verdicts, commands' statuses), for
        # the daemon's other outlets; set by the daemon.
        self.answered: Callable[[Outbound], None] | None = None

    def topic(self, suffix: str) -> str:
        """'summary' -> 'swarmd/<swarm-id>/summary'."""
        return topic_name(self.settings.prefix, suffix)

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    async def wait_connected(self) -> None:
        """Until a session is open (bound it with a timeout)."""
        await self._connected.wait()

    def queued(self) -> list[tuple[str, bytes]]:
        """(topic, payload) of every message waiting to be sent, oldest first."""
        return [(m.topic, m.payload) for m in self._queue]

    def retained(self) -> dict[str, bytes]:
        """Topic -> the newest retained payload, as published again after a reconnect."""
        return {topic: m.payload for topic, m in self._retained.items()}

    # Outbound ---------------------------------------------------------------------------

    def publish(self, payload: Outbound) -> None:
        """Queue a payload for its topic. Never blocks, never raises."""
        try:
            suffix, topic = route(payload)
            data = payload.model_dump_json().encode()
        except Exception:  # the flight must not stop for a message
            self.counts.unpublishable += 1
            self._once(f"unpublishable {type(payload).__name__}", "cannot publish %r", payload)
            return
        self._put(_Out(self.topic(suffix), data, topic.qos, topic.retained))

    def set_mission_state(
        self, mission_id: str, state: MissionState, errors: Iterable[str] = ()
    ) -> None:
        """Publish a later state of an accepted upload (flying, done, aborted: with why) on
        mission/status."""
        self.publish(MissionStatus(id=mission_id, state=state, errors=tuple(errors)))

    def _put(self, out: _Out) -> None:
        if self._closing.is_set() and self._task is not None and self._task.done():
            return
        if out.retain:
            self._retained[out.topic] = out
            if not self._connected.is_set():
                return  # sent from _retained once connected
        if len(self._queue) >= self.queue_size:
            self._drop_oldest()
        self._queue.append(out)
        self._wake.set()

    def _drop_oldest(self) -> None:
        """Drop the oldest non-retained message (a retained one is kept in _retained anyway)."""
        for i, queued in enumerate(self._queue):
            if not queued.retain:
                del self._queue[i]
                break
        else:
            self._queue.popleft()
        self.counts.dropped += 1
        self._once("dropped", "MQTT queue full (%d): dropping the oldest", self.queue_size)

    # The session ------------------------------------------------------------------------

    async def _run(self) -> None:
        will = Will(self.topic(STATUS.suffix), OFFLINE)
        while not self._closing.is_set():
            try:
                async with connect(self.settings, self.client_id, will) as conn:
                    await self._session(conn)
                    await conn.publish(will.topic, OFFLINE, qos=1, retain=True)
            except LinkError as exc:
                self._lost(str(exc))
            except Exception:  # a bug here must not end MQTT for the rest of the flight
                log.exception("MQTT bridge failed; reconnecting")
                self._lost("internal error")
            else:
                return  # closed
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._closing.wait(), self._delay)
            self._delay = min(2 * self._delay, self.backoff[1])

    async def _session(self, conn: Connection) -> None:
        """Say online, subscribe, then send (retained state first) until closing."""
        await conn.publish(self.topic(STATUS.suffix), ONLINE, qos=1, retain=True)
        await conn.subscribe(self.topic(MISSION.suffix), self.topic(COMMAND.suffix))
        self.counts.connects += 1
        if self.counts.connects > 1:
            self.counts.reconnects += 1
            log.info("MQTT: connected again to %s", self.settings.url)
        self._delay = self.backoff[0]
        self._logged.discard("connect failed")
        pending = [m for m in self._queue if not m.retain]
        self._queue = deque([*self._retained.values(), *pending])
        self._connected.set()
        sender = asyncio.create_task(self._send(conn))
        receiver = asyncio.create_task(self._receive(conn))
        try:
            done, _ = await asyncio.wait((sender, receiver), return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in (sender, receiver):
                task.cancel()
            await asyncio.gather(sender, receiver, return_exceptions=True)
        for task in done:
            task.result()  # the LinkError that ended the session, if any

    def _lost(self, why: str) -> None:
        if self._connected.is_set():
            self._connected.clear()
            self.counts.lost += 1
            log.warning("MQTT: lost the broker (%s); reconnecting", why)
            self._queue = deque(m for m in self._queue if not m.retain)
        else:
            self.counts.connect_failures += 1
            self._once("connect failed", "MQTT: %s; retrying with backoff", why)

    async def _send(self, conn: Connection) -> None:
        """Send the queue in order; return once closing and empty."""
        while True:
            while self._queue:
                out = self._queue.popleft()  # at most once: a message that breaks it is gone
                await conn.publish(out.topic, out.payload, qos=out.qos, retain=out.retain)
                self.counts.published += 1
            if self._closing.is_set():
                return
            self._wake.clear()
            await self._wake.wait()

    # Inbound ----------------------------------------------------------------------------

    async def _receive(self, conn: Connection) -> None:
        async for message in conn.messages():
            self.handle(message)

    def handle(self, message: Inbound) -> None:
        """One message from the broker: an upload or a command, each answered."""
        if message.topic == self.topic(MISSION.suffix):
            answer, reject = self._upload, self._upload_rejected
        elif message.topic == self.topic(COMMAND.suffix):
            answer = self._command
            reject = self._command_rejected
        else:
            return
        if message.retained:
            self.counts.ignored_retained += 1
            self._once("retained", "ignored a retained message on %s: uploads and commands act "
                       "only when sent", message.topic)  # fmt: skip
            digest = (message.topic, hashlib.sha256(message.payload).digest())
            if digest not in self._replays and len(self._replays) < MAX_REPLAYS_ANSWERED:
                self._replays.add(digest)  # answered once, not at every reconnect's replay
                reject(RETAINED)
            return
        try:
            answer(message.payload)
        except Exception:  # a trust boundary: no payload may end the session unanswered
            self.counts.callback_errors += 1
            log.exception("handling a message on %s failed", message.topic)
            reject("swarmd could not read it (see its log)")

    def _status(self, mission_id: str | None, state: MissionState, errors: Iterable[str]) -> None:
        self._answer(MissionStatus(id=mission_id, state=state, errors=tuple(errors)))

    def _answer(self, payload: Outbound) -> None:
        self.publish(payload)
        if self.answered is not None:
            try:
                self.answered(payload)
            except Exception:  # another outlet's trouble is not the broker's
                self._once("answered", "passing an answer on failed: %r", payload)

    def _upload(self, payload: bytes) -> None:
        upload = read_upload(payload)
        if upload.id is not None and upload.id in self._accepted:  # whatever it holds now
            self.counts.duplicates += 1
            log.info("upload %s: uploaded before, flown once", upload.id)
            self._status(upload.id, "duplicate", ())
            return
        if isinstance(upload, Rejection):
            self._reject(upload.id, upload.problems)
            return
        try:
            state = self.on_upload(upload.id, upload.mission)
        except MissionError as exc:
            self._reject(upload.id, exc.problems)
            return
        except Exception:
            self.counts.callback_errors += 1
            log.exception("upload %s: on_upload failed", upload.id)
            self._reject(upload.id, ["swarmd could not take the mission (see its log)"])
            return
        if state not in ACCEPTED_STATES:
            self.counts.callback_errors += 1
            log.error("upload %s: on_upload answered %r, not queued or flying", upload.id, state)
            self._reject(upload.id, ["swarmd could not take the mission (see its log)"])
            return
        self._accepted.add(upload.id)
        self.counts.accepted += 1
        log.info("upload %s: %s", upload.id, state)
        self._status(upload.id, "flying" if state == "flying" else "queued", ())

    def _upload_rejected(self, why: str) -> None:
        self._reject(None, [f"upload: {why}"])

    def _reject(self, mission_id: str | None, problems: Iterable[str]) -> None:
        problems = list(problems)
        self.counts.rejected += 1
        log.warning("upload %s rejected: %s", mission_id or "(no id)", "; ".join(problems))
        self._status(mission_id, "rejected", problems)

    def _command(self, payload: bytes) -> None:
        command = read_command(payload)
        if isinstance(command, str):
            seen = self.counts.bad_commands.get(command, 0)
            self.counts.bad_commands[command] = seen + 1
            self._once(f"command {command}", "bad command on %s: %s (counted, logged once)",
                       self.topic(COMMAND.suffix), command)  # fmt: skip
            self._command_rejected(command)
            return
        self.counts.commands += 1
        log.info("command: %s", command.command)
        try:
            self.on_command(command)
        except CommandError as exc:
            self.counts.refused_commands += 1
            log.warning("command %s refused: %s", command.command, exc)
            self._command_rejected(str(exc), command)
            return
        except Exception:
            self.counts.callback_errors += 1
            log.exception("command %s: on_command failed", command.command)
            self._command_rejected("swarmd could not carry it out (see its log)", command)
            return
        self.publish(
            CommandStatus(
                command=command.command,
                state="accepted",
                sysid=command.sysid,
                network=command.network,
            )
        )

    def _command_rejected(self, why: str, command: Command | None = None) -> None:
        name: CommandName | None = None if command is None else command.command
        sysid, network = (None, None) if command is None else (command.sysid, command.network)
        error = f"command: {why}"
        self.publish(
            CommandStatus(command=name, state="rejected", error=error, sysid=sysid, network=network)
        )

    def _once(self, key: str, msg: str, *args: Any) -> None:
        if key not in self._logged:
            self._logged.add(key)
            log.warning(msg, *args)

    # Lifetime ---------------------------------------------------------------------------

    async def __aenter__(self) -> MqttBridge:
        self._task = asyncio.create_task(self._run(), name="mqtt-bridge")
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

    async def close(self) -> None:
        """Send what is queued and "offline", then disconnect; give up after close_timeout
        (the broker's last will says "offline" then)."""
        task = self._task
        if task is None:
            return
        self._closing.set()
        self._wake.set()
        try:
            done, _ = await asyncio.wait((task,), timeout=self.close_timeout)
        finally:
            if not task.done():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        if not done:
            log.warning(
                "MQTT: not closed within %g s; the last will says offline", self.close_timeout
            )
        elif not task.cancelled() and task.exception() is not None:
            log.error("MQTT bridge ended with %r", task.exception())
        self._connected.clear()
