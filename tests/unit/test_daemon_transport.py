"""A tick's setpoints packed per address (transport.per_address, send_batch): the datagrams to each
address split back into exactly the frames given to it, in order, none over MAX_DATAGRAM; a
vehicle at its own address gets one frame a datagram, byte for byte; a dropped datagram counts
all its frames; the link's setpoints (send_setpoints) go packed where vehicles share an
address, every frame in the tlog, numbered in sequence per address; and pymavlink, reading a
real socket as mavutil does, parses every setpoint of a packed datagram."""

from __future__ import annotations

import asyncio
import itertools
import socket
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd import mavlink as mav
from swarmd.clock import Clock
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.tlog import Tlog
from swarmd.daemon.transport import (
    Addr,
    Datagram,
    MemoryTransport,
    UdpTransport,
    per_address,
)
from swarmd.datagrams import MAX_DATAGRAM
from swarmd.mavlink import mavutil

ADDRS: list[Addr] = [("10.0.0.1", 14550), ("10.0.0.2", 14550), ("10.0.0.1", 14551)]
KEY = mav.signing_key("pack")


def _split(data: bytes) -> list[bytes]:
    """A datagram's MAVLink 2 frames, by their headers' lengths (and signed flag)."""
    out, pos = [], 0
    while pos < len(data):
        assert data[pos] == 0xFD
        stop = pos + 12 + data[pos + 1] + (13 if data[pos + 2] & 1 else 0)
        assert stop <= len(data), "a frame split across datagrams"
        out.append(data[pos:stop])
        pos = stop
    return out


def _frames(rows: list[tuple[int, int, bool]]) -> tuple[list[bytes], list[Addr]]:
    """(address, text length, signed) -> a STATUSTEXT frame of that size to ADDRS[address]."""
    plain, signed = mav.Codec(255, 191), mav.Codec(255, 191, key=KEY, now=1.8e9)
    frames = [
        (signed if s else plain).encode(mav.build("STATUSTEXT", severity=6, text="x" * n))
        for _, n, s in rows
    ]
    return frames, [ADDRS[a] for a, _, _ in rows]


rows = st.lists(st.tuples(st.integers(0, 2), st.integers(1, 50), st.booleans()), max_size=120)


@settings(max_examples=200, deadline=None)
@given(rows)
def test_the_datagrams_to_each_address_are_its_frames_in_order(plan: Any) -> None:
    frames, addrs = _frames(plan)
    sent = per_address(frames, addrs)
    assert sum(count for _, _, count in sent) == len(frames)
    for where in ADDRS:
        datagrams = [(data, count) for data, addr, count in sent if addr == where]
        assert all(len(data) <= MAX_DATAGRAM for data, _ in datagrams)
        assert all(len(_split(data)) == count for data, count in datagrams)
        got = [f for data, _ in datagrams for f in _split(data)]
        assert got == [f for f, a in zip(frames, addrs, strict=True) if a == where]


@settings(max_examples=100, deadline=None)
@given(rows)
def test_frames_fill_a_datagram_before_the_next(plan: Any) -> None:
    """As few datagrams as fit: the next frame did not fit in the datagram before it."""
    frames, addrs = _frames(plan)
    sent = per_address(frames, addrs)
    for where in ADDRS:
        datagrams = [data for data, addr, _ in sent if addr == where]
        for a, b in itertools.pairwise(datagrams):
            assert len(a) + len(_split(b)[0]) > MAX_DATAGRAM


def test_a_frame_longer_than_a_datagram_goes_whole_and_alone() -> None:
    small, big = bytes([0xFD, 1, 0]) + bytes(10), bytes([0xFD, 250, 0]) + bytes(259)
    long = bytes([0xFD, 250, 0]) + bytes(1500)  # longer than any frame: kept whole all the same
    sent = per_address([small, big, small, long, small], [ADDRS[0]] * 5)
    assert [d for d, _, _ in sent] == [small + big + small, long, small]


def _setpoints(n: int, key: bytes | None = None) -> list[bytes]:
    codec = mav.Codec(255, 191, key=key, now=1.8e9)
    ones = np.ones(n)
    return codec.encode_velocity_setpoints(
        list(range(1, n + 1)), 1234, ones * 3.0, ones * 0.1, ones * 0.0, list(range(n))
    )


def test_vehicles_at_their_own_addresses_get_a_frame_a_datagram_as_before() -> None:
    frames = _setpoints(30)
    addrs: list[Addr] = [("127.0.0.1", 14600 + k) for k in range(30)]
    tx = MemoryTransport()
    asyncio.run(tx.open(2, lambda net, got: None, lambda: None))
    assert tx.send_batch(1, frames, addrs) == 0
    assert tx.sent == [Datagram(1, a, f) for f, a in zip(frames, addrs, strict=True)]


