"""Where swarmd's MAVLink datagrams go: the one seam between the link (codecs, routing, tlog,
link.py) and the wire. `UdpTransport` is one UDP socket per MAVLink network (network k on the
base port + k); `MemoryTransport` keeps every datagram in memory and hands it to a peer (a
simulated fleet in the tests), so the whole daemon runs without a socket.

A transport moves bytes only: it never parses, encodes or routes. A tick's setpoints to one
address (a MAVLink router's or a mesh radio's bridge, reaching many vehicles) go packed, several
whole frames a datagram (`per_address`), as ArduPilot packs its own: MAVLink receivers (pymavlink,
MAVSDK, QGroundControl, mavlink-router) parse a datagram as a byte stream. A vehicle at its own
address (PX4 SITL's layout) gets one frame a datagram, as before."""

from __future__ import annotations

import asyncio
import functools
import logging
import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from swarmd.datagrams import grow_receive_buffer, pack
from swarmd.errors import LinkError

log = logging.getLogger(__name__)

Addr = tuple[str, int]
Receive = Callable[[int, list[tuple[bytes, Addr]]], None]  # (network, [(datagram, sender)])
"""What a transport calls with the datagrams it receives, in order, a burst at a time: one
datagram from UdpTransport, which hands each over as asyncio reads it. Reading a socket in
bursts instead (recvfrom until EAGAIN on readiness, up to 1024) was tried: in single runs of
benchmarks/live.py at N = 254 it cut swarmd's CPU but showed many late ticks (27-48 %, against
0-18 % without, on a shared machine), so it was left out. The reason was found later: a tick's
timer waits behind the reads ready when it fires, and a burst is a longer wait. The hold
before each deadline (`hold_from`, loop.py) now takes the reads off the deadline; bursts have
not been measured again since."""
OnSendError = Callable[[], None]


class Transport(Protocol):
    """Datagrams in and out, per MAVLink network."""

    async def open(self, networks: int, receive: Receive, on_error: OnSendError) -> None:
        """Start receiving on `networks` networks; LinkError if that cannot be."""

    def close(self) -> None: ...

    def hold_from(self, when: float) -> None:
        """From `when` (time.monotonic seconds) on, hand nothing over until `release`: what
        arrives meanwhile waits, in order (in the sockets' receive buffers)."""

    def release(self) -> None:
        """Hand over what was held, in order, and read again."""

    @property
    def ports(self) -> list[int]:
        """The local port of each network, for the log."""

    def sendto(self, network: int, data: bytes, addr: Addr, *, buffered: bool = False) -> bool:
        """Send one datagram; False if it was dropped (a full send buffer drops it, as UDP
        does, unless `buffered`: then it waits in the loop's buffer)."""

    def send_batch(self, network: int, frames: list[bytes], addrs: list[Addr]) -> int:
        """frames[k] to addrs[k], unbuffered (a tick's setpoints), packed per address
        (`per_address`); how many frames were dropped (a datagram dropped drops all of them)."""


def per_address(frames: list[bytes], addrs: list[Addr]) -> list[tuple[bytes, Addr, int]]:
    """frames[k] to addrs[k] as datagrams: (bytes, address, frames in it). The frames to one
    address go in the order given, packed (swarmd.datagrams.pack: as many whole frames a
    datagram as fit in MAX_DATAGRAM); the addresses in the order of their first frames. An
    address given one frame gets that frame as its datagram."""
    if len(set(addrs)) == len(addrs):  # every vehicle at its own address: one frame each
        return [(frame, addr, 1) for frame, addr in zip(frames, addrs, strict=True)]
    to: dict[Addr, list[bytes]] = {}
    for frame, addr in zip(frames, addrs, strict=True):
        to.setdefault(addr, []).append(frame)
    return [(data, addr, count) for addr, run in to.items() for data, count in pack(run)]


@dataclass(slots=True)
class Hold:
    """From `at` (time.monotonic seconds) on, what arrives waits, in order, until released
    (`Transport.hold_from`)."""

    at: float = math.inf
    held: list[tuple[int, bytes, Addr]] = field(default_factory=list)  # (network, data, sender)

    def keeps(self, network: int, data: bytes, sender: Addr) -> bool:
        """Whether the hold has started, and keeps this datagram."""
        if self.at == math.inf or self.at > time.monotonic():  # no clock read when not held
            return False
        self.held.append((network, data, sender))
        return True

    def release(self, receive: Receive | None) -> None:
        """What was held to `receive` (None: dropped), in order; nothing held from now on."""
        held, self.held, self.at = self.held, [], math.inf
        if receive is not None:
            for network, data, sender in held:
                receive(network, [(data, sender)])


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, receive: Receive, on_error: OnSendError, network: int, hold: Hold) -> None:
        self.receive = receive
        self.on_error = on_error
        self.network = network
        self.hold = hold
        self.transport: asyncio.BaseTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        sender = (str(addr[0]), int(addr[1]))
        if not self.hold.keeps(self.network, data, sender):
            self.receive(self.network, [(data, sender)])
        elif isinstance(self.transport, asyncio.ReadTransport):  # asyncio's selector loops
            self.transport.pause_reading()  # out of the selector: the kernel keeps the rest

    def error_received(self, exc: Exception) -> None:
        del exc  # ICMP unreachable from a vehicle that went away: UDP is fire and forget
        self.on_error()


