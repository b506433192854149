"""The daemon on MQTT while it flies, against a real mosquitto: the summary, vehicle states and
events arrive during the mission, an upload is refused with its reason while the flight goes
on untouched, and an `abort` command returns every vehicle home to land. The fleet is a
FleetHost in process over real UDP on 127.0.0.1."""

from __future__ import annotations

import asyncio
import contextlib
import json
from typing import Any

import aiomqtt
import pytest

from sim_autopilot.fleet import FleetHost
from sim_autopilot.px4 import LandedState
from swarmd.daemon.daemon import Daemon
from swarmd.daemon.demo import free_ports
from swarmd.daemon.settings import LiveResult, Settings
from swarmd.mission import Mission
from swarmd.mqtt.settings import MqttSettings
from tests.integration.mosquitto import (
    HOST,
    WAIT_S,
    Broker,
    Watcher,
    mosquitto_fixture,  # noqa: F401 (fixture)
)
from tests.integration.small import small_mission

pytestmark = pytest.mark.integration

SCALE = 5.0


def mission(duration: float) -> Mission:
    return small_mission("mqtt-live", duration)


async def fly(
    broker: Broker, m: Mission, swarm: str, during: Any = None
) -> tuple[LiveResult, FleetHost, Watcher]:
    port = free_ports(1, 22540)
    host = FleetHost(m, (HOST, port), time_scale=SCALE)
    ready = asyncio.Event()
    serving = asyncio.create_task(host.run(ready))
    await ready.wait()
    settings = Settings(
        m, listen=(HOST, port), time_scale=SCALE, mqtt=MqttSettings.of(broker.url, swarm_id=swarm)
    )
    daemon = Daemon(settings)
    try:
        async with Watcher(broker, f"swarmd/{swarm}/#") as watcher:
            flying = asyncio.create_task(daemon.run())
            while daemon.sortie.mission_t0 is None and not flying.done():
                await asyncio.sleep(0.02)
            if during is not None:
                await during(daemon)
            result = await asyncio.wait_for(flying, 120)
            await asyncio.sleep(0.5)  # the last messages on their way
    finally:
        serving.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await serving
    return result, host, watcher


async def publish(broker: Broker, topic: str, payload: dict[str, Any]) -> None:
    async with aiomqtt.Client(HOST, broker.port, timeout=WAIT_S) as client:
        await client.publish(topic, json.dumps(payload), qos=1)


def test_state_and_events_arrive_while_flying_and_an_upload_is_refused(
    mosquitto: Broker,
) -> None:
    async def upload(daemon: Daemon) -> None:
        await daemon.clock.sleep(1.0)
        bad = {"id": "bad-1", "mission": {"fleet": {"count": -3}}}
        good = {"id": "good-1", "mission": json.loads(mission(5.0).model_dump_json())}
        await publish(mosquitto, "swarmd/live/mission", bad)
        await publish(mosquitto, "swarmd/live/mission", good)

    result, _, w = asyncio.run(fly(mosquitto, mission(8.0), "live", upload))
    assert result.metrics["ended"] == "duration"
    assert result.metrics["vehicles_flown"] == 4
    assert w.on("/status")[0].json() == "online"
    assert w.on("/status")[-1].json() == "offline"
    summaries = [s.json() for s in w.on("/summary")]
    flying = [s for s in summaries if s["mission_state"] == "flying" and s["fleet"] == 4]
    assert len(flying) >= 5  # about twice a mission second for 8 s
    assert flying[-1]["survivors"] == 4
    assert {"starting", "flying", "landing", "done"} <= {s["mission_state"] for s in summaries}
    for i in range(4):
        states = [s.json() for s in w.on(f"/vehicles/{i}")]
        assert states
        assert states[-1]["sysid"] == i + 1
    events = [s.json() for s in w.on("/events")]
    assert any(e["kind"] == "mission_state" and e["detail"].endswith("flying") for e in events)
    verdicts = {v["id"]: v for v in (s.json() for s in w.on("/mission/status")) if v["id"]}
    assert verdicts["bad-1"]["state"] == "rejected"
    assert any("fleet.count" in e for e in verdicts["bad-1"]["errors"])
    assert verdicts["good-1"]["state"] == "rejected"
    assert "run it with --serve" in verdicts["good-1"]["errors"][0]
    assert verdicts["mqtt-live"]["state"] == "done"


def test_abort_returns_every_vehicle_home_to_land(mosquitto: Broker) -> None:
    async def abort(daemon: Daemon) -> None:
        await daemon.clock.sleep(2.0)
        await publish(mosquitto, "swarmd/abort/command", {"command": "abort"})

    result, host, w = asyncio.run(fly(mosquitto, mission(60.0), "abort", abort))
    assert result.metrics["ended"] == "command abort"
    for sim in host.vehicles:
        assert sim.state.landed is LandedState.ON_GROUND
        home = sim.state.home
        assert abs(sim.pose.x - home.x) < 1.5
        assert abs(sim.pose.y - home.y) < 1.5
    states = {s.json()["mission_state"] for s in w.on("/summary")}
    assert "aborted" in states


def test_a_broker_restarted_mid_mission_is_reconnected_and_the_flight_never_stalls(
    mosquitto: Broker,
) -> None:
    async def restart(daemon: Daemon) -> None:
        await daemon.clock.sleep(2.0)
        await asyncio.to_thread(mosquitto.stop)
        await daemon.clock.sleep(3.0)  # the guidance flies on, publishing into the queue
        await asyncio.to_thread(mosquitto.start)  # the same port
        bridge = daemon.bridge
        assert bridge is not None
        end = asyncio.get_running_loop().time() + WAIT_S
        while bridge.counts.reconnects < 1 and asyncio.get_running_loop().time() < end:
            await asyncio.sleep(0.05)
        seen["reconnects"] = bridge.counts.reconnects

    seen: dict[str, int] = {}
    m = mission(14.0)
    result, _, _ = asyncio.run(fly(mosquitto, m, "restart", restart))
    metrics = result.metrics
    assert metrics["ended"] == "duration"
    assert seen["reconnects"] >= 1
    # The guidance ticked on while the broker was away (mission seconds 2 to 5 and the
    # reconnect after): nothing in the flight waits on MQTT.
    t = result.trajectory.t
    outage = (t >= 2.0) & (t < 6.0)
    assert outage.sum() >= 0.9 * 4.0 / m.dt
    assert metrics["vehicles_flown"] == 4
    assert metrics["survivors"] == 4
