"""The vehicles of a MAVLink network behind one UDP port (sim-autopilot --ports network), as a
large swarm is reached in the field: through a radio's bridge or a MAVLink router, one address
per network, several frames per datagram (ArduPilot packs frames so; pymavlink, MAVSDK and
QGroundControl parse a datagram as a byte stream).

A `NetPort` is the network's socket. Inbound, it splits each datagram into whole MAVLink frames
(the marker, the length, a known message id, the CRC with its CRC extra: what pymavlink checks
before it decodes); bytes in no whole frame are dropped and counted, never handed to every
vehicle. A frame goes to the vehicle its target_system names, read at the offset pymavlink's
dialect gives (no decoding: SET_POSITION_TARGET_LOCAL_NED, a thousand a tick, is routed by one
byte), to every vehicle of the network when the target is 0 or its type has none (a HEARTBEAT
of swarmd or a ground station is heard by all, as on a radio), and is dropped and counted when
it names no vehicle up behind this port. A vehicle gets the frames of one datagram for it as
one datagram, in order, with the true sender. Outbound, what the vehicles send in one turn of
the event loop is packed per destination, in order, into datagrams of at most MAX_DATAGRAM
bytes (under an Ethernet MTU after the IP and UDP headers), flushed at the end of the turn.

Each vehicle keeps its own `Lane`: a UdpEndpoint (its peers, faults, queue, death and restart,
each rule written once in sim_autopilot.transport) whose socket operations are the port's.
`VehiclePorts` and `NetworkPorts` open a host's endpoints one way or the other.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Protocol

from fastcrc.crc16 import mcrf4xx

from sim_autopilot.transport import Addr, UdpEndpoint
from swarmd import mavlink as mav
from swarmd.datagrams import (
    HEADER_V1,
    HEADER_V2,
    SIGNED,
    V1,
    V2,
    frame_end,
    grow_receive_buffer,
    pack,
)
from swarmd.mavlink_bulk import payload_dtype

log = logging.getLogger(__name__)


NO_TARGET = -1  # the type has no target_system: every vehicle hears it
READ_BURST = 256  # datagrams read from a port per readiness, at most (see NetPort._drain)
RECV_MAX = 65535  # bytes: any UDP datagram


def _target_offsets() -> dict[int, tuple[bytes, int]]:
    """Message id -> (CRC extra, offset of target_system in the payload or NO_TARGET), from
    the dialect's wire layouts (swarmd.mavlink_bulk.payload_dtype), once."""
    out = {}
    for name in mav.message_names():
        layout, fields = mav.wire_layout(name), payload_dtype(name).fields
        assert fields is not None
        offset = int(fields["target_system"][1]) if "target_system" in fields else NO_TARGET
        out[layout.msgid] = (bytes([layout.crc_extra]), offset)
    return out


KINDS = _target_offsets()


def split(data: bytes) -> tuple[list[tuple[int, int, int]], int, int]:
    """The whole frames of a datagram as (start, stop, target) (target: the system id it names,
    0 for all, NO_TARGET for a type without one), the bytes in no whole frame and the runs of
    them (garbage between frames, a truncated frame). A MAVLink 2 payload is cut after its last
    non-zero byte: a target cut off reads 0, as the receiver's zero-fill reads it."""
    frames: list[tuple[int, int, int]] = []
    kinds = KINDS
    garbage = runs = 0
    junk = False  # in a run of garbage
    pos, end = 0, len(data)
    while pos < end:
        stop, kind = frame_end(data, pos), None  # no whole frame here unless a kind is found
        if stop and stop <= end:
            plen = data[pos + 1]
            if data[pos] == V1:
                body = pos + HEADER_V1 + plen
                kind = kinds.get(data[pos + 5])
            elif not data[pos + 2] & ~SIGNED:
                body = pos + HEADER_V2 + plen
                kind = kinds.get(data[pos + 7] | data[pos + 8] << 8 | data[pos + 9] << 16)
        if (
            kind is not None
            and mcrf4xx(kind[0], mcrf4xx(data[pos + 1 : body])) == data[body] | data[body + 1] << 8
        ):
            offset = kind[1]
            at = body - plen + offset
            target = NO_TARGET if offset < 0 else (data[at] if offset < plen else 0)
            frames.append((pos, stop, target))
            pos, junk = stop, False
            continue
        # Not a frame: skip to the next marker (a frame's bytes may hide one: look again there).
        nxt = min((i for i in (data.find(V2, pos + 1), data.find(V1, pos + 1)) if i >= 0),
                  default=end)  # fmt: skip
        garbage += nxt - pos
        runs += 0 if junk else 1
        pos, junk = nxt, True
    return frames, garbage, runs