class UdpTransport:
    """One UDP socket per network, bound at `listen` port + k."""

    def __init__(self, listen: Addr) -> None:
        self.listen = listen
        self._transports: list[asyncio.DatagramTransport] = []
        self._socks: list[socket.socket] = []  # the transports' sockets, for direct sends
        self._hold = Hold()
        self._receive: Receive | None = None

    async def open(self, networks: int, receive: Receive, on_error: OnSendError) -> None:
        loop = asyncio.get_running_loop()
        host, port = self.listen
        self._receive = receive
        try:
            for k in range(networks):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self._socks.append(sock)
                sock.setblocking(False)
                grow_receive_buffer(sock)
                sock.bind((host, port + k))
                transport, _ = await loop.create_datagram_endpoint(
                    functools.partial(_Protocol, receive, on_error, k, self._hold), sock=sock
                )
                self._transports.append(transport)
        except OSError as exc:
            self.close()
            where = f"udp:{host}:{port + len(self._transports)}"
            raise LinkError(f"--listen: cannot bind {where}: {exc.strerror}") from None

    def close(self) -> None:
        for transport in self._transports:
            transport.close()
        for sock in self._socks[len(self._transports) :]:
            sock.close()  # bound but never handed to a transport
        self._transports = []
        self._socks = []
        self._receive = None
        self._hold.release(None)  # what was held goes with the sockets

    def hold_from(self, when: float) -> None:
        self._hold.at = when

    def release(self) -> None:
        self._hold.release(self._receive)
        for transport in self._transports:
            if isinstance(transport, asyncio.ReadTransport):
                transport.resume_reading()  # a no-op for a socket that was not paused

    @property
    def ports(self) -> list[int]:
        return [int(t.get_extra_info("sockname")[1]) for t in self._transports]

    def sendto(self, network: int, data: bytes, addr: Addr, *, buffered: bool = False) -> bool:
        if network >= len(self._transports):
            return False
        if buffered:
            self._transports[network].sendto(data, addr)
            return True
        try:  # straight to the socket: a tick's setpoints are hundreds of datagrams
            self._socks[network].sendto(data, addr)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            return False
        return True

    def send_batch(self, network: int, frames: list[bytes], addrs: list[Addr]) -> int:
        if network >= len(self._transports):
            return len(frames)
        send = self._socks[network].sendto
        dropped = 0
        for data, addr, count in per_address(frames, addrs):
            try:
                send(data, addr)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                dropped += count
        return dropped


@dataclass(frozen=True, slots=True)
class Datagram:
    """One datagram swarmd sent: on which network, to whom, the bytes."""

    network: int
    addr: Addr
    data: bytes


Peer = Callable[[Datagram], None]


class MemoryTransport:
    """Datagrams in memory: every one sent is kept in `sent` and handed to `peer` (if any);
    `inject` delivers one to swarmd as if it came from `addr`."""

    def __init__(self, peer: Peer | None = None, first_port: int = 14540) -> None:
        self.peer = peer
        self.first_port = first_port
        self.sent: list[Datagram] = []
        self._receive: Receive | None = None
        self._networks = 0
        self._hold = Hold()

    async def open(self, networks: int, receive: Receive, on_error: OnSendError) -> None:
        del on_error  # nothing is ever unreachable in memory
        self._networks = networks
        self._receive = receive

    def close(self) -> None:
        self._receive = None
        self._hold.release(None)

    def hold_from(self, when: float) -> None:
        self._hold.at = when

    def release(self) -> None:
        self._hold.release(self._receive)

    @property
    def ports(self) -> list[int]:
        return [self.first_port + k for k in range(self._networks)]

    def sendto(self, network: int, data: bytes, addr: Addr, *, buffered: bool = False) -> bool:
        del buffered
        if self._receive is None or network >= self._networks:
            return False
        datagram = Datagram(network, addr, data)
        self.sent.append(datagram)
        if self.peer is not None:
            self.peer(datagram)
        return True

    def send_batch(self, network: int, frames: list[bytes], addrs: list[Addr]) -> int:
        datagrams = per_address(frames, addrs)
        return sum(count for data, addr, count in datagrams if not self.sendto(network, data, addr))

    def inject(self, network: int, addr: Addr, data: bytes) -> None:
        """A datagram arriving at swarmd's port of `network` from `addr` (dropped when the
        transport is not open, as a closed socket drops it; held, in order, while held)."""
        if self._receive is not None and not self._hold.keeps(network, data, addr):
            self._receive(network, [(data, addr)])
