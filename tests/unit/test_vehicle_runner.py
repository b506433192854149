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
from sim_autopilot.traffic import Traffic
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


def test_unknown_types_are_counted_once_for_the_fleet_and_garbage_warned_once_per_source(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Ordinary ground-station traffic is counted per type, said once at INFO for the whole
    fleet, never warned; undecodable or refused frames are warned once per source."""
    traffic = Traffic()
    fleet = []
    for sysid in range(1, 26):
        state = initial(sysid, Origin(47.0, 8.0, 400.0), Pose(0, 0, 0, 0), 0.0)
        fleet.append(SimVehicle(state, Pose(0, 0, 0, 0), MemoryTransport(), traffic=traffic))
    gcs = Codec(255, 190)
    ftp = mav.build("FILE_TRANSFER_PROTOCOL", target_network=0, target_system=0,
                    target_component=0, payload=[0] * 251)  # fmt: skip
    streams = mav.build("REQUEST_DATA_STREAM", target_system=0, target_component=0,
                        req_stream_id=0, req_message_rate=4, start_stop=1)  # fmt: skip
    other = ("10.0.0.3", 14550)
    with caplog.at_level(logging.INFO, logger="sim_autopilot"):
        for vehicle in fleet:
            for _ in range(2):
                vehicle.receive(gcs.encode(ftp), GCS, 0.1)
            vehicle.receive(gcs.encode(streams), GCS, 0.1)
            vehicle.receive(b"\x00\x01\x02", GCS, 0.1)
        fleet[0].receive(b"\xfd\x01\x02", other, 0.2)
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    infos = [r.getMessage() for r in caplog.records if r.levelno == logging.INFO]
    assert [w.split(" frames from ")[1].split(",")[0] for w in warnings] == [
        "10.0.0.2:14550",
        "10.0.0.3:14550",
    ]
    assert all(w.startswith("undecodable MAVLink") for w in warnings)
    assert [i.split()[0] for i in infos] == ["FILE_TRANSFER_PROTOCOL", "REQUEST_DATA_STREAM"]
    assert traffic.report() == {
        "unhandled[FILE_TRANSFER_PROTOCOL]": 50,
        "unhandled[REQUEST_DATA_STREAM]": 25,
    }
    assert all(v.state.counters.unknown_messages == 3 for v in fleet)
    assert fleet[0].state.counters.parse_errors == 2
    assert fleet[1].state.counters.parse_errors == 1


def test_the_sources_named_in_warnings_are_bounded(caplog: pytest.LogCaptureFixture) -> None:
    traffic = Traffic(max_sources=3)
    with caplog.at_level(logging.WARNING, logger="sim_autopilot"):
        for port in range(10):
            traffic.malformed(("10.0.0.9", port), 1, 0)
    assert len(caplog.records) == 4
    assert "more than 3 sources" in caplog.records[-1].getMessage()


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
