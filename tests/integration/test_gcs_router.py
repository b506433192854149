"""swarmd as the ground station's router, over real UDP on 127.0.0.1: a test plays
QGroundControl on its own socket. It sees every vehicle under its own system id, the threats as
ADSB traffic, the STATUSTEXT of a vehicle a predator catches and swarmd's per-vehicle swarm
state; its return command reaches the addressed vehicle only, swarmd holds that vehicle off
instead of flying it back, and takes it back when the operator switches it to OFFBOARD; its own
setpoint stream to a vehicle swarmd flies takes that one over, and flies it alone; swarmd's own
frames reach it with no gap in their sequence."""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections import defaultdict
from itertools import pairwise
from typing import Any, cast

import pytest

from sim_autopilot.fleet import FleetHost
from sim_autopilot.px4 import Mode
from swarmd import mavlink as mav
from swarmd.daemon.daemon import Daemon
from swarmd.daemon.demo import free_ports
from swarmd.daemon.settings import Settings
from swarmd.daemon.takeover import HELD_NONE
from swarmd.mission import Mission, mission_from_data

pytestmark = pytest.mark.integration

SCALE = 5.0
RTL, SET_MODE, OFFBOARD_MAIN = 20, 176, 6.0
OPERATOR_U1 = 0.5  # m/s forward: the operator's setpoint, not the guidance's


def mission() -> Mission:
    return mission_from_data(
        {
            "name": "gcs-router",
            "duration": 60.0,
            "fleet": {
                "count": 4,
                "altitude": 3.0,
                "layout": {"kind": "grid", "center": [0, 0], "spacing": 4, "heading_deg": 45},
            },
            "target": {"position": [200, 200]},
            # On UAV 0 (sysid 1), which it catches once the mission starts (nothing is caught
            # before); its territory keeps it off the rest (4.6 m and more away).
            "predators": {"agents": [{"position": [-2.6, -2.6]}], "territory": 2.0},
        }
    )


