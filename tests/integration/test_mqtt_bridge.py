"""The MQTT bridge against a real mosquitto: online/offline and the last will, a broker that is
down, cut off or restarted, uploads and commands. Every wait is bounded (mosquitto.WAIT_S)."""

from __future__ import annotations

import asyncio
import gc
import json
import sys
from collections.abc import Coroutine
from typing import Any

import aiomqtt
import pytest

from swarmd.errors import MissionError
from swarmd.mission import Mission, mission_from_data
from swarmd.mqtt.bridge import MqttBridge
from swarmd.mqtt.payloads import Command, CommandName, Event, Summary, VehicleState
from swarmd.mqtt.settings import MqttSettings
from tests.integration.mosquitto import (
    USERS,
    WAIT_S,
    Broker,
    Relay,
    Seen,
    Watcher,
    eventually,
    mosquitto_auth_fixture,  # noqa: F401 (fixtures)
    mosquitto_fixture,  # noqa: F401
    mosquitto_tls_fixture,  # noqa: F401
    stopped_broker_fixture,  # noqa: F401
)

pytestmark = pytest.mark.integration

TINY: dict[str, Any] = {
    "name": "tiny",
    "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 90]]}},
}
FAST = (0.05, 0.2)  # reconnect backoff for the tests (the default is 0.5 s doubling to 10 s)
ONLINE, OFFLINE = b'"online"', b'"offline"'


def run(scenario: Coroutine[Any, Any, None]) -> None:
    asyncio.run(asyncio.wait_for(scenario, 6 * WAIT_S))


class Daemon:
    """A fake daemon behind the bridge."""

    def __init__(self) -> None:
        self.uploads: list[tuple[str, Mission]] = []
        self.commands: list[CommandName] = []

    def on_upload(self, upload_id: str, mission: Mission) -> str:
        self.uploads.append((upload_id, mission))
        return "queued"

    def on_command(self, command: Command) -> None:
        self.commands.append(command.command)


def bridge(url: str, swarm_id: str, daemon: Daemon | None = None, **options: Any) -> MqttBridge:
    d = daemon or Daemon()
    settings = MqttSettings.of(
        url,
        swarm_id=swarm_id,
        **{k: options.pop(k) for k in ("username", "password", "ca_file") if k in options},
    )
    return MqttBridge(settings, d.on_upload, d.on_command, backoff=FAST, **options)


def summary(t: float) -> Summary:
    return Summary(t=t, mission_id="m-1", mission_state="flying", modes={"foraging": 4},
                   clusters=1, survivors=4, fleet=4, centroid=(1.0, 2.0))  # fmt: skip


def event(i: int) -> Event:
    return Event(kind="mode_change", t=float(i), vehicle=0, detail=str(i))


def is_(topic_end: str, payload: bytes | None = None, retained: bool | None = None) -> Any:
    def match(s: Seen) -> bool:
        return (
            s.topic.endswith(topic_end)
            and (payload is None or s.payload == payload)
            and (retained is None or s.retained == retained)
        )

    return match


def test_online_while_connected_offline_once_closed(mosquitto: Broker) -> None:
    async def scenario() -> None:
        async with Watcher(mosquitto, "swarmd/life/status") as w:
            async with bridge(mosquitto.url, "life") as b:
                await w.until(is_("status", ONLINE), "online")
                assert b.connected
            await w.until(is_("status", OFFLINE), "offline when closed")
        async with Watcher(mosquitto, "swarmd/life/status") as later:  # retained for latecomers
            await later.until(is_("status", OFFLINE, retained=True), "retained offline")

    run(scenario())


WILL_SCRIPT = """
import asyncio, sys
from swarmd.mqtt.bridge import MqttBridge
from swarmd.mqtt.settings import MqttSettings

async def main():
    settings = MqttSettings.of(sys.argv[1], swarm_id="will")
    async with MqttBridge(settings, lambda i, m: "queued", lambda c: None) as bridge:
        await asyncio.wait_for(bridge.wait_connected(), 10)
        print("connected", flush=True)
        await asyncio.sleep(3600)

asyncio.run(main())
"""


def test_the_last_will_says_offline_when_swarmd_dies(mosquitto: Broker) -> None:
    async def scenario() -> None:
        async with Watcher(mosquitto, "swarmd/will/status") as w:
            proc = await asyncio.create_subprocess_exec(
                sys.executable, "-c", WILL_SCRIPT, mosquitto.url, stdout=asyncio.subprocess.PIPE
            )
            try:
                assert proc.stdout is not None
                line = await asyncio.wait_for(proc.stdout.readline(), 3 * WAIT_S)
                assert line == b"connected\n"
                await w.until(is_("status", ONLINE), "online")
                proc.kill()  # no chance to say goodbye: only the broker's will speaks
                await asyncio.wait_for(proc.wait(), WAIT_S)
                await w.until(is_("status", OFFLINE), "offline from the last will")
            finally:
                if proc.returncode is None:
                    proc.kill()
                    await proc.wait()

    run(scenario())


