"""sim-autopilot --ports network over real UDP on 127.0.0.1: each MAVLink network's vehicles
behind one port, their frames packed into shared datagrams, a command reaching the vehicle it
names only; and swarmd run flying a mission against it as it flies one against a socket per
vehicle (swarmd packs its setpoints to the shared address and takes the address's telemetry
on its hot path)."""

from __future__ import annotations

import asyncio
import json
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim_autopilot.netport import Lane, NetPort, NetworkPorts
from swarmd import mavlink as mav
from swarmd.cli.types import IDS_PER_NETWORK
from swarmd.daemon.demo import free_ports
from tests.integration.live import wait_for_line
from tests.integration.small import small_mission_data
from tests.integration.test_fleet_processes import _fly, _mission_file
from tests.integration.test_fleet_udp import (
    ARM,
    SET_MODE,
    Station,
    Streamer,
    consecutive_ports,
    dialect,
    hosted,
    mission,
)
from tests.integration.test_lockstep_flight import fly

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT = 120.0
PORTS = ("vehicle", "network")
ARMED = dialect.MAV_MODE_FLAG_SAFETY_ARMED


class Raw(Station):
    """A Station that also counts the frames of each datagram, by sender."""

    def __init__(self, sock: Any) -> None:
        super().__init__(sock)
        self.frames_per_datagram: Counter[tuple[tuple[str, int], int]] = Counter()

    def pump(self, budget: float = 0.1) -> None:
        end = time.monotonic() + budget
        while time.monotonic() < end:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (TimeoutError, BlockingIOError):
                return
            msgs = self.mav.parse_buffer(data) or []
            self.frames_per_datagram[addr, len(msgs)] += 1
            self.heard += [(m, addr) for m in msgs]


def _sim(tmp_path: Path, port: int, *flags: str) -> tuple[subprocess.Popen[str], str]:
    """sim-autopilot --ports network, served; and what it said until then."""
    path = tmp_path / "ports.json"
    path.write_text(json.dumps(small_mission_data("ports", 60.0, count=6)))
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(path),
         "--connect", f"udp:127.0.0.1:{port}", "--ports", "network", *flags],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    return proc, wait_for_line(proc, "the simulated fleet is served", timeout=TIMEOUT)


def _stop(proc: subprocess.Popen[str]) -> str:
    proc.terminate()
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err[-3000:]
    return err


