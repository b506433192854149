"""swarmd serving missions over MQTT (`swarmd run --serve`), against a real mosquitto and a
FleetHost in process over real UDP on 127.0.0.1: an accepted upload is acknowledged and flown
once the mission before it ends, a second upload of the same id is flown once, a bad one is
rejected while the flight goes on; `hold` stops the guidance and its clock with every vehicle
in HOLD and `resume` flies them on; `abort` returns them home and keeps the queue waiting until
`start`; `start` during a mission ends it and flies the next one from where the vehicles are."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Awaitable, Callable
from typing import Any

import aiomqtt
import numpy as np
import pytest

from sim_autopilot.fleet import FleetHost
from sim_autopilot.px4 import LandedState, Mode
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
    eventually,
    mosquitto_fixture,  # noqa: F401 (fixture)
)
from tests.integration.small import FLEET, small_mission, small_mission_data

pytestmark = pytest.mark.integration

SCALE = 5.0


class Serving:
    """A serving daemon and what it did: the missions it ended, in order, and its watcher."""

    def __init__(self, broker: Broker, swarm: str) -> None:
        self.broker = broker
        self.swarm = swarm
        self.done: list[tuple[str, LiveResult]] = []
        self.daemon: Daemon
        self.host: FleetHost
        self.watcher: Watcher

    def topic(self, suffix: str) -> str:
        return f"swarmd/{self.swarm}/{suffix}"

    async def send(self, suffix: str, payload: dict[str, Any]) -> None:
        async with aiomqtt.Client(HOST, self.broker.port, timeout=WAIT_S) as client:
            await client.publish(self.topic(suffix), json.dumps(payload), qos=1)

    async def upload(self, upload_id: str, data: dict[str, Any]) -> None:
        await self.send("mission", {"id": upload_id, "mission": data})

    async def command(self, name: str) -> None:
        await self.send("command", {"command": name})

    def verdicts(self, upload_id: str) -> list[str]:
        statuses = (s.json() for s in self.watcher.on("/mission/status"))
        return [v["state"] for v in statuses if v["id"] == upload_id]

    def phases(self) -> list[tuple[str | None, str]]:
        """(mission id, phase) of every summary, repeats collapsed."""
        out: list[tuple[str | None, str]] = []
        for s in self.watcher.on("/summary"):
            body = s.json()
            key = (body["mission_id"], body["mission_state"])
            if not out or out[-1] != key:
                out.append(key)
        return out

    async def until_done(self, count: int, timeout: float = 90.0) -> None:
        end = asyncio.get_running_loop().time() + timeout
        while len(self.done) < count:
            assert asyncio.get_running_loop().time() < end, f"not {count} missions: {self.done}"
            await asyncio.sleep(0.05)


async def serve(
    broker: Broker, first: Mission, swarm: str, script: Callable[[Serving], Awaitable[None]]
) -> Serving:
    """Fly `first` with --serve, run `script` against it, then shut the daemon down."""
    s = Serving(broker, swarm)
    port = free_ports(1, 23540)
    s.host = FleetHost(first, (HOST, port), time_scale=SCALE)
    ready = asyncio.Event()
    fleet = asyncio.create_task(s.host.run(ready))
    await ready.wait()
    settings = Settings(
        first,
        listen=(HOST, port),
        time_scale=SCALE,
        mqtt=MqttSettings.of(broker.url, swarm_id=swarm),
        serve=True,
    )

    def done(result: LiveResult, flown: Mission, mission_id: str) -> None:
        del flown
        s.done.append((mission_id, result))

    s.daemon = Daemon(settings, on_mission_done=done)
    try:
        async with Watcher(broker, f"swarmd/{swarm}/#") as s.watcher:
            running = asyncio.create_task(s.daemon.run())
            await eventually(
                lambda: s.daemon.sortie.mission_t0 is not None, "the first mission flies"
            )
            try:
                await script(s)
            finally:
                s.daemon.shutdown("test over")
                await asyncio.wait_for(running, 60)
            await asyncio.sleep(0.5)  # the last messages on their way
    finally:
        fleet.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await fleet
    return s


def test_an_accepted_upload_flies_after_the_mission_once_and_a_bad_one_changes_nothing(
    mosquitto: Broker,
) -> None:
    second = small_mission_data("second", 4.0, count=3, dt=0.2)  # and at another rate

    async def script(s: Serving) -> None:
        await s.upload("second-1", second)
        await s.watcher.until(lambda m: "second-1" in m.payload.decode(), "second-1 answered")
        await s.upload("second-1", second)  # the same id again: flown once
        await s.upload("bad-1", {"fleet": {"count": -3}})
        await s.until_done(2)
        await asyncio.sleep(2.0)  # idle: the duplicate must not fly
        assert len(s.done) == 2

    s = asyncio.run(serve(mosquitto, small_mission("first", 6.0), "serve", script))
    (first_id, first), (second_id, flown) = s.done
    assert (first_id, second_id) == ("first", "second-1")
    assert first.metrics["ended"] == "duration"  # untouched by the uploads
    assert first.metrics["vehicles_flown"] == FLEET
    assert flown.metrics["ended"] == "duration"
    assert flown.metrics["mission"] == "second"
    assert flown.metrics["vehicles_flown"] == 3  # the mission's fleet: the first three
    assert flown.trajectory.fleet_pose.shape[1] == 3
    np.testing.assert_allclose(np.diff(flown.trajectory.t), 0.2)  # the mission's own dt
    assert s.verdicts("second-1") == ["queued", "duplicate", "flying", "done"]
    assert s.verdicts("bad-1") == ["rejected"]
    bad = [v for v in (m.json() for m in s.watcher.on("/mission/status")) if v["id"] == "bad-1"]
    assert "fleet.count: must be >= 1, got -3" in bad[0]["errors"]
    phases = s.phases()
    i = phases.index(("first", "done"))
    assert phases[i + 1 : i + 4] == [("first", "idle"), ("second-1", "starting"),
                                     ("second-1", "flying")]  # fmt: skip
    assert phases[-1] == ("second-1", "idle")
    # The vehicle left out of the second mission stayed landed where the first one left it.
    assert s.host.vehicles[3].state.landed is LandedState.ON_GROUND


def test_hold_stops_the_guidance_and_its_clock_and_resume_flies_on(mosquitto: Broker) -> None:
    held: dict[str, Any] = {}

    async def script(s: Serving) -> None:
        d = s.daemon
        await d.clock.sleep(2.0)
        await s.command("hold")
        await eventually(
            lambda: all(v.state.mode is Mode.AUTO_LOITER for v in s.host.vehicles), "all in HOLD"
        )
        ticks = d.sortie.k_last
        await d.clock.sleep(3.0)
        held["ticks_while_held"] = d.sortie.k_last - ticks
        held["t_held"] = d.sortie.k_last * d.sortie.mission.dt
        held["positions"] = [(v.pose.x, v.pose.y) for v in s.host.vehicles]
        await s.command("resume")
        await eventually(
            lambda: all(v.state.mode is Mode.OFFBOARD for v in s.host.vehicles), "OFFBOARD again"
        )
        await d.clock.sleep(3.0)
        d.stop("test: enough")

    s = asyncio.run(serve(mosquitto, small_mission("long", 120.0), "hold", script))
    ((_, result),) = s.done
    assert held["ticks_while_held"] == 0
    t = result.trajectory.t
    assert float(np.max(np.diff(t))) <= 3 * 0.1 + 1e-9  # the clock stood still: no gap
    assert t[-1] >= held["t_held"] + 2.0
    phases = [p for _, p in s.phases()]
    assert phases[phases.index("held") + 1] == "flying"
    events = "\n".join(result.events)
    for i in range(1, FLEET + 1):
        assert f"sysid {i} rejoined the network" in events
    moved = [
        np.hypot(v.pose.x - x, v.pose.y - y)
        for v, (x, y) in zip(s.host.vehicles, held["positions"], strict=True)
    ]
    assert min(moved) > 1.0  # flying again after the resume


def test_abort_keeps_the_queue_waiting_and_start_flies_it(mosquitto: Broker) -> None:
    async def script(s: Serving) -> None:
        d = s.daemon
        await s.upload("next-1", small_mission_data("next", 3.0))
        await s.watcher.until(lambda m: "next-1" in m.payload.decode(), "next-1 answered")
        await d.clock.sleep(1.0)
        await s.command("abort")
        await s.until_done(1)
        await asyncio.sleep(2.0)
        assert len(s.done) == 1  # aborted: nothing flies until start
        assert d.sortie.phase == "idle"
        await s.command("start")
        await s.until_done(2)

    s = asyncio.run(serve(mosquitto, small_mission("first", 120.0), "abort", script))
    (_, aborted), (next_id, flown) = s.done
    assert aborted.metrics["ended"] == "command abort"
    assert next_id == "next-1"
    assert flown.metrics["ended"] == "duration"
    assert s.verdicts("next-1") == ["queued", "flying", "done"]
    assert s.verdicts("first")[-1] == "aborted"


def test_start_during_a_mission_ends_it_and_flies_the_next_from_there(
    mosquitto: Broker,
) -> None:
    async def script(s: Serving) -> None:
        d = s.daemon
        await s.upload("next-1", small_mission_data("next", 3.0))
        await d.clock.sleep(2.0)
        await s.command("start")
        await s.until_done(2)

    s = asyncio.run(serve(mosquitto, small_mission("first", 120.0), "start", script))
    (_, superseded), (_, flown) = s.done
    assert superseded.metrics["ended"] == "superseded by start"
    assert flown.metrics["ended"] == "duration"
    assert flown.metrics["vehicles_flown"] == FLEET
    assert s.verdicts("first")[-1] == "aborted"
    assert s.verdicts("next-1") == ["queued", "flying", "done"]
    # Flown on from the air: nobody landed in between, and each went from HOLD straight to
    # OFFBOARD in the bring-up (none found in HOLD afterwards and flown back).
    phases = s.phases()
    assert ("first", "landing") not in phases
    events = "\n".join(flown.events)
    assert "left the network" not in events
    assert "flying it back to OFFBOARD" not in events