def test_a_cut_line_fires_the_will_and_the_bridge_comes_back(mosquitto: Broker) -> None:
    async def scenario() -> None:
        relay = Relay(mosquitto)
        await relay.open()
        try:
            async with Watcher(mosquitto, "swarmd/cut/status") as w, bridge(relay.url, "cut") as b:
                await w.until(is_("status", ONLINE), "online")
                await relay.cut()
                await w.until(is_("status", OFFLINE), "offline from the last will")
                await eventually(lambda: b.counts.reconnects == 1, "reconnected")
                assert b.counts.lost == 1
                await eventually(lambda: w.on("status")[-1].payload == ONLINE, "online again")
        finally:
            await relay.close()

    run(scenario())


def test_after_a_silent_cut_the_stale_session_is_replaced_at_once(mosquitto: Broker) -> None:
    """The broker still holds the old connection (it has not noticed the cut): the bridge comes
    back under the same client id, so the broker ends the stale session (its will first) instead
    of leaving it to say "offline" at its keepalive timeout, over our new "online"."""

    async def scenario() -> None:
        relay = Relay(mosquitto)
        await relay.open()
        try:
            async with (
                Watcher(mosquitto, "swarmd/stale/status") as w,
                bridge(relay.url, "stale") as b,
            ):
                await w.until(is_("status", ONLINE), "online")
                await relay.cut(broker_notices=False)
                await eventually(lambda: b.counts.reconnects == 1, "reconnected")
                await eventually(
                    lambda: [s.payload for s in w.on("status")] == [ONLINE, OFFLINE, ONLINE],
                    "the stale session's will, then online again",
                )
            assert "already connected, closing old connection" in mosquitto.log()
        finally:
            await relay.close()

    run(scenario())


def test_publish_never_blocks_with_the_broker_down(stopped_broker: Broker) -> None:
    async def scenario() -> None:
        async with bridge(stopped_broker.url, "down", queue_size=100) as b:
            for i in range(250):  # synchronous: it returns at once, there is nothing to await
                b.publish(event(i))
                b.publish(summary(float(i)))
            assert b.counts.dropped == 150
            assert [json.loads(p)["detail"] for _, p in b.queued()] == [
                str(i) for i in range(150, 250)
            ]
            await eventually(lambda: b.counts.connect_failures >= 3, "retrying in the background")
            assert not b.connected
            await asyncio.to_thread(stopped_broker.start)
            await asyncio.wait_for(b.wait_connected(), WAIT_S)
            await eventually(lambda: b.queued() == [], "queue sent")
            async with Watcher(stopped_broker, "swarmd/down/summary") as w:
                seen = await w.until(is_("summary", retained=True), "the newest summary")
                assert seen.json()["t"] == 249.0

    run(scenario())


def test_what_was_queued_while_unreachable_arrives_oldest_dropped(mosquitto: Broker) -> None:
    async def scenario() -> None:
        relay = Relay(mosquitto)  # closed: the broker is unreachable for the bridge
        try:
            async with (
                Watcher(mosquitto, "swarmd/queue/#") as w,
                bridge(relay.url, "queue", queue_size=50) as b,
            ):
                for i in range(80):
                    b.publish(event(i))
                await eventually(lambda: b.counts.connect_failures >= 2, "refused")
                await relay.open()
                await w.until(is_("events", b'{"kind":"mode_change","t":79.0,"vehicle":0,'
                                  b'"sysid":null,"network":null,"detail":"79"}'),
                              "the last event")  # fmt: skip
                details = [s.json()["detail"] for s in w.on("events")]
                assert details == [str(i) for i in range(30, 80)]  # in order, oldest 30 dropped
                assert b.counts.dropped == 30
        finally:
            await relay.close()

    run(scenario())