def test_vehicles_at_one_address_get_their_setpoints_packed() -> None:
    frames = _setpoints(100)
    tx = MemoryTransport()
    asyncio.run(tx.open(1, lambda net, got: None, lambda: None))
    assert tx.send_batch(0, frames, [ADDRS[0]] * 100) == 0
    per = MAX_DATAGRAM // len(frames[0])
    assert [len(_split(d.data)) for d in tx.sent] == [per] * (100 // per) + [100 % per]
    assert b"".join(d.data for d in tx.sent) == b"".join(frames)


def test_the_links_setpoints_to_a_shared_address_go_packed_all_in_the_tlog(
    tmp_path: Path,
) -> None:
    router: Addr = ("10.0.0.1", 14550)
    addrs = [router, ("10.0.0.9", 14600), router, router]  # vehicle 2 at its own address
    tx = MemoryTransport()
    with Tlog(tmp_path / "flight.tlog") as tlog:
        link = MavlinkLink(tx, 1, Clock(), tlog=tlog)
        asyncio.run(link.__aenter__())
        ones = np.ones(4)
        for _ in range(2):
            link.send_setpoints(0, addrs, [1, 2, 3, 4], 100, ones, ones * 0, ones * 0)
        assert tlog.frames == link.counts.frames_out == 8
    assert [d.addr for d in tx.sent] == [router, addrs[1]] * 2
    parser = mav.Codec(0, 0)
    got = [[(m.target_system, m.get_seq()) for m in parser.parse(d.data).messages] for d in tx.sent]
    assert got == [[(1, 0), (3, 1), (4, 2)], [(2, 0)], [(1, 3), (3, 4), (4, 5)], [(2, 1)]]


class _FullBuffer:
    """A socket whose send buffer is full for every other datagram."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def sendto(self, data: bytes, addr: Addr) -> int:
        del addr
        self.sent.append(data)
        if len(self.sent) % 2 == 0:
            raise BlockingIOError
        return len(data)


def test_a_datagram_dropped_drops_all_its_frames() -> None:
    frames = _setpoints(60)
    tx = UdpTransport(("127.0.0.1", 0))
    full = _FullBuffer()
    tx._socks = [full]  # type: ignore[list-item]
    tx._transports = [object()]  # type: ignore[list-item]
    dropped = tx.send_batch(0, frames, [ADDRS[0]] * 60)
    counts = [len(_split(d)) for d in full.sent]
    assert dropped == sum(counts[1::2]) > 1


@pytest.mark.integration
@pytest.mark.parametrize("key", [None, KEY])
def test_pymavlink_parses_every_setpoint_of_a_packed_datagram(key: bytes | None) -> None:
    """mavutil's udpin on 127.0.0.1, as a ground station or a router reads swarmd."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    gcs: Any = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    if key is not None:
        gcs.setup_signing(key, sign_outgoing=False)
    frames = _setpoints(80, key)

    async def send() -> int:
        tx = UdpTransport(("127.0.0.1", 0))
        await tx.open(1, lambda net, got: None, lambda: None)
        try:
            return tx.send_batch(0, frames, [("127.0.0.1", port)] * 80)
        finally:
            tx.close()

    try:
        assert asyncio.run(send()) == 0
        got, end = [], time.monotonic() + 5.0
        while len(got) < 80 and time.monotonic() < end:
            msg = gcs.recv_match(type="SET_POSITION_TARGET_LOCAL_NED", blocking=True, timeout=0.5)
            if msg is not None:
                got.append(msg)
    finally:
        gcs.close()
    assert [m.target_system for m in got] == list(range(1, 81))
    assert all(abs(m.vx - 3.0) < 1e-6 for m in got)
    assert all(m.get_signed() == (key is not None) for m in got)


@pytest.mark.integration
def test_a_held_udp_transport_reads_nothing_until_released_then_all_in_order() -> None:
    """What comes once a hold has started waits in the socket's buffer (loop.py's hold before a
    tick's deadline), and is read, every datagram in its order, once released."""
    got: list[bytes] = []

    async def main() -> None:
        tx = UdpTransport(("127.0.0.1", 0))
        await tx.open(1, lambda net, d: got.extend(x for x, _ in d), lambda: None)
        port = tx.ports[0]
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as out:

                async def turns(until: int) -> None:  # loop turns, bounded, until `until` read
                    for _ in range(200):
                        await asyncio.sleep(0.005)
                        if len(got) >= until:
                            return

                tx.hold_from(time.monotonic() + 3600.0)
                out.sendto(b"0", ("127.0.0.1", port))  # before the hold starts: read
                await turns(1)
                tx.hold_from(time.monotonic())
                for k in range(1, 6):
                    out.sendto(b"%d" % k, ("127.0.0.1", port))
                await turns(6)  # time enough to have read them, were it reading
                assert got == [b"0"]
                tx.release()
                await turns(6)
        finally:
            tx.close()

    asyncio.run(main())
    assert got == [b"%d" % k for k in range(6)]
