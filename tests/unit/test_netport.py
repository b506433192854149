"""A MAVLink network behind one port (sim_autopilot.netport): frames split and routed by their
target system, packed per destination on the way out, each vehicle's faults its own. The port's
socket is replaced by memory here (tests/integration/test_netport_udp.py has the real one)."""

from __future__ import annotations

import asyncio
import itertools
import struct
from collections.abc import Awaitable, Callable
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import all as dialect  # type: ignore[import-untyped]
from pymavlink.generator.mavcrc import x25crc  # type: ignore[import-untyped]

from sim_autopilot.cli import PORTS, build_parser
from sim_autopilot.faults import Channel, Delay
from sim_autopilot.fleet import FleetHost
from sim_autopilot.netport import (
    KINDS,
    Lane,
    NetPort,
    NetworkPorts,
    VehiclePorts,
    split,
)
from sim_autopilot.transport import Addr
from swarmd import mavlink as mav
from swarmd.datagrams import MAX_DATAGRAM, pack
from tests.integration.small import small_mission

SWARMD: Addr = ("127.0.0.1", 14540)
GCS: Addr = ("127.0.0.1", 14550)
KEY = mav.signing_key("lanes")


class MemoryPort(NetPort):
    """A NetPort whose socket is a list of what it sent."""

    def __init__(self) -> None:
        super().__init__(("127.0.0.1", 0))
        self.sent: list[tuple[bytes, Addr]] = []
        self._up = False

    async def _open(self) -> None:
        self._up = True

    def _shut(self) -> None:
        self._up = False

    @property
    def closed(self) -> bool:
        return not self._up

    @property
    def address(self) -> Addr:
        return ("127.0.0.1", 24680)

    def _sendto(self, data: bytes, addr: Addr) -> None:
        self.sent.append((data, addr))


def run(body: Callable[[MemoryPort, dict[int, Lane]], Awaitable[None]], sysids: range) -> None:
    """`body(port, lanes)` on an event loop, lanes `sysids` open on a memory port."""

    async def main() -> None:
        async with MemoryPort() as port:
            lanes = {s: Lane(port, s, SWARMD, (GCS,)) for s in sysids}
            for lane in lanes.values():
                await lane.__aenter__()
            await body(port, lanes)

    asyncio.run(main())


def v2(msgid: int, payload: bytes, seq: int = 0, sig: bytes | None = None) -> bytes:
    """A MAVLink 2 frame built here (the CRC by pymavlink's x25crc), signed if `sig` is given."""
    head = bytes([0xFD, len(payload), 1 if sig else 0, 0, seq, 255, 190]) + msgid.to_bytes(
        3, "little"
    )
    crc = x25crc(head[1:] + payload)
    crc.accumulate(bytes([dialect.mavlink_map[msgid].crc_extra]))
    return head + payload + crc.crc.to_bytes(2, "little") + (sig or b"")


def v1(msgid: int, payload: bytes, seq: int = 0) -> bytes:
    head = bytes([0xFE, len(payload), seq, 255, 190, msgid])
    crc = x25crc(head[1:] + payload)
    crc.accumulate(bytes([dialect.mavlink_map[msgid].crc_extra]))
    return head + payload + crc.crc.to_bytes(2, "little")


