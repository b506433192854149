"""A mission's whole simulated world over real UDP on 127.0.0.1: many vehicles on one port told
apart by system id, two MAVLink networks with their own id spaces, commands reaching only the
vehicle they address, threats reported as ADSB traffic, a UAV caught by a predator terminating.
The test plays the ground station with plain sockets and pymavlink's own parser."""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import all as dialect

from sim_autopilot.fleet import FleetHost
from sim_autopilot.netport import Ports
from sim_autopilot.px4 import Mode
from swarmd.daemon.demo import FLEET_READY
from swarmd.mission import Mission, mission_from_data

pytestmark = pytest.mark.integration

ARM = 400


def mission(
    count: int,
    predators: list[list[float]] | None = None,
    faults: list[dict[str, Any]] | None = None,
) -> Mission:
    return mission_from_data(
        {
            "faults": faults or [],
            "name": "udp-fleet",
            "fleet": {
                "count": count,
                "layout": {"kind": "grid", "center": [0, 0], "spacing": 4, "heading_deg": 90},
            },
            "target": {"position": [200, 200]},
            "predators": {"agents": [{"position": p} for p in predators or []]},
        }
    )


class Station:
    """A ground station's UDP socket: collects messages with the address they came from."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.sock.settimeout(0.05)
        self.mav = dialect.MAVLink(None, srcSystem=255, srcComponent=190)
        self.heard: list[tuple[Any, tuple[str, int]]] = []

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def pump(self, budget: float = 0.1) -> None:
        """Read what has come, for at most `budget` seconds (a busy fleet never goes quiet)."""
        end = time.monotonic() + budget
        with contextlib.suppress(TimeoutError, BlockingIOError):
            while time.monotonic() < end:
                data, addr = self.sock.recvfrom(65535)
                for msg in self.mav.parse_buffer(data) or []:
                    self.heard.append((msg, addr))

    def wait(self, pred: Callable[[], bool], timeout: float = 5.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.pump()
            if pred():
                return
        raise AssertionError("timed out")

    def of(self, kind: str) -> list[tuple[Any, tuple[str, int]]]:
        return [(m, a) for m, a in self.heard if m.get_type() == kind]

    def sysids(self, kind: str = "HEARTBEAT") -> set[int]:
        return {m.get_srcSystem() for m, _ in self.of(kind)}

    def send_to_all(self, msg: Any) -> None:
        """As QGroundControl does: every datagram to every vehicle heard on this port."""
        data = msg.pack(self.mav)
        for addr in {a for _, a in self.heard}:
            self.sock.sendto(data, addr)


def consecutive_ports() -> tuple[socket.socket, socket.socket]:
    """Two UDP sockets on consecutive loopback ports (networks 0 and 1)."""
    for _ in range(50):
        a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        a.bind(("127.0.0.1", 0))
        b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            b.bind(("127.0.0.1", a.getsockname()[1] + 1))
        except OSError:
            a.close()
            b.close()
            continue
        return a, b
    raise RuntimeError("no two consecutive free UDP ports")


@contextlib.contextmanager
def hosted(
    m: Mission,
    port: int,
    ids_per_network: int,
    signing_key: bytes | None = None,
    time_scale: float = 1.0,
    ports: Ports | None = None,
) -> Iterator[FleetHost]:
    """The fleet host on its own event loop in a thread, for the test's duration."""
    host = FleetHost(
        m,
        ("127.0.0.1", port),
        ids_per_network=ids_per_network,
        signing_key=signing_key,
        time_scale=time_scale,
        ports=ports,
    )
    ready = threading.Event()
    box: dict[str, Any] = {}

    async def main() -> None:
        box["loop"] = asyncio.get_running_loop()
        box["task"] = asyncio.current_task()
        event = asyncio.Event()
        waiter = asyncio.create_task(event.wait())
        waiter.add_done_callback(lambda _: ready.set())
        with contextlib.suppress(asyncio.CancelledError):
            await host.run(event)

    thread = threading.Thread(target=asyncio.run, args=(main(),), daemon=True)
    thread.start()
    assert ready.wait(10.0), "the fleet host did not start"
    try:
        yield host
    finally:
        box["loop"].call_soon_threadsafe(box["task"].cancel)
        thread.join(5.0)
        assert not thread.is_alive()