def test_sending_a_long_queue_lets_the_flight_run_in_between(mosquitto: Broker) -> None:
    """Each publish, QoS 0 included, waits for the socket's write callback: the loop runs
    between messages instead of once the whole queue is written."""

    async def scenario() -> None:
        async with bridge(mosquitto.url, "busy") as b:
            await asyncio.wait_for(b.wait_connected(), WAIT_S)
            seen: list[int] = []

            async def guidance() -> None:  # another task of the loop, as the daemon's tick is
                while True:
                    seen.append(len(b.queued()))
                    await asyncio.sleep(0)

            tick = asyncio.create_task(guidance())
            for i in range(500):
                b.publish(_vehicle(i))
            await eventually(lambda: b.counts.published == 500, "all sent")
            tick.cancel()
            assert any(0 < n < 500 for n in seen), "the loop ran only before or after the queue"

    run(scenario())


def _vehicle(index: int) -> VehicleState:
    return VehicleState(t=1.0, index=index, sysid=1, network=0, x=0.0, y=0.0, heading=0.0,
                        alt=10.0, mode="foraging", cluster=0, in_network=True)  # fmt: skip


def test_reconnects_after_a_broker_restart_and_republishes_retained_state(
    mosquitto: Broker,
) -> None:
    async def scenario() -> None:
        async with bridge(mosquitto.url, "restart") as b:
            await asyncio.wait_for(b.wait_connected(), WAIT_S)
            b.publish(summary(1.0))
            b.set_mission_state("m-1", "flying")
            await eventually(lambda: b.counts.published == 2, "published")
            await asyncio.to_thread(mosquitto.stop)  # no persistence: it forgets everything
            await eventually(lambda: not b.connected, "noticed the broker is gone")
            b.publish(summary(2.0))  # the state moves on while the broker is down
            b.publish(event(1))
            await asyncio.to_thread(mosquitto.start)  # the same port
            await eventually(lambda: b.counts.reconnects == 1, "reconnected")
            assert b.counts.lost == 1
            # Sent again: the newest summary and mission/status, then the event queued meanwhile.
            await eventually(lambda: b.counts.published == 2 + 3, "state published again")
            async with Watcher(mosquitto, "swarmd/restart/#") as w:
                await w.until(is_("status", ONLINE, retained=True), "online, retained")
                s = await w.until(is_("summary", retained=True), "summary, retained")
                assert s.json()["t"] == 2.0
                m = await w.until(is_("mission/status", retained=True), "mission/status")
                assert m.json() == {"id": "m-1", "state": "flying", "errors": []}
            assert mosquitto.starts == 2

    run(scenario())


def test_uploads_accepted_rejected_duplicate(mosquitto: Broker) -> None:
    daemon = Daemon()

    async def scenario() -> None:
        async with (
            Watcher(mosquitto, "swarmd/up/mission/status") as w,
            bridge(mosquitto.url, "up", daemon) as b,
        ):
            await asyncio.wait_for(b.wait_connected(), WAIT_S)

            async def send(payload: bytes) -> dict[str, Any]:
                count = len(w.seen)
                await publish(mosquitto, "swarmd/up/mission", payload)
                await eventually(lambda: len(w.seen) > count, "a verdict")
                return w.seen[-1].json()  # type: ignore[no-any-return]

            good = json.dumps({"id": "tiny-1", "mission": TINY}).encode()
            assert await send(good) == {"id": "tiny-1", "state": "queued", "errors": []}
            assert await send(good) == {"id": "tiny-1", "state": "duplicate", "errors": []}
            bad = {"id": "bad-1", "mission": {**TINY, "dt": 2, "fleet": {"count": 0}}}
            verdict = await send(json.dumps(bad).encode())
            assert verdict["state"] == "rejected"
            assert verdict["errors"] == local_problems(bad["mission"])
            assert verdict["errors"][1:] == [
                "fleet.count: must be >= 1, got 0",
                "fleet: required key 'layout' is missing",
            ]
            verdict = await send(b"{not json")
            assert verdict["id"] is None
            assert verdict["errors"][0].startswith("upload: not valid JSON")
            assert [i for i, _ in daemon.uploads] == ["tiny-1"]  # flown once, nothing else
            assert (b.counts.accepted, b.counts.duplicates, b.counts.rejected) == (1, 1, 2)

    run(scenario())


async def publish(broker: Broker, topic: str, payload: bytes, retain: bool = False) -> None:
    """One message from a client of its own."""
    async with aiomqtt.Client("127.0.0.1", broker.port, timeout=WAIT_S) as client:
        await client.publish(topic, payload, qos=1, retain=retain)


def local_problems(mission: object) -> list[str]:
    """What `swarmd mission validate` says of a mission."""
    with pytest.raises(MissionError) as info:
        mission_from_data(mission)
    return info.value.problems