frames = st.one_of(
    st.builds(
        v2,
        st.sampled_from(sorted(KINDS)),
        st.binary(max_size=255),
        st.integers(0, 255),
        st.one_of(st.none(), st.binary(min_size=13, max_size=13)),
    ),
    st.builds(v1, st.sampled_from(sorted(k for k in KINDS if k < 256)), st.binary(max_size=255)),
)
destinations = st.sampled_from([SWARMD, GCS, ("10.0.0.7", 14550)])


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(destinations, frames), max_size=60))
def test_frames_queued_in_a_turn_leave_packed_per_destination_in_order(
    queued: list[tuple[Addr, bytes]],
) -> None:
    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        del lanes
        for addr, frame in queued:
            port.queue(frame, addr)
        assert port.sent == []  # nothing before the turn ends
        await asyncio.sleep(0)

    port_sent: list[tuple[bytes, Addr]] = []

    async def capture(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        await body(port, lanes)
        port_sent.extend(port.sent)

    run(capture, range(0))
    for addr in {a for a, _ in queued}:
        datagrams = [d for d, a in port_sent if a == addr]
        back = []
        for d in datagrams:
            assert len(d) <= MAX_DATAGRAM
            found, garbage, runs = split(d)
            assert (garbage, runs) == (0, 0)
            back += [d[i:j] for i, j, _ in found]
        assert back == [f for a, f in queued if a == addr]
        # Packed: no two neighbouring datagrams would have fitted in one.
        for first, second in itertools.pairwise(datagrams):
            start, stop, _ = split(second)[0][0]
            assert len(first) + stop - start > MAX_DATAGRAM


def test_a_part_bigger_than_the_limit_goes_alone() -> None:
    assert pack([b"a" * 10, b"b" * 30, b"c" * 5], limit=20) == [
        (b"a" * 10, 1),
        (b"b" * 30, 1),
        (b"c" * 5, 1),
    ]
    assert pack([b"a" * 10, b"b" * 10, b"c"], limit=20) == [(b"a" * 10 + b"b" * 10, 2), (b"c", 1)]


def command_long(target: int, command: int = 400) -> Any:
    return mav.build("COMMAND_LONG", target_system=target, target_component=1 if target else 0,
                     command=command, confirmation=0, param1=1.0, param2=0.0, param3=0.0,
                     param4=0.0, param5=0.0, param6=0.0, param7=0.0)  # fmt: skip


def heartbeat() -> Any:
    return mav.build("HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0,
                     system_status=4, mavlink_version=3)  # fmt: skip


def received(lane: Lane, key: bytes | None = None) -> list[list[tuple[str, int]]]:
    """Each datagram waiting at `lane`, as the vehicle's codec parses it: (type, target)."""
    out = []
    while not lane._queue.empty():
        data, sender = lane._queue.get_nowait()
        assert sender == SWARMD
        parsed = mav.Codec(lane.sysid, key=key).parse(data)
        assert (parsed.errors, parsed.bad_signatures) == (0, 0)
        out.append([(m.get_type(), getattr(m, "target_system", -1)) for m in parsed.messages])
    return out


def test_every_frame_reaches_the_lanes_it_is_for_and_only_those() -> None:
    swarmd = mav.Codec(255, compid=190)
    cmd3 = swarmd.encode(command_long(3))
    param2 = swarmd.encode(mav.build("PARAM_REQUEST_READ", target_system=2, target_component=1,
                                     param_id="MPC_XY_VEL_MAX", param_index=-1))  # fmt: skip
    setpoint4 = swarmd.encode(mav.velocity_setpoint(4, 1000, 2.0, 0.1, 0.0))
    # A MAVLink 2 payload loses its trailing zero bytes: only a target of 0 can be cut off
    # (COMMAND_LONG's target_system, target_component and confirmation are its last bytes).
    to_all = swarmd.encode(command_long(0))
    assert to_all[1] < dialect.MAVLink_command_long_message.unpacker.size - 2
    beat = swarmd.encode(heartbeat())
    stranger = swarmd.encode(command_long(9))
    cmd3_v1 = v1(76, struct.pack("<7fHBBB", 1, 0, 0, 0, 0, 0, 0, 400, 3, 1, 0))
    junk = b"no frame \xfd\x05here"
    datagram = (junk + cmd3 + param2 + setpoint4 + junk + to_all + beat + stranger + cmd3_v1
                + setpoint4[:20])  # fmt: skip

    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        port._received(datagram, SWARMD)
        everyone = [("COMMAND_LONG", 0), ("HEARTBEAT", -1)]
        assert received(lanes[1]) == [everyone]
        assert received(lanes[2]) == [[("PARAM_REQUEST_READ", 2), *everyone]]
        assert received(lanes[3]) == [[("COMMAND_LONG", 3), *everyone, ("COMMAND_LONG", 3)]]
        assert received(lanes[4]) == [[("SET_POSITION_TARGET_LOCAL_NED", 4), *everyone]]
        assert port.report() == {
            "port_datagrams_in": 1,
            "port_frames_in": 7,
            "port_datagrams_out": 0,
            "port_frames_out": 0,
            "port_garbage_bytes": 2 * len(junk) + 20,
            "port_garbage_runs": 3,
            "port_frames_to_no_vehicle": 1,
            "port_frames_to_all": 2,
            "port_send_errors": 0,
        }

    run(body, range(1, 5))


def test_a_datagram_of_garbage_reaches_no_lane() -> None:
    swarmd = mav.Codec(255)
    frame = bytearray(swarmd.encode(command_long(0)))
    frame[-1] ^= 0xFF  # a bad CRC: not a frame
    garbage = bytes(range(256)) * 5 + bytes(frame)

    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        port._received(garbage, SWARMD)
        assert all(lane._queue.empty() for lane in lanes.values())
        assert (port.garbage_bytes, port.garbage_runs, port.frames_in) == (len(garbage), 1, 0)

    run(body, range(1, 4))


def test_signed_frames_routed_together_still_verify_at_the_vehicle() -> None:
    swarmd = mav.Codec(255, key=KEY)
    datagram = swarmd.encode(command_long(2)) + swarmd.encode(heartbeat())
    datagram += swarmd.encode(command_long(3, 176))

    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        port._received(datagram, SWARMD)
        assert received(lanes[2], KEY) == [[("COMMAND_LONG", 2), ("HEARTBEAT", -1)]]
        assert received(lanes[3], KEY) == [[("HEARTBEAT", -1), ("COMMAND_LONG", 3)]]

    run(body, range(2, 4))


def test_a_silent_lane_loses_its_own_frames_only() -> None:
    swarmd = mav.Codec(255)
    datagram = swarmd.encode(command_long(1)) + swarmd.encode(command_long(2))
    datagram += swarmd.encode(heartbeat())

    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        lanes[2].silent = True
        port._received(datagram, SWARMD)
        assert received(lanes[1]) == [[("COMMAND_LONG", 1), ("HEARTBEAT", -1)]]
        assert received(lanes[2]) == []
        assert lanes[2].fault_dropped_in == 1
        for sysid, lane in lanes.items():
            lane.broadcast(mav.Codec(sysid).encode(heartbeat()))
        await asyncio.sleep(0)
        # Lane 1's frame, once to swarmd and once to the ground station; lane 2's to neither.
        assert [(split(d)[0][0][1], a) for d, a in port.sent] == [(21, SWARMD), (21, GCS)]
        assert [d[5] for d, _ in port.sent] == [1, 1]
        assert lanes[2].fault_dropped_out == 2

    run(body, range(1, 3))


def test_a_delayed_lane_delays_its_own_frames_only() -> None:
    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        lanes[1].chain_out = (Channel(delay=Delay(0.05, 0.0)),)
        for sysid, lane in lanes.items():
            lane.send(mav.Codec(sysid).encode(heartbeat()), SWARMD)
        await asyncio.sleep(0)
        assert [d[5] for d, _ in port.sent] == [2]
        await asyncio.sleep(0.1)
        assert [d[5] for d, _ in port.sent] == [2, 1]

    run(body, range(1, 3))


def test_many_lanes_frames_share_datagrams_to_each_destination() -> None:
    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        for sysid, lane in lanes.items():
            lane.broadcast(mav.Codec(sysid).encode(heartbeat()))
        await asyncio.sleep(0)
        for addr in (SWARMD, GCS):
            datagrams = [d for d, a in port.sent if a == addr]
            senders = [d[i + 5] for d in datagrams for i, _, _ in split(d)[0]]
            assert senders == list(range(1, 101))
            assert len(datagrams) == -(-100 * 21 // MAX_DATAGRAM)
        assert port.report()["port_frames_out"] == 200

    run(body, range(1, 101))


def test_a_closed_lane_neither_sends_nor_receives_and_reopens_on_the_same_port() -> None:
    swarmd = mav.Codec(255)
    datagram = swarmd.encode(command_long(1)) + swarmd.encode(heartbeat())

    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        lane = lanes[1]
        lane.heard(("127.0.0.1", 5000))
        lane.close()
        assert lane.closed
        port._received(datagram, SWARMD)
        assert received(lane) == []
        assert port.frames_to_no_vehicle == 1
        assert received(lanes[2]) == [[("HEARTBEAT", -1)]]
        lane.broadcast(mav.Codec(1).encode(heartbeat()))
        await asyncio.sleep(0)
        assert port.sent == []
        await lane.reopen()
        assert not lane.closed
        assert lane.address == port.address
        port._received(datagram, SWARMD)
        assert received(lane) == [[("COMMAND_LONG", 1), ("HEARTBEAT", -1)]]
        assert lane.peers == (SWARMD, GCS)  # the peers heard before its death are forgotten
        assert lanes[2].peers == (SWARMD, GCS)

    run(body, range(1, 3))


def test_two_lanes_of_one_system_id_on_a_port_are_refused() -> None:
    async def body(port: MemoryPort, lanes: dict[int, Lane]) -> None:
        del lanes
        with pytest.raises(ValueError, match="system id 1 has a lane already"):
            await Lane(port, 1, SWARMD).__aenter__()

    run(body, range(1, 2))


def test_the_command_line_chooses_the_ports_a_socket_each_by_default() -> None:
    parser = build_parser()
    assert parser.parse_args(["--mission", "m.json"]).ports == "vehicle"
    assert parser.parse_args(["--mission", "m.json", "--ports", "network"]).ports == "network"
    with pytest.raises(SystemExit):
        parser.parse_args(["--mission", "m.json", "--ports", "radio"])
    assert isinstance(PORTS["vehicle"](), VehiclePorts)
    assert isinstance(PORTS["network"](), NetworkPorts)
    host = FleetHost(small_mission("ports", 10.0), SWARMD)
    assert isinstance(host.ports, VehiclePorts)
    assert not [k for k in host.report() if k.startswith("port_")]  # today's stats line
