"""Where bytes go. `Transport` is the interface the runner talks to; `MemoryTransport` keeps
what was sent (tests); `UdpEndpoint` is one vehicle's UDP socket, answering whoever talks to it
plus a fixed remote (where swarmd or a ground station listens). Talking is sending a frame the
vehicle accepts (`heard`, told by the runner once parsed; signed, with signing on): garbage or
a frame refused makes no peer, so no stranger is streamed the vehicle's telemetry for one
datagram of garbage, nor (with signing) for anything it could forge. A silent
endpoint (a link fault) drops and counts every datagram either way, as a radio out of range
would. An impaired endpoint passes each datagram, either way, through its direction's chain of
channels (sim_autopilot.faults.fates: lost, delayed on the simulated clock, duplicated), so the
far end sees a real lossy link; a closed one (a dead process) has no socket until reopened on
the same port, as a restarted PX4 SITL binds its port again. Its socket operations are its
`_open`, `_shut`, `closed`, `address` and `_sendto`: a vehicle's lane of a port shared by its
network (sim_autopilot.netport) replaces those only."""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Callable
from types import TracebackType
from typing import Protocol

import numpy as np

from sim_autopilot.faults import Channel, fates

Addr = tuple[str, int]

MAX_PEERS = 8  # peers heard from, beyond the fixed remote; the least recently heard goes first
QUEUE_SIZE = 256  # datagrams waiting to be handled; beyond this they are dropped and counted


def local_address(remote: Addr) -> str:
    """The address of this host the kernel would send from to reach `remote` (its route's
    source): where a vehicle's socket binds, so that it works as well on loopback as from
    another host (binding to the remote's own address fails there). Nothing is sent."""
    family = socket.AF_INET6 if ":" in remote[0] else socket.AF_INET
    with socket.socket(family, socket.SOCK_DGRAM) as probe:
        try:
            probe.connect(remote)
        except OSError:  # no route now: let the bind say so, as before
            return remote[0]
        return str(probe.getsockname()[0])


class Transport(Protocol):
    """Sends datagrams: to one address, or to every known peer."""

    def send(self, data: bytes, addr: Addr) -> None: ...
    def broadcast(self, data: bytes) -> None: ...
    def heard(self, addr: Addr) -> None: ...


class MemoryTransport:
    """A Transport that records datagrams; broadcast ones carry addr None."""

    def __init__(self) -> None:
        self.sent: list[tuple[bytes, Addr | None]] = []
        self.peers: list[Addr] = []  # who was heard, in order

    def heard(self, addr: Addr) -> None:
        self.peers.append(addr)

    def send(self, data: bytes, addr: Addr) -> None:
        self.sent.append((data, addr))

    def broadcast(self, data: bytes) -> None:
        self.sent.append((data, None))