class Station:
    """A ground station's socket: heartbeats to swarmd, everything heard kept by type."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.codec = mav.Codec(255, 190)
        self.heard: dict[str, list[mav.Message]] = defaultdict(list)
        self.swarmd_seqs: list[int] = []  # of swarmd's own frames (255/191), in order

    def send(self, to: tuple[str, int], msg: mav.Message) -> None:
        self.sock.sendto(self.codec.encode(msg), to)

    def pump(self) -> None:
        while True:
            try:
                data = self.sock.recv(4096)
            except BlockingIOError:
                return
            for msg in self.codec.parse(data).messages:
                self.heard[msg.get_type()].append(msg)
                if (msg.get_srcSystem(), msg.get_srcComponent()) == (255, 191):
                    self.swarmd_seqs.append(cast(Any, msg).get_seq())


def command(target: int, cmd: int, *params: float) -> mav.Message:
    p = [*params, *[0.0] * (7 - len(params))]
    return mav.build(
        "COMMAND_LONG", target_system=target, target_component=1, command=cmd,
        confirmation=0, **{f"param{k + 1}": p[k] for k in range(7)},
    )  # fmt: skip


async def scenario() -> tuple[Station, FleetHost, Daemon, dict[str, Any]]:
    m = mission()
    port, gcs_port = free_ports(1, 21540), free_ports(1, 21550)
    station = Station(gcs_port)
    host = FleetHost(m, ("127.0.0.1", port), time_scale=SCALE)
    ready = asyncio.Event()
    serving = asyncio.create_task(host.run(ready))
    await ready.wait()
    daemon = Daemon(
        Settings(m, listen=("127.0.0.1", port), time_scale=SCALE, gcs=(("127.0.0.1", gcs_port),))
    )
    flying = asyncio.create_task(daemon.run())
    seen: dict[str, Any] = {}
    swarmd = ("127.0.0.1", port)
    beat = mav.build(
        "HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=4,
        mavlink_version=3,
    )  # fmt: skip

    async def listen() -> None:
        while True:
            station.pump()
            station.send(swarmd, beat)
            await asyncio.sleep(0.02)

    listening = asyncio.create_task(listen())
    try:
        while daemon.sortie.mission_t0 is None:
            assert not flying.done(), flying
            await asyncio.sleep(0.02)
        await daemon.clock.sleep(2.0)
        station.send(swarmd, command(2, RTL))
        await daemon.clock.sleep(4.0)
        seen["modes_after_rtl"] = [v.state.mode for v in host.vehicles]
        seen["held_after_rtl"] = int(daemon.sortie.takeovers.state[1])
        station.send(swarmd, command(2, SET_MODE, 1.0, OFFBOARD_MAIN, 0.0))
        await daemon.clock.sleep(3.0)
        seen["mode_handed_back"] = host.vehicles[1].state.mode
        seen["held_handed_back"] = int(daemon.sortie.takeovers.state[1])
        # The operator's own offboard control of sysid 3, which swarmd flies: its setpoints.
        three, samples = host.vehicles[2], []
        for _ in range(60):  # 3 mission seconds at 20 Hz
            station.send(swarmd, mav.velocity_setpoint(3, 0, OPERATOR_U1, 0.0, 0.0))
            await daemon.clock.sleep(0.05)
            samples.append(None if three.state.setpoint is None else three.state.setpoint.u1)
        seen["operator_u1"] = samples
        seen["mode_streamed"] = three.state.mode
        seen["held_streamed"] = int(daemon.sortie.takeovers.state[2])
        daemon.stop("test", land=False)
        await asyncio.wait_for(flying, 60)
        station.pump()
    finally:
        listening.cancel()
        serving.cancel()
        for task in (listening, serving):
            with contextlib.suppress(asyncio.CancelledError):
                await task
        station.sock.close()
    return station, host, daemon, seen


@pytest.fixture(scope="module")
def flown() -> tuple[Station, FleetHost, Daemon, dict[str, Any]]:
    return asyncio.run(scenario())


def test_the_station_sees_every_vehicle_under_its_own_id(flown: Any) -> None:
    station, _, _, _ = flown
    beats = station.heard["HEARTBEAT"]
    autopilots = {m.get_srcSystem() for m in beats if m.get_srcComponent() == 1}
    assert autopilots == {1, 2, 3, 4}
    swarmd = [m for m in station.heard["HEARTBEAT"] if m.get_srcSystem() == 255]
    assert swarmd
    assert all(m.type == mav.const("MAV_TYPE_ONBOARD_CONTROLLER") for m in swarmd)


def test_swarmds_own_frames_reach_the_station_with_no_sequence_gap(flown: Any) -> None:
    # Before, one counter numbered everything swarmd sent, and the station saw only its part.
    station, _, _, _ = flown
    seqs = station.swarmd_seqs
    assert len(seqs) >= 5
    assert [(b - a) % 256 for a, b in pairwise(seqs)] == [1] * (len(seqs) - 1)


def test_threats_arrive_as_adsb_traffic_and_a_catch_as_statustext(flown: Any) -> None:
    station, host, _, _ = flown
    assert any(m.callsign == "PRED1" for m in station.heard["ADSB_VEHICLE"])
    assert host.stats.caught  # the predator did catch someone
    caught = {i + 1 for i in host.stats.caught}
    texts = [(m.get_srcSystem(), m.text) for m in station.heard["STATUSTEXT"]]
    assert any(s in caught and "caught by PRED1" in t for s, t in texts), texts


def test_swarm_state_per_vehicle_comes_from_its_companion(flown: Any) -> None:
    station, _, _, _ = flown
    values = station.heard["NAMED_VALUE_INT"]
    by = {(m.get_srcSystem(), m.get_srcComponent(), m.name) for m in values}
    for sysid in (2, 3, 4):
        assert (sysid, 191, "swm_mode") in by
        assert (sysid, 191, "swm_clus") in by


def test_a_return_command_reaches_only_its_vehicle_and_is_not_undone(flown: Any) -> None:
    station, _, daemon, seen = flown
    modes = seen["modes_after_rtl"]
    assert modes[1] is Mode.AUTO_RTL
    assert all(modes[i] is Mode.OFFBOARD for i in (2, 3))  # untouched (0 may be caught)
    assert seen["held_after_rtl"] != HELD_NONE
    acks = [m for m in station.heard["COMMAND_ACK"] if m.command == RTL]
    assert {m.get_srcSystem() for m in acks} == {2}
    assert acks[0].result == 0
    events = "\n".join(daemon.sortie.events)
    assert "sysid 2 taken over by an operator at 127.0.0.1:" in events
    assert "(NAV_RETURN_TO_LAUNCH): held off" in events


def test_switching_back_to_offboard_hands_the_vehicle_back(flown: Any) -> None:
    _, _, daemon, seen = flown
    assert seen["mode_handed_back"] is Mode.OFFBOARD
    assert seen["held_handed_back"] == HELD_NONE
    events = "\n".join(daemon.sortie.events)
    assert "sysid 2 handed back to the swarm" in events
    assert events.index("sysid 2 handed back") < events.rindex("sysid 2 rejoined the network")


def test_an_operators_own_setpoints_fly_the_vehicle_alone(flown: Any) -> None:
    # Before, swarmd's setpoints went on beside the operator's, and the vehicle flew both.
    _, _, daemon, seen = flown
    flown_u1 = seen["operator_u1"][3:]  # any of swarmd's already on their way have landed
    assert flown_u1 == [pytest.approx(OPERATOR_U1)] * len(flown_u1)
    assert seen["mode_streamed"] is Mode.OFFBOARD
    assert seen["held_streamed"] != HELD_NONE
    events = "\n".join(daemon.sortie.events)
    assert "sysid 3 taken over by an operator at 127.0.0.1:" in events