class NetPort:
    """One MAVLink network's UDP socket, shared by its vehicles' lanes (by system id)."""

    def __init__(self, bind: Addr, network: int = 0) -> None:
        self._bind = bind
        self.network = network
        self.lanes: dict[int, Lane] = {}  # the lanes up, by system id
        self._sock: socket.socket | None = None
        self._out: dict[Addr, list[bytes]] = {}  # this turn's frames per destination
        self._flush_due = False
        self.send_errors = 0
        self.datagrams_in = 0
        self.frames_in = 0
        self.datagrams_out = 0
        self.frames_out = 0
        self.garbage_bytes = 0  # in no whole frame: dropped
        self.garbage_runs = 0  # stretches of them (junk between frames, a truncated frame)
        self.frames_to_no_vehicle = 0  # naming a system id not up behind this port
        self.frames_to_all = 0  # for every vehicle (no target, or 0): one parse per vehicle each

    async def __aenter__(self) -> NetPort:
        await self._open()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if not self.closed:
            self._flush()
        self._shut()

    # The socket operations, the only ones (tests replace them by memory).
    async def _open(self) -> None:
        family = socket.AF_INET6 if ":" in self._bind[0] else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            grow_receive_buffer(sock)  # a network's setpoints and commands all come here
            sock.bind(self._bind)
        except OSError:
            sock.close()
            raise
        self._sock = sock
        asyncio.get_running_loop().add_reader(sock.fileno(), self._drain)

    def _drain(self) -> None:
        """What the socket holds, up to READ_BURST datagrams: asyncio's datagram transport
        reads one a turn of the loop, and a port a whole network talks to, read so in a busy
        simulator, fell seconds behind (commands unacknowledged) where a socket per vehicle,
        each read once a turn, kept up."""
        sock = self._sock
        for _ in range(READ_BURST):
            if sock is None:
                return
            try:
                data, addr = sock.recvfrom(RECV_MAX)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP unreachable from a peer that went away: UDP forgets it
                self.send_errors += 1
                continue
            self._received(data, (str(addr[0]), int(addr[1])))
            sock = self._sock  # a lane's handling may have closed the port

    def _shut(self) -> None:
        if self._sock is not None:
            with contextlib.suppress(RuntimeError):  # the loop is already closed
                asyncio.get_running_loop().remove_reader(self._sock.fileno())
            self._sock.close()
            self._sock = None

    @property
    def closed(self) -> bool:
        """Whether the socket is closed."""
        return self._sock is None

    def _sendto(self, data: bytes, addr: Addr) -> None:
        if self._sock is None:
            return
        try:
            self._sock.sendto(data, addr)
        except OSError:  # a full buffer, or unreachable: dropped, as UDP drops it
            self.send_errors += 1

    @property
    def address(self) -> Addr:
        """The bound (host, port)."""
        if self._sock is None:
            raise RuntimeError("NetPort is not open")
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def attach(self, lane: Lane) -> None:
        """`lane` is up: the frames for its system id go to it."""
        if self.lanes.get(lane.sysid, lane) is not lane:
            raise ValueError(f"network {self.network}: system id {lane.sysid} has a lane already")
        self.lanes[lane.sysid] = lane

    def detach(self, lane: Lane) -> None:
        """`lane` is down (its vehicle's process died): nothing goes to it."""
        if self.lanes.get(lane.sysid) is lane:
            del self.lanes[lane.sysid]

    def _received(self, data: bytes, addr: Addr) -> None:
        self.datagrams_in += 1
        frames, garbage, runs = split(data)
        self.garbage_bytes += garbage
        self.garbage_runs += runs
        self.frames_in += len(frames)
        lanes = self.lanes
        to: dict[int, list[bytes]] = {}
        for start, stop, target in frames:
            frame = data[start:stop]
            if target <= 0:
                self.frames_to_all += 1
                for sysid in lanes:
                    to.setdefault(sysid, []).append(frame)
            elif target in lanes:
                to.setdefault(target, []).append(frame)
            else:
                self.frames_to_no_vehicle += 1
        for sysid, parts in to.items():
            lanes[sysid]._received(parts[0] if len(parts) == 1 else b"".join(parts), addr)

    def queue(self, data: bytes, addr: Addr) -> None:
        """A lane's datagram to `addr`, sent packed with the others at the end of this turn."""
        if self.closed:
            return
        waiting = self._out.get(addr)
        if waiting is None:
            self._out[addr] = [data]
        else:
            waiting.append(data)
        if not self._flush_due:
            self._flush_due = True
            asyncio.get_running_loop().call_soon(self._flush)

    def _flush(self) -> None:
        self._flush_due = False
        out, self._out = self._out, {}
        if self.closed:
            return
        for addr, parts in out.items():
            self.frames_out += len(parts)
            for datagram, _ in pack(parts):
                self._sendto(datagram, addr)
                self.datagrams_out += 1

    def report(self) -> dict[str, int]:
        """The port's counters, named for the stats line."""
        return {
            "port_datagrams_in": self.datagrams_in,
            "port_frames_in": self.frames_in,
            "port_datagrams_out": self.datagrams_out,
            "port_frames_out": self.frames_out,
            "port_garbage_bytes": self.garbage_bytes,
            "port_garbage_runs": self.garbage_runs,
            "port_frames_to_no_vehicle": self.frames_to_no_vehicle,
            "port_frames_to_all": self.frames_to_all,
            "port_send_errors": self.send_errors,
        }