class Receiver(Protocol):
    """What a socket's protocol hands its datagrams and errors to."""

    send_errors: int

    def _received(self, data: bytes, addr: Addr) -> None: ...


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, endpoint: Receiver) -> None:
        self._endpoint = endpoint

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        self._endpoint._received(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        del exc
        # ICMP port-unreachable from a peer that went away: UDP is fire and forget.
        self._endpoint.send_errors += 1


class UdpEndpoint:
    """`async with UdpEndpoint(("127.0.0.1", 0), remote) as ep:` then `await ep.recv()`,
    `ep.send(data, addr)`, `ep.broadcast(data)` (to the remote and every peer heard from)."""

    def __init__(self, bind: Addr, remote: Addr | None = None, also: tuple[Addr, ...] = ()) -> None:
        self._bind = bind
        self.remote = remote
        self.also = also  # further fixed destinations (a ground station's --gcs link)
        self._peers: dict[Addr, None] = {}  # insertion order = least recently heard first
        self._queue: asyncio.Queue[tuple[bytes, Addr]] = asyncio.Queue(QUEUE_SIZE)
        self._transport: asyncio.DatagramTransport | None = None
        self.dropped = 0
        self.send_errors = 0
        self.silent = False  # a link fault: nothing arrives, nothing leaves
        self.fault_dropped_in = 0  # by silence or loss, to the vehicle
        self.fault_dropped_out = 0  # from it
        self.fault_duplicated = 0  # extra copies delivered, either way
        # The impairment, set by the fault injector: each direction's chain and generator;
        # delays are simulated seconds, `time_scale` of them per wall second.
        self.chain_in: tuple[Channel, ...] = ()
        self.chain_out: tuple[Channel, ...] = ()
        self.rng_in = np.random.default_rng(0)
        self.rng_out = np.random.default_rng(1)
        self.time_scale = 1.0
        self._bound: Addr | None = None  # the port taken at first open, kept across reopening

    async def __aenter__(self) -> UdpEndpoint:
        await self._open()
        return self

    async def _open(self) -> None:
        """The socket operations (a lane of a shared port, sim_autopilot.netport, has its own):
        bind, the first time `_bind`, then the same port again."""
        loop = asyncio.get_running_loop()
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: _Protocol(self), local_addr=self._bound or self._bind
        )
        self._bound = self.address

    def _shut(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the socket (a dead process): nothing is received or sent, the datagrams
        waiting and the peers heard are forgotten."""
        self._shut()
        self._peers.clear()
        while not self._queue.empty():
            self._queue.get_nowait()

    @property
    def closed(self) -> bool:
        """Whether the socket is closed."""
        return self._transport is None

    async def reopen(self) -> None:
        """Bind the port of the first opening again (a restarted process)."""
        if self.closed:
            await self._open()

    @property
    def address(self) -> Addr:
        """The bound (host, port)."""
        if self._transport is None:
            raise RuntimeError("UdpEndpoint is not open")
        host, port = self._transport.get_extra_info("sockname")[:2]
        return str(host), int(port)

    @property
    def peers(self) -> tuple[Addr, ...]:
        """Where a broadcast goes: the fixed remote, then the peers heard from."""
        fixed = (() if self.remote is None else (self.remote,)) + self.also
        return fixed + tuple(p for p in self._peers if p not in fixed)

    def _later(self, delays: tuple[float, ...], call: Callable[[bytes, Addr], None],
               data: bytes, addr: Addr) -> None:  # fmt: skip
        """`call(data, addr)` once per delay (simulated s), at once for none."""
        self.fault_duplicated += max(0, len(delays) - 1)
        for delay in delays:
            if delay <= 0.0:
                call(data, addr)
            else:
                asyncio.get_running_loop().call_later(delay / self.time_scale, call, data, addr)

    def _received(self, data: bytes, addr: Addr) -> None:
        if self.silent:  # never arrived: nor is its sender heard from
            self.fault_dropped_in += 1
            return
        if self.chain_in:
            delays = fates(self.rng_in, self.chain_in)
            if not delays:
                self.fault_dropped_in += 1
            self._later(delays, self._enqueue, data, addr)
            return
        self._enqueue(data, addr)

    def _enqueue(self, data: bytes, addr: Addr) -> None:
        if self.closed:  # arrived after the process died
            return
        try:
            self._queue.put_nowait((data, addr))
        except asyncio.QueueFull:
            self.dropped += 1

    def heard(self, addr: Addr) -> None:
        """`addr` sent a frame the vehicle accepted: a peer, streamed to from now on."""
        self._peers.pop(addr, None)
        self._peers[addr] = None
        if len(self._peers) > MAX_PEERS:
            del self._peers[next(iter(self._peers))]

    async def recv(self) -> tuple[bytes, Addr]:
        """The next datagram and who sent it."""
        return await self._queue.get()

    def send(self, data: bytes, addr: Addr) -> None:
        if self.closed:  # a dead process sends nothing
            return
        if self.silent:
            self.fault_dropped_out += 1
            return
        if self.chain_out:
            delays = fates(self.rng_out, self.chain_out)
            if not delays:
                self.fault_dropped_out += 1
            self._later(delays, self._sendto, data, addr)
            return
        self._sendto(data, addr)

    def _sendto(self, data: bytes, addr: Addr) -> None:
        if self._transport is not None:
            self._transport.sendto(data, addr)

    def broadcast(self, data: bytes) -> None:
        for addr in self.peers:
            self.send(data, addr)