def test_commands_good_bad_and_retained(mosquitto: Broker) -> None:
    """Every message on command gets an answer on command/status (issue 11): the retained
    abort (which never acts), the good ones and the malformed ones, in order."""
    daemon = Daemon()

    async def scenario() -> None:
        # A command left retained on the broker must not act when swarmd (re)connects.
        await publish(mosquitto, "swarmd/cmd/command", b'{"command": "abort"}', retain=True)
        async with (
            Watcher(mosquitto, "swarmd/cmd/command/status") as w,
            bridge(mosquitto.url, "cmd", daemon) as b,
        ):
            await asyncio.wait_for(b.wait_connected(), WAIT_S)
            await eventually(lambda: b.counts.ignored_retained == 1, "retained abort ignored")
            for payload in (b'{"command": "hold"}', b"hold", b'{"command": "land"}',
                            b'{"command": "resume"}'):  # fmt: skip
                await publish(mosquitto, "swarmd/cmd/command", payload)
            await eventually(lambda: b.counts.commands == 2, "two good commands")
            await eventually(lambda: sum(b.counts.bad_commands.values()) == 2, "two bad")
            await eventually(lambda: len(w.seen) == 5, "five answers")
        assert daemon.commands == ["hold", "resume"]
        answers = [(m.json()["command"], m.json()["state"]) for m in w.seen]
        assert answers == [(None, "rejected"), ("hold", "accepted"), (None, "rejected"),
                           (None, "rejected"), ("resume", "accepted")]  # fmt: skip
        assert w.seen[0].json()["error"].startswith("command: sent retained")

    run(scenario())


def test_a_100000_deep_upload_is_rejected_and_the_session_goes_on(mosquitto: Broker) -> None:
    """Issue 11: a 100,000-deep JSON upload raised RecursionError in the bridge, which
    reconnected, and the upload got no verdict. Now it is rejected, the session stays up, and
    the next upload is taken."""
    daemon = Daemon()

    async def scenario() -> None:
        async with (
            Watcher(mosquitto, "swarmd/deep/mission/status") as w,
            bridge(mosquitto.url, "deep", daemon) as b,
        ):
            await asyncio.wait_for(b.wait_connected(), WAIT_S)
            deep = b'{"id": "deep", "mission": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
            await publish(mosquitto, "swarmd/deep/mission", deep)
            await eventually(lambda: len(w.seen) == 1, "a verdict")
            good = json.dumps({"id": "tiny-1", "mission": TINY}).encode()
            await publish(mosquitto, "swarmd/deep/mission", good)
            await eventually(lambda: len(w.seen) == 2, "the next verdict")
            assert b.counts.connects == 1  # no reconnect
        assert w.seen[0].json() == {
            "id": None, "state": "rejected", "errors": ["upload: nested deeper than 64 levels"],
        }  # fmt: skip
        assert w.seen[1].json()["state"] == "queued"

    run(scenario())


def test_username_and_password(mosquitto_auth: Broker) -> None:
    name, password = next(iter(USERS.items()))

    async def scenario() -> None:
        watcher = Watcher(mosquitto_auth, "swarmd/auth/status", username=name, password=password)
        async with watcher as w:
            async with bridge(mosquitto_auth.url, "auth", username=name, password=password):
                await w.until(is_("status", ONLINE), "online with the right password")
            async with bridge(mosquitto_auth.url, "auth", username=name, password="wrong") as b:
                await eventually(lambda: b.counts.connect_failures >= 2, "refused")
                assert not b.connected
            async with bridge(mosquitto_auth.url, "auth") as anonymous:
                await eventually(lambda: anonymous.counts.connect_failures >= 2, "refused")
                assert anonymous.counts.connects == 0

    run(scenario())


# paho-mqtt (2.2) does not close its SSLSocket when the TLS handshake fails; the socket is
# closed when collected, with a ResourceWarning. Ours to ignore here, and collected in the test.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_tls_with_the_brokers_certificate(mosquitto_tls: Broker) -> None:
    tls = aiomqtt.TLSParameters(ca_certs=str(mosquitto_tls.ca_file))

    async def scenario() -> None:
        async with Watcher(mosquitto_tls, "swarmd/tls/status", tls_params=tls) as w:
            async with bridge(mosquitto_tls.url, "tls", ca_file=mosquitto_tls.ca_file) as b:
                await w.until(is_("status", ONLINE), "online over TLS")
                b.publish(event(1))
                await eventually(lambda: b.counts.published == 1, "published over TLS")
            async with bridge(mosquitto_tls.url, "tls") as untrusting:  # the system's CAs
                await eventually(lambda: untrusting.counts.connect_failures >= 2, "refused")
                assert untrusting.counts.connects == 0

    run(scenario())
    gc.collect()