class Lane(UdpEndpoint):
    """One vehicle's endpoint (system id `sysid`) on a network's shared port: its peers,
    faults and queue are a UdpEndpoint's; only its socket is the port."""

    def __init__(
        self, port: NetPort, sysid: int, remote: Addr | None = None, also: tuple[Addr, ...] = ()
    ) -> None:
        super().__init__(port._bind, remote, also)
        self.port = port
        self.sysid = sysid

    async def _open(self) -> None:
        self.port.attach(self)

    def _shut(self) -> None:
        self.port.detach(self)

    @property
    def closed(self) -> bool:
        """Whether the lane is off its port (the port's lanes are the ones up)."""
        return self.port.lanes.get(self.sysid) is not self

    @property
    def address(self) -> Addr:
        return self.port.address

    def _sendto(self, data: bytes, addr: Addr) -> None:
        if not self.closed:
            self.port.queue(data, addr)


class Slotted(Protocol):
    """Where a vehicle lives on MAVLink (sim_autopilot.fleet.Slot)."""

    @property
    def network(self) -> int: ...
    @property
    def sysid(self) -> int: ...


class Ports(Protocol):
    """How a host's vehicles get their endpoints, and what that reports."""

    async def open(
        self,
        stack: contextlib.AsyncExitStack,
        bind: str,
        slots: Sequence[Slotted],
        remote: Callable[[int], Addr],
        also: tuple[Addr, ...],
    ) -> list[UdpEndpoint]: ...
    def report(self) -> dict[str, int]: ...


class VehiclePorts:
    """A socket per vehicle, as PX4 SITL has (sim-autopilot --ports vehicle)."""

    async def open(
        self,
        stack: contextlib.AsyncExitStack,
        bind: str,
        slots: Sequence[Slotted],
        remote: Callable[[int], Addr],
        also: tuple[Addr, ...],
    ) -> list[UdpEndpoint]:
        """Each slot's endpoint, bound to `bind`, sending to its network's `remote` and `also`."""
        return [
            await stack.enter_async_context(UdpEndpoint((bind, 0), remote(s.network), also=also))
            for s in slots
        ]

    def report(self) -> dict[str, int]:
        return {}


class NetworkPorts:
    """A port per MAVLink network served, its vehicles' lanes on it (--ports network)."""

    def __init__(self) -> None:
        self.ports: dict[int, NetPort] = {}

    async def open(
        self,
        stack: contextlib.AsyncExitStack,
        bind: str,
        slots: Sequence[Slotted],
        remote: Callable[[int], Addr],
        also: tuple[Addr, ...],
    ) -> list[UdpEndpoint]:
        """Each slot's lane on its network's port (opened here, bound to `bind`)."""
        out: list[UdpEndpoint] = []
        for s in slots:
            port = self.ports.get(s.network)
            if port is None:
                port = await stack.enter_async_context(NetPort((bind, 0), s.network))
                self.ports[s.network] = port
                host, number = port.address
                count = sum(1 for t in slots if t.network == s.network)
                log.info("MAVLink network %d: %d vehicles behind udp:%s:%d", s.network, count,
                         host, number)  # fmt: skip
            lane = Lane(port, s.sysid, remote(s.network), also)
            out.append(await stack.enter_async_context(lane))
        return out

    def report(self) -> dict[str, int]:
        """Every port's counters, summed."""
        out: dict[str, int] = {}
        for port in self.ports.values():
            for name, value in port.report().items():
                out[name] = out.get(name, 0) + value
        return out
