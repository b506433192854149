"""The edge shell without sockets: SimVehicle over a MemoryTransport."""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import pytest

from sim_autopilot.frames import Origin, Pose
from sim_autopilot.px4 import LandedState, Mode
from sim_autopilot.runner import SimVehicle
from sim_autopilot.state import Setpoint, initial
from sim_autopilot.transport import MemoryTransport
from swarmd import mavlink as mav
from swarmd.mavlink import Codec

GCS = ("10.0.0.2", 14550)


def sim() -> tuple[SimVehicle, MemoryTransport, Codec]:
    transport = MemoryTransport()
    state = initial(5, Origin(47.0, 8.0, 400.0), Pose(0, 0, 0, 0), 0.0)
    return SimVehicle(state, Pose(0, 0, 0, 0), transport), transport, Codec(255, 190)


def decoded(transport: MemoryTransport) -> list[tuple[str, object]]:
    rx = Codec(1)
    return [(m.get_type(), addr) for data, addr in transport.sent for m in rx.parse(data).messages]


def test_replies_go_to_the_sender_and_streams_to_every_peer() -> None:
    vehicle, transport, gcs = sim()
    ping = mav.build("PING", time_usec=1, seq=1, target_system=0, target_component=0)
    vehicle.receive(gcs.encode(ping), GCS, 0.5)
    vehicle.step(0.52, 0.02)
    sent = decoded(transport)
    assert sent[0] == ("PING", GCS)
    assert ("HEARTBEAT", None) in sent
    assert ("GLOBAL_POSITION_INT", None) in sent


def test_unknown_types_are_logged_once_and_garbage_counted(caplog: pytest.LogCaptureFixture):
    vehicle, _, gcs = sim()
    odd = mav.build("VIBRATION", time_usec=0, vibration_x=0, vibration_y=0, vibration_z=0,
                    clipping_0=0, clipping_1=0, clipping_2=0)  # fmt: skip
    with caplog.at_level(logging.WARNING, logger="sim_autopilot.runner"):
        for _ in range(3):
            vehicle.receive(gcs.encode(odd), GCS, 0.1)
        vehicle.receive(b"\x00\x01\x02", GCS, 0.1)
    assert [r.getMessage() for r in caplog.records] == ["vehicle 5: unknown message type VIBRATION"]
    assert vehicle.state.counters.unknown_messages == 3
    assert vehicle.state.counters.parse_errors == 1


def test_step_integrates_the_unicycle_along_its_heading() -> None:
    vehicle, _, _ = sim()
    flying = {"armed": True, "mode": Mode.OFFBOARD, "landed": LandedState.IN_AIR}
    vehicle.state = replace(vehicle.state, setpoint=Setpoint(0.0, 2.0, 0.0, 0.0), **flying)
    vehicle.pose = Pose(0.0, 0.0, math.pi / 4, 10.0)
    for k in range(10):
        vehicle.step(0.01 * k, 0.01)
    assert vehicle.pose.x == pytest.approx(0.2 / math.sqrt(2))
    assert vehicle.pose.y == pytest.approx(0.2 / math.sqrt(2))
    assert vehicle.pose.alt == 10.0