def test_networks_id_spaces_addressing_and_threat_reports() -> None:
    net0, net1 = consecutive_ports()
    gcs0, gcs1 = Station(net0), Station(net1)
    with net0, net1, hosted(mission(5), gcs0.port, ids_per_network=3):
        gcs0.wait(lambda: gcs0.sysids() == {1, 2, 3})
        gcs1.wait(lambda: gcs1.sysids() == {1, 2})
        assert gcs0.sysids() == {1, 2, 3}  # nothing of network 1 leaks onto network 0
        for m, _ in gcs0.of("HEARTBEAT") + gcs1.of("HEARTBEAT"):
            assert m.get_srcComponent() == 1
            assert m.autopilot == dialect.MAV_AUTOPILOT_PX4
        # The target is known to all: every vehicle reports it as ADSB traffic.
        gcs0.wait(lambda: gcs0.sysids("ADSB_VEHICLE") == {1, 2, 3})
        adsb = gcs0.of("ADSB_VEHICLE")[0][0]
        assert adsb.callsign == "TARGET"
        assert adsb.flags & dialect.ADSB_FLAGS_VALID_COORDS
        # Arm system 2 of network 0, sending to every vehicle as a ground station does.
        arm = dialect.MAVLink_command_long_message(2, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs0.send_to_all(arm)
        gcs0.wait(lambda: any(m.command == ARM for m, _ in gcs0.of("COMMAND_ACK")))
        acks = [m for m, _ in gcs0.of("COMMAND_ACK") if m.command == ARM]
        assert {m.get_srcSystem() for m in acks} == {2}
        assert acks[0].result == dialect.MAV_RESULT_ACCEPTED
        assert acks[0].target_system == 255
        gcs0.heard.clear()
        gcs1.heard.clear()
        gcs0.wait(lambda: gcs0.sysids() == {1, 2, 3}, timeout=3.0)
        gcs1.wait(lambda: gcs1.sysids() == {1, 2}, timeout=3.0)
        armed0 = {
            m.get_srcSystem()
            for m, _ in gcs0.of("HEARTBEAT")
            if m.base_mode & dialect.MAV_MODE_FLAG_SAFETY_ARMED
        }
        armed1 = [
            m for m, _ in gcs1.of("HEARTBEAT") if m.base_mode & dialect.MAV_MODE_FLAG_SAFETY_ARMED
        ]
        assert armed0 == {2}
        assert armed1 == []  # system 2 of network 1 is another vehicle


def test_a_caught_vehicle_reports_its_predator_and_terminates() -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    m = mission(2, predators=[[0.0, -6.0]])
    with sock, hosted(m, gcs.port, ids_per_network=254) as host:
        gcs.wait(lambda: any(m.callsign == "PRED1" for m, _ in gcs.of("ADSB_VEHICLE")))
        gcs.wait(lambda: gcs.sysids() == {1, 2})
        # The world's clock starts with the mission: a vehicle in OFFBOARD, the predator hunts.
        daemon = Streamer(gcs, {m.get_srcSystem(): a for m, a in gcs.of("HEARTBEAT")})
        daemon.during(0.3)
        assert not host.stats.caught
        offboard = dialect.MAVLink_command_long_message(0, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        for addr in daemon.addrs.values():
            sock.sendto(offboard.pack(gcs.mav), addr)
        daemon.until(
            lambda: any("caught by PRED1" in m.text for m, _ in gcs.of("STATUSTEXT")), 10.0
        )
        text = next(m for m, _ in gcs.of("STATUSTEXT") if "caught by PRED1" in m.text)
        assert text.severity <= dialect.MAV_SEVERITY_CRITICAL
        victim = text.get_srcSystem()
        gcs.heard.clear()
        gcs.wait(
            lambda: any(
                m.get_srcSystem() == victim
                and m.system_status == dialect.MAV_STATE_FLIGHT_TERMINATION
                for m, _ in gcs.of("HEARTBEAT")
            )
        )
        assert host.stats.caught == [victim - 1]
        assert not host.world.fleet_active[victim - 1]


def count_in(gcs: Station, kind: str, seconds: float) -> float:
    """Messages of `kind` per second heard over `seconds`."""
    gcs.heard.clear()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        gcs.pump()
    return len(gcs.of(kind)) / seconds


def test_stream_rates_message_interval_and_garbage_over_udp() -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    with sock, hosted(mission(1), gcs.port, ids_per_network=254) as host:
        gcs.wait(lambda: gcs.sysids() == {1})
        assert 0.5 <= count_in(gcs, "HEARTBEAT", 3.0) <= 1.5
        gcs.wait(lambda: gcs.sysids() == {1})
        assert 4.0 <= count_in(gcs, "GLOBAL_POSITION_INT", 3.0) <= 6.0  # PX4's 5 Hz
        # SET_MESSAGE_INTERVAL (511): GLOBAL_POSITION_INT (33) every 100 ms.
        gcs.wait(lambda: gcs.sysids() == {1})
        interval = dialect.MAVLink_command_long_message(1, 1, 511, 0, 33, 100_000, 0, 0, 0, 0, 0)
        gcs.send_to_all(interval)
        gcs.wait(lambda: any(m.command == 511 for m, _ in gcs.of("COMMAND_ACK")))
        assert 8.5 <= count_in(gcs, "GLOBAL_POSITION_INT", 3.0) <= 11.5
        # Garbage, a truncated frame and an unknown message id: dropped and counted.
        gcs.wait(lambda: gcs.sysids() == {1})
        ping = dialect.MAVLink_ping_message(123, 7, 0, 0).pack(gcs.mav)
        unknown = bytearray(ping)
        unknown[7:10] = (60_000).to_bytes(3, "little")  # a message id no dialect defines
        vehicle = {a for _, a in gcs.heard}.pop()
        for junk in (b"\xfd\x01garbage", ping[: len(ping) // 2], bytes(unknown), b"\x00" * 300):
            sock.sendto(junk, vehicle)
        sock.sendto(ping, vehicle)
        gcs.wait(lambda: any(m.seq == 7 for m, _ in gcs.of("PING")))
        stats = host.report()
        assert stats["parse_errors"] >= 2
        assert stats["ticks"] > 0


def test_rejected_setpoint_frames_and_a_signed_link() -> None:
    """A setpoint in a frame PX4 rejects is counted and not flown; with signing on, an
    unsigned ARM gets no answer while the same command signed with the key is acknowledged."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    key = hashlib.sha256(b"integration").digest()
    gcs.mav.signing.secret_key = key
    gcs.mav.signing.sign_outgoing = True
    gcs.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)
    with sock, hosted(mission(1), gcs.port, ids_per_network=254, signing_key=key) as host:
        gcs.wait(lambda: gcs.sysids() == {1})
        assert all(m.get_signed() for m, _ in gcs.of("HEARTBEAT"))
        global_frame = dialect.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, dialect.MAV_FRAME_GLOBAL, 1479, 0, 0, 0, 2.0, 0, 0, 0, 0, 0, 0, 0.0
        )
        gcs.send_to_all(global_frame)
        gcs.wait(lambda: host.report()["rejected_setpoints"] == 1)
        arm = dialect.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
        unsigned = dialect.MAVLink(None, srcSystem=254, srcComponent=190)
        vehicle = {a for _, a in gcs.heard}.pop()
        sock.sendto(arm.pack(unsigned), vehicle)
        gcs.wait(lambda: host.report()["bad_signatures"] == 1)
        gcs.pump()
        assert not any(m.command == ARM for m, _ in gcs.of("COMMAND_ACK"))
        gcs.send_to_all(arm)
        gcs.wait(lambda: any(m.command == ARM for m, _ in gcs.of("COMMAND_ACK")))
        assert host.vehicles[0].state.armed


def test_connect_sequence_parameters_and_refusals_over_udp() -> None:
    """What QGroundControl asks at connect, answered at once over real UDP: the optional
    messages UNSUPPORTED, a parameter set and read back, an unknown command UNSUPPORTED, and
    OFFBOARD refused while no setpoint streams."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    with sock, hosted(mission(1), gcs.port, ids_per_network=254):
        gcs.wait(lambda: gcs.sysids() == {1})

        def ack_of(command: int, *params: float) -> int:
            p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
            gcs.send_to_all(dialect.MAVLink_command_long_message(1, 1, command, 0, *p))
            gcs.wait(lambda: any(m.command == command for m, _ in gcs.of("COMMAND_ACK")), 2.0)
            return int(next(m.result for m, _ in gcs.of("COMMAND_ACK") if m.command == command))

        for msgid in (435, 397, 300):  # AVAILABLE_MODES, COMPONENT_METADATA, PROTOCOL_VERSION
            gcs.heard.clear()
            gcs.wait(lambda: gcs.sysids() == {1})
            assert ack_of(512, msgid) == dialect.MAV_RESULT_UNSUPPORTED
        assert ack_of(31000) == dialect.MAV_RESULT_UNSUPPORTED  # MAV_CMD_USER_1
        offboard = ack_of(176, 1, 6, 0)  # DO_SET_MODE: custom, main mode OFFBOARD
        assert offboard == dialect.MAV_RESULT_TEMPORARILY_REJECTED

        gcs.send_to_all(
            dialect.MAVLink_param_set_message(
                1, 1, b"COM_OF_LOSS_T", 2.5, dialect.MAV_PARAM_TYPE_REAL32
            )
        )
        gcs.wait(lambda: any(m.param_id == "COM_OF_LOSS_T" for m, _ in gcs.of("PARAM_VALUE")))
        echo = next(m for m, _ in gcs.of("PARAM_VALUE") if m.param_id == "COM_OF_LOSS_T")
        assert echo.param_value == 2.5
        gcs.heard.clear()
        gcs.wait(lambda: gcs.sysids() == {1})
        gcs.send_to_all(dialect.MAVLink_param_request_read_message(1, 1, b"COM_OF_LOSS_T", -1))
        gcs.wait(lambda: any(m.param_id == "COM_OF_LOSS_T" for m, _ in gcs.of("PARAM_VALUE")))
        read = next(m for m, _ in gcs.of("PARAM_VALUE") if m.param_id == "COM_OF_LOSS_T")
        assert read.param_value == 2.5
        assert 0 <= read.param_index < read.param_count


MAIN_MODE_OFFBOARD = 6
MAIN_MODE_POSCTL = 3
SET_MODE = 176


def main_mode(heartbeat: Any) -> int:
    return int(heartbeat.custom_mode >> 16) & 0xFF


def body_velocity(sysid: int) -> Any:
    """What MAVSDK's Offboard.set_velocity_body sends: 0.5 m/s forward."""
    return dialect.MAVLink_set_position_target_local_ned_message(
        0, sysid, 1, dialect.MAV_FRAME_BODY_NED, 1479, 0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0.0
    )


class Streamer:
    """The daemon's part: setpoints at 10 Hz to every vehicle (and a PING request to each),
    counting the datagrams sent to each, while the station listens."""

    def __init__(self, gcs: Station, addrs: dict[int, tuple[str, int]]) -> None:
        self.gcs = gcs
        self.addrs = addrs
        self.sent = dict.fromkeys(addrs, 0)
        self.pings = 0
        self._last = 0.0

    def tick(self) -> None:
        self.gcs.pump()
        if time.monotonic() - self._last < 0.1:
            return
        self._last = time.monotonic()
        self.pings += 1
        for sysid, addr in self.addrs.items():
            ping = dialect.MAVLink_ping_message(self.pings, self.pings, 0, 0)
            for msg in (body_velocity(sysid), ping):
                self.gcs.sock.sendto(msg.pack(self.gcs.mav), addr)
                self.sent[sysid] += 1

    def until(self, pred: Callable[[], bool], timeout: float = 5.0) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            assert time.monotonic() < deadline, "timed out"
            self.tick()

    def settle(self, seconds: float) -> None:
        """Listen only, so that what was sent last has arrived."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.gcs.pump()

    def during(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.tick()


def test_a_link_fault_silences_a_vehicle_both_ways_while_it_flies_on(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Vehicle 1's link falls silent 0.5 s into the mission (when the first vehicle enters
    OFFBOARD) until 3 s: nothing of it is heard, nothing sent to it is handled; its setpoints
    stop, so its offboard-loss failsafe flies it into POSCTL; then traffic resumes both ways."""
    caplog.set_level(logging.INFO, logger="sim_autopilot.fleet")
    faults = [{"kind": "link_silence", "vehicle": 1, "start_s": 0.5, "end_s": 3.0}]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    with sock, hosted(mission(2, faults=faults), gcs.port, ids_per_network=254) as host:
        gcs.wait(lambda: gcs.sysids() == {1, 2})
        daemon = Streamer(gcs, {m.get_srcSystem(): a for m, a in gcs.of("HEARTBEAT")})
        daemon.during(0.3)
        assert host.mission_start is None
        assert host.report()["fault_dropped"] == 0
        offboard = dialect.MAVLink_command_long_message(0, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        for addr in daemon.addrs.values():
            sock.sendto(offboard.pack(gcs.mav), addr)

        def accepted() -> set[int]:
            return {
                m.get_srcSystem()
                for m, _ in gcs.of("COMMAND_ACK")
                if m.command == SET_MODE and m.result == dialect.MAV_RESULT_ACCEPTED
            }

        daemon.until(lambda: accepted() == {1, 2})
        assert host.mission_start is not None
        daemon.until(lambda: host.silent == {1})
        silenced = host.clock.now()
        assert host.mission_time(silenced) == pytest.approx(0.5, abs=0.1)
        daemon.during(0.1)  # what left before the silence, still on its way
        gcs.heard.clear()
        sent0 = daemon.sent[2]
        fault_in = host.endpoints[1].fault_dropped_in
        fault_out = host.endpoints[1].fault_dropped_out
        daemon.during(1.5)  # past COM_OF_LOSS_T (1 s), well inside the window
        daemon.settle(0.1)  # the last datagrams sent reach the vehicle's socket
        assert host.silent == {1}
        assert gcs.sysids() == {1}  # vehicle 0 talks on, vehicle 1 says nothing at all
        assert gcs.sysids("PING") == {1}
        assert all(main_mode(m) == MAIN_MODE_OFFBOARD for m, _ in gcs.of("HEARTBEAT"))
        # Nothing sent to vehicle 1 arrived: every datagram dropped, no setpoint handled.
        assert host.endpoints[1].fault_dropped_in - fault_in >= daemon.sent[2] - sent0 > 0
        assert host.endpoints[1].fault_dropped_out > fault_out
        v1 = host.vehicles[1].state
        assert v1.setpoint is not None
        assert v1.setpoint.t < silenced
        assert v1.mode is Mode.POSCTL  # its physics went on: the failsafe took over
        assert host.vehicles[0].state.mode is Mode.OFFBOARD
        # The fault ends: vehicle 1 is heard again and answers again.
        daemon.until(lambda: host.silent == frozenset(), timeout=3.0)
        gcs.heard.clear()
        pings = daemon.pings
        daemon.until(lambda: 2 in gcs.sysids())
        daemon.until(lambda: any(m.seq > pings for m in _from(gcs, "PING", 2)))
        assert all(main_mode(m) == MAIN_MODE_POSCTL for m in _from(gcs, "HEARTBEAT", 2))
        stats = host.report()
        assert stats["fault_dropped"] == stats["fault_dropped_in"] + stats["fault_dropped_out"]
        assert stats["silent_links"] == 0
    lines = [
        r.getMessage()
        for r in caplog.records
        if r.name == "sim_autopilot.fleet" and not r.getMessage().startswith(FLEET_READY)
    ]
    starts = {f"vehicle {i} (sysid {i + 1}) entered OFFBOARD: the mission starts" for i in (0, 1)}
    assert len(lines) == 3
    assert lines[0] in starts  # whichever handled the broadcast command first
    assert lines[1:] == [
        "vehicle 1 (sysid 2): link silent (mission fault)",
        "vehicle 1 (sysid 2): link back (mission fault over)",
    ]


def test_a_dead_process_closes_its_socket_and_boots_on_the_ground_at_home(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Vehicle 1's process dies 0.5 s into the mission and restarts at 2.5 s: while dead its
    socket is closed (nothing heard from it) and its body is out of the world; it boots as PX4
    SITL does, a new vehicle, disarmed in POSCTL on the ground at its home, on the same port."""
    caplog.set_level(logging.INFO, logger="sim_autopilot.injection")
    faults = [{"kind": "process_death", "vehicle": 1, "start_s": 0.5, "end_s": 2.5}]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    with sock, hosted(mission(2, faults=faults), gcs.port, ids_per_network=254) as host:
        gcs.wait(lambda: gcs.sysids() == {1, 2})
        daemon = Streamer(gcs, {m.get_srcSystem(): a for m, a in gcs.of("HEARTBEAT")})
        port = host.endpoints[1].address
        home = host.world.fleet_pose[1].copy()
        arm = dialect.MAVLink_command_long_message(2, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
        offboard = dialect.MAVLink_command_long_message(0, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        sock.sendto(arm.pack(gcs.mav), daemon.addrs[2])
        daemon.until(lambda: any(m.command == ARM for m in _from(gcs, "COMMAND_ACK", 2)))
        for addr in daemon.addrs.values():
            sock.sendto(offboard.pack(gcs.mav), addr)
        daemon.until(lambda: host.injector.dead == {1})
        assert host.endpoints[1].closed
        assert not host.world.fleet_active[1]
        assert host.world.fleet_active[0]
        daemon.during(0.1)  # what left before the death, still on its way
        gcs.heard.clear()
        daemon.during(1.0)
        assert host.injector.dead == {1}
        assert gcs.sysids() == {1}  # vehicle 1 says nothing at all
        daemon.until(lambda: host.injector.dead == frozenset(), timeout=3.0)
        gcs.heard.clear()
        daemon.until(lambda: 2 in gcs.sysids())
        assert host.endpoints[1].address == port
        assert host.world.fleet_active[1]
        assert host.world.fleet_pose[1].tolist() == home.tolist()
        v1 = host.vehicles[1]
        assert v1.state.terminated is None
        assert not v1.state.armed
        assert v1.pose.alt == 0.0
        beats = _from(gcs, "HEARTBEAT", 2)
        assert all(main_mode(m) == MAIN_MODE_POSCTL for m in beats)
        assert not any(m.base_mode & dialect.MAV_MODE_FLAG_SAFETY_ARMED for m in beats)
        gcs.wait(lambda: bool(_from(gcs, "ATTITUDE", 2)))
        assert _from(gcs, "ATTITUDE", 2)[0].time_boot_ms < 2000  # booted anew
        stats = host.report()
        assert (stats["deaths"], stats["boots"]) == (1, 1)
    lines = [r.getMessage() for r in caplog.records if r.name == "sim_autopilot.injection"]
    assert lines == [
        "vehicle 1 (sysid 2): process died (mission fault)",
        "vehicle 1 (sysid 2): process restarted, on the ground at home (mission fault over)",
    ]


def _from(gcs: Station, kind: str, sysid: int) -> list[Any]:
    return [m for m, _ in gcs.of(kind) if m.get_srcSystem() == sysid]


def test_a_time_scale_runs_the_vehicles_clock_faster_than_the_wall() -> None:
    """At 4x, a wall second carries about four seconds of time_boot_ms, heartbeats and physics
    ticks; the ticks keep to the simulated clock's rate."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    with sock, hosted(mission(1), gcs.port, ids_per_network=254, time_scale=4.0) as host:
        gcs.wait(lambda: bool(gcs.of("ATTITUDE")))
        gcs.heard.clear()
        wall0, sim0 = time.monotonic(), host.clock.now()
        ticks0 = host.stats.ticks + host.stats.skipped_ticks
        end = wall0 + 1.0
        while time.monotonic() < end:
            gcs.pump()
        wall, sim = time.monotonic() - wall0, host.clock.now() - sim0
        ticks = host.stats.ticks + host.stats.skipped_ticks - ticks0
    boot = [m.time_boot_ms for m, _ in gcs.of("ATTITUDE")]
    assert boot == sorted(boot)
    assert 2.5 <= (boot[-1] - boot[0]) / 1000.0 / wall <= 4.5
    assert 2.0 <= len(gcs.of("HEARTBEAT")) / wall <= 6.0  # 1 Hz of simulated time
    assert 3.0 <= sim / wall <= 5.0
    assert ticks * host.dt == pytest.approx(sim, rel=0.1, abs=0.2)  # 50 Hz of simulated time
    assert ticks / wall > 100.0  # more than 50 Hz of wall time could give


def test_the_command_line_names_its_time_scale_and_reports_fault_drops(tmp_path: Path) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    path = tmp_path / "udp-fleet.json"
    path.write_text(mission(2).model_dump_json())
    with sock:
        sim = subprocess.Popen(
            [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(path), "--time-scale", "4",
             "--connect", f"udp:127.0.0.1:{gcs.port}"],
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        try:
            gcs.wait(lambda: bool(gcs.of("ATTITUDE")), timeout=20.0)
        finally:
            sim.send_signal(signal.SIGTERM)
            _, err = sim.communicate(timeout=10.0)
    assert sim.returncode == 0
    lines = err.splitlines()
    assert lines[0].startswith("sim-autopilot: udp-fleet: 2 vehicles")
    assert lines[0].endswith(", time scale 4x")
    assert "fault_dropped=0" in lines[-1]


def test_the_command_line_impairs_every_link_with_loss_and_latency(tmp_path: Path) -> None:
    """`--loss 0.5 --latency-ms 150`: a ping crosses the link twice, so about a quarter are
    answered, each after two delays at least; the stats line counts the datagrams dropped."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    path = tmp_path / "udp-fleet.json"
    path.write_text(mission(1).model_dump_json())
    with sock:
        sim = subprocess.Popen(
            [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(path),
             "--connect", f"udp:127.0.0.1:{gcs.port}", "--loss", "0.5", "--latency-ms", "150"],
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        try:
            gcs.wait(lambda: bool(gcs.of("HEARTBEAT")), timeout=20.0)
            addr = gcs.of("HEARTBEAT")[0][1]
            sent: dict[int, float] = {}
            rtt: dict[int, float] = {}
            n = 120
            for seq in range(1, n + 1):
                sent[seq] = time.monotonic()
                sock.sendto(dialect.MAVLink_ping_message(seq, seq, 0, 0).pack(gcs.mav), addr)
                end = time.monotonic() + 0.02
                while time.monotonic() < end:
                    gcs.pump(0.02)
                    for m, _ in gcs.of("PING"):
                        rtt.setdefault(m.seq, time.monotonic() - sent[m.seq])
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                gcs.pump(0.02)
                for m, _ in gcs.of("PING"):
                    rtt.setdefault(m.seq, time.monotonic() - sent[m.seq])
        finally:
            sim.send_signal(signal.SIGTERM)
            _, err = sim.communicate(timeout=10.0)
    assert sim.returncode == 0
    lines = err.splitlines()
    assert lines[0].endswith(", links impaired: loss 0.5, latency 150 ms")
    assert 0.1 * n <= len(rtt) <= 0.45 * n  # 0.25 expected: 0.5 each way
    assert min(rtt.values()) >= 0.3  # 150 ms out, 150 ms back
    stats = dict(kv.split("=") for kv in lines[-1].split(": ", 1)[1].split(", "))
    assert int(stats["fault_dropped_in"]) > 0
    assert int(stats["fault_dropped_out"]) > 0
