"""The daemon against a simulated fleet in one process, over real UDP on 127.0.0.1: a vehicle
that refuses to arm is reported by system id while the others fly the mission; garbage,
strangers and impostors sent to swarmd's port change nothing; a stop holds every
vehicle in the air."""

from __future__ import annotations

import asyncio
import socket

import pytest

from sim_autopilot.fleet import FleetHost
from sim_autopilot.px4 import Mode
from swarmd import mavlink as mav
from swarmd.daemon.daemon import Daemon
from swarmd.mission import Mission
from tests.integration.live import fly
from tests.integration.small import small_mission

pytestmark = pytest.mark.integration


def udp_mission(duration: float = 8.0) -> Mission:
    return small_mission("udp-daemon", duration)


def test_a_vehicle_that_refuses_to_arm_is_reported_and_the_others_fly() -> None:
    def refuse(host: FleetHost) -> None:
        host.vehicles[2].terminate("grounded for the test")  # PX4 then denies ARM

    result, host, _ = asyncio.run(fly(udp_mission(), before=refuse))
    m = result.metrics
    # Its heartbeat says it is terminated: swarmd gives up on it before or at ARM.
    assert list(m["bring_up_failures"]) == ["sysid 3"]
    assert m["bring_up_failures"]["sysid 3"] in ("ARM: DENIED", "flight terminated")
    assert m["vehicles_flown"] == 3
    assert m["ended"] == "duration"
    assert m["steps"] > 0
    # The three others flew and landed where the mission ended; the refused one never left.
    for i, sim in enumerate(host.vehicles):
        if i == 2:
            assert sim.pose.alt == 0.0
        else:
            assert sim.state.mode is Mode.AUTO_LAND
            assert result.trajectory.fleet_mode[-1, i] != 4  # not INACTIVE


def test_garbage_and_strangers_on_the_link_change_nothing() -> None:
    stranger = mav.Codec(77)  # a system id the fleet does not have
    beat = mav.build(
        "HEARTBEAT", type=2, autopilot=12, base_mode=0, custom_mode=0, system_status=4,
        mavlink_version=3,
    )  # fmt: skip
    impostor = mav.Codec(1)  # claims sysid 1 from another port: not its link, discarded

    async def pester(port: int, daemon: Daemon) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for k in range(50):
                s.sendto(bytes([0xFD, 9, 0, 0, k]) + b"\x00" * 7, ("127.0.0.1", port))
                s.sendto(b"not mavlink at all", ("127.0.0.1", port))
                s.sendto(stranger.encode(beat), ("127.0.0.1", port))
                old = mav.build(
                    "ATTITUDE", time_boot_ms=int(daemon.roster.attitude_ms[0]) - 50, roll=0.0,
                    pitch=0.0, yaw=3.0, rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0,
                )  # fmt: skip
                s.sendto(impostor.encode(old), ("127.0.0.1", port))
                await asyncio.sleep(0.005)

    result, _, _ = asyncio.run(fly(udp_mission(), during=pester))
    m = result.metrics
    tel = m["telemetry"]
    assert m["ended"] == "duration"
    assert m["vehicles_flown"] == 4
    assert tel["parse_errors"] >= 100
    assert tel["unknown_system"] >= 50
    assert tel["wrong_address"] >= 50
    assert m["survivors"] == 4


def test_a_stop_holds_every_vehicle_in_the_air() -> None:
    result, host, _ = asyncio.run(fly(udp_mission(duration=60.0), stop_after=2.0))
    assert result.metrics["ended"] == "test stop"
    for sim in host.vehicles:
        assert sim.state.mode is Mode.AUTO_LOITER
        assert sim.pose.alt > 2.0