def _arm_one(gcs: Raw, sysid: int) -> None:
    """ARM sent to the network's one address for `sysid`: acked by it alone, it alone armed."""
    (addr,) = {a for _, a in gcs.heard}
    cmd = gcs.mav.command_long_encode(sysid, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    gcs.heard.clear()
    gcs.sock.sendto(cmd.pack(gcs.mav), addr)

    def armed() -> set[int]:
        return {m.get_srcSystem() for m, _ in gcs.of("HEARTBEAT") if m.base_mode & ARMED}

    gcs.wait(lambda: bool(armed()), timeout=5.0)
    gcs.wait(lambda: gcs.sysids() == set(range(1, 7)) or gcs.sysids() == {1, 2, 3})
    acks = gcs.of("COMMAND_ACK")
    assert [(m.get_srcSystem(), m.command, m.result, m.target_system) for m, _ in acks] == [
        (sysid, ARM, 0, 255)
    ]
    assert armed() == {sysid}


def test_a_network_behind_one_port_packs_its_vehicles_frames(tmp_path: Path) -> None:
    sock, spare = consecutive_ports()
    spare.close()
    gcs = Raw(sock)
    proc, said = _sim(tmp_path, gcs.port)
    try:
        gcs.wait(lambda: gcs.sysids() == set(range(1, 7)), timeout=20.0)
        (addr,) = {a for _, a in gcs.heard}  # one address for the whole network
        assert max(n for _, n in gcs.frames_per_datagram) > 1  # frames packed in datagrams
        _arm_one(gcs, 3)
    finally:
        err = _stop(proc)
        sock.close()
    assert "6 vehicles on 1 MAVLink network(s), sending to 127.0.0.1:" in said
    assert ", a UDP port per network" in said
    assert f"MAVLink network 0: 6 vehicles behind udp:127.0.0.1:{addr[1]}" in said
    stats = err.strip().splitlines()[-1]
    assert "port_frames_to_no_vehicle=0" in stats
    assert "port_garbage_bytes=0" in stats


def test_each_process_has_its_own_port_per_network(tmp_path: Path) -> None:
    socks = consecutive_ports()
    stations = [Raw(s) for s in socks]
    proc, _ = _sim(tmp_path, stations[0].port, "--ids-per-network", "3", "--processes", "2")
    try:
        for gcs in stations:
            gcs.wait(lambda gcs=gcs: gcs.sysids() == {1, 2, 3}, timeout=20.0)  # type: ignore[misc]
        addrs = [{a for _, a in gcs.heard} for gcs in stations]
        assert [len(a) for a in addrs] == [1, 1]
        assert addrs[0] != addrs[1]
        _arm_one(stations[1], 2)  # fleet index 4, served by the link process
    finally:
        _stop(proc)
        for s in socks:
            s.close()


@pytest.mark.parametrize("fleet_flags", [[], ["--processes", "2"]], ids=["one", "two"])
def test_swarmd_flies_a_network_behind_one_port_as_it_flies_a_socket_each(
    tmp_path: Path, fleet_flags: list[str]
) -> None:
    """Two networks of three vehicles: the outcome with --ports network is --ports vehicle's."""
    mission = _mission_file(tmp_path)
    port = free_ports(2, 19540)
    outcomes = [
        _fly(mission, tmp_path / ports, port, ["--ports", ports, *fleet_flags])
        for ports in ("vehicle", "network")
    ]
    for metrics in outcomes:
        assert metrics["ended"] == "gathered on the target", metrics["events"]
        assert metrics["survivors"] == metrics["vehicles_flown"] == 6


@pytest.mark.scenario
def test_a_lockstep_flight_behind_one_port_is_the_same_to_the_last_bit(tmp_path: Path) -> None:
    """The paper's attack mission (25 vehicles) under lockstep: the same flight, bit for bit,
    with a port per network as with a socket per vehicle."""
    data = json.loads((ROOT / "missions" / "attack.json").read_text())
    by_vehicle, by_network = (fly(data, tmp_path / p, ("--ports", p)) for p in PORTS)
    m_vehicle, a = by_vehicle.metrics, by_vehicle.traj
    m_network, b = by_network.metrics, by_network.traj
    assert m_network["ended"] == m_vehicle["ended"] == "gathered on the target"
    assert m_network["lockstep_timeouts"] == 0
    for key in ("t", "fleet_pose", "fleet_mode", "predator_pose", "target_pose",
                "fleet_terminated"):  # fmt: skip
        assert np.array_equal(a[key], b[key], equal_nan=True), key


def test_a_dead_vehicle_behind_a_shared_port_goes_quiet_alone_and_boots_on_it() -> None:
    """Vehicle 1 (sysid 2) of three behind one port dies 0.5 s into the mission and restarts
    at 2.5 s: the others talk on through the port meanwhile, what is sent to it is counted for
    no vehicle, and it comes back from the same address."""
    faults = [{"kind": "process_death", "vehicle": 1, "start_s": 0.5, "end_s": 2.5}]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = Station(sock)
    shared = NetworkPorts()
    with sock, hosted(mission(3, faults=faults), gcs.port, IDS_PER_NETWORK, ports=shared) as host:
        gcs.wait(lambda: gcs.sysids() == {1, 2, 3})
        (addr,) = {a for _, a in gcs.heard}
        daemon = Streamer(gcs, dict.fromkeys((1, 2, 3), addr))
        daemon.during(0.3)  # setpoints streaming before OFFBOARD, as PX4 wants
        offboard = dialect.MAVLink_command_long_message(0, 0, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        sock.sendto(offboard.pack(gcs.mav), addr)  # target 0: every vehicle behind the port
        daemon.until(lambda: host.mission_start is not None)
        daemon.until(lambda: host.injector.dead == {1})
        assert host.endpoints[1].closed
        assert not host.endpoints[0].closed
        daemon.during(0.1)  # what left before the death, still on its way
        gcs.heard.clear()
        lost = host.report()["port_frames_to_no_vehicle"]
        daemon.during(1.0)
        assert host.injector.dead == {1}
        assert gcs.sysids() == {1, 3}
        assert {a for _, a in gcs.heard} == {addr}
        assert host.report()["port_frames_to_no_vehicle"] > lost  # its setpoints
        daemon.until(lambda: host.injector.dead == frozenset(), timeout=3.0)
        gcs.heard.clear()
        daemon.until(lambda: gcs.sysids() == {1, 2, 3})
        assert {a for _, a in gcs.heard} == {addr}
        assert host.endpoints[1].address == addr
        assert (host.report()["deaths"], host.report()["boots"]) == (1, 1)


def test_a_port_reads_what_its_socket_holds_in_one_turn_of_the_loop() -> None:
    """A port that a whole network talks to is read to the bottom on each readiness: asyncio's
    datagram transport read it one datagram a turn of the loop, so that in a busy simulator
    (N = 1000, two processes on one core) its commands queued for seconds and a third to a half
    of the fleet's OFFBOARD commands went unacknowledged (benchmarks/live.py --ports network);
    a socket per vehicle, each read once a turn, kept up."""

    async def main() -> tuple[int, int]:
        async with NetPort(("127.0.0.1", 0)) as port:
            lanes = [Lane(port, s) for s in (1, 2)]
            for lane in lanes:
                await lane.__aenter__()
            setpoint = mav.Codec(255, 191).encode(mav.velocity_setpoint(1, 0, 1.0, 0.0, 0.0))
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
                for _ in range(100):
                    sender.sendto(setpoint, port.address)  # on loopback: there at once
            for _ in range(3):  # a few turns of the loop
                await asyncio.sleep(0)
            return port.datagrams_in, lanes[0]._queue.qsize()

    datagrams, queued = asyncio.run(main())
    assert datagrams == 100
    assert queued == 100
