"""swarmd's MAVLink links: one UDP socket per MAVLink network (network k listens on the base
port + k, as sim_autopilot's vehicles of network k send there), one codec per network (its own
sequence numbers and signing streams). Vehicles are answered at the address they send from.

`async with MavlinkLink(...) as link:` opens the sockets; every parsed frame goes to
`on_message(network, addr, msg)` and to the tlog, every frame sent too.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import socket
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType

from swarmd import mavlink as mav
from swarmd.clock import Clock
from swarmd.daemon.router import Router
from swarmd.daemon.tlog import Tlog
from swarmd.errors import LinkError

log = logging.getLogger(__name__)

Addr = tuple[str, int]
OnMessage = Callable[[int, Addr, mav.Message], None]

SYSID = 255  # the ground-station id: vehicles take 1..254 of each network
COMPID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER: swarmd is a mission computer, not a GCS UI


@dataclass(slots=True)
class LinkCounts:
    datagrams_in: int = 0
    frames_in: int = 0
    frames_out: int = 0
    parse_errors: int = 0
    bad_signatures: int = 0
    send_errors: int = 0
    handler_errors: int = 0  # messages that made a handler raise (a bug, logged once)


RECEIVE_BUFFER = 4 << 20  # bytes: a whole fleet's telemetry burst of one physics tick


def _grow_receive_buffer(sock: socket.socket) -> None:
    """Every vehicle of a network sends on one physics tick, so hundreds of datagrams arrive
    at once; the default socket buffer (~200 KiB, ~300 small datagrams) would drop some. The
    kernel caps the size at net.core.rmem_max."""
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
    got = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    if got < RECEIVE_BUFFER:
        log.info("UDP receive buffer %d bytes (net.core.rmem_max caps it)", got)


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, link: MavlinkLink, network: int) -> None:
        self.link = link
        self.network = network

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        self.link._received(self.network, data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        del exc  # ICMP unreachable from a vehicle that went away: UDP is fire and forget
        self.link.counts.send_errors += 1


class MavlinkLink:
    """The sockets, codecs and tlog of every MAVLink network swarmd speaks on."""

    def __init__(
        self,
        listen: Addr,
        networks: int,
        on_message: OnMessage,
        clock: Clock,
        *,
        key: bytes | None = None,
        tlog: Tlog | None = None,
        router: Router | None = None,
        on_gcs: OnMessage | None = None,
    ) -> None:
        self.listen = listen
        self.on_message = on_message
        self.router = router
        self.on_gcs = on_gcs
        self.clock = clock
        self.tlog = tlog
        self.codecs = [mav.Codec(SYSID, COMPID, key=key, link_id=k) for k in range(networks)]
        self.counts = LinkCounts()
        self._transports: list[asyncio.DatagramTransport] = []
        self._socks: list[socket.socket] = []  # the transports' sockets, for batched sends

    async def __aenter__(self) -> MavlinkLink:
        loop = asyncio.get_running_loop()
        host, port = self.listen
        try:
            for k in range(len(self.codecs)):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self._socks.append(sock)
                sock.setblocking(False)
                _grow_receive_buffer(sock)
                sock.bind((host, port + k))
                transport, _ = await loop.create_datagram_endpoint(
                    functools.partial(_Protocol, self, k), sock=sock
                )
                self._transports.append(transport)
        except OSError as exc:
            self._close()
            where = f"udp:{host}:{port + len(self._transports)}"
            raise LinkError(f"--listen: cannot bind {where}: {exc.strerror}") from None
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._close()

    def _close(self) -> None:
        for transport in self._transports:
            transport.close()
        for sock in self._socks[len(self._transports) :]:
            sock.close()  # bound but never handed to a transport
        self._transports = []
        self._socks = []

    @property
    def ports(self) -> list[int]:
        return [int(t.get_extra_info("sockname")[1]) for t in self._transports]

    def _received(self, network: int, data: bytes, addr: Addr) -> None:
        self.counts.datagrams_in += 1
        parsed = self.codecs[network].parse(data)
        self.counts.parse_errors += parsed.errors
        self.counts.bad_signatures += parsed.bad_signatures
        router = self.router
        from_gcs = router is not None and router.is_gcs(network, addr)
        handle = self.on_gcs if from_gcs and self.on_gcs is not None else self.on_message
        forward = router.endpoints(network) if router is not None and not from_gcs else []
        clean = not parsed.errors and not parsed.bad_signatures
        tlog = self.tlog
        stamp = self.clock.unix(self.clock.now()) if tlog is not None else 0.0
        good: list[bytes] = []  # a router forwards good frames only: a GCS never sees garbage
        for msg in parsed.messages:
            self.counts.frames_in += 1
            if tlog is not None or (forward and not clean):  # a frame's bytes only if needed
                frame = mav.frame_bytes(msg)
                if tlog is not None:
                    tlog.write(frame, stamp)
                good.append(frame)
            try:
                handle(network, addr, msg)
            except Exception:  # a trust boundary: no frame may stop the daemon
                self.counts.handler_errors += 1
                if self.counts.handler_errors == 1:
                    log.exception("handling %s from %s failed (counted)", msg.get_type(), addr)
        if forward and parsed.messages and router is not None:
            out = data if clean else b"".join(good)
            for gcs in forward:
                self._sendto(network, out, gcs)
            router.frames_to_gcs += len(parsed.messages) * len(forward)

    def _sendto(self, network: int, data: bytes, addr: Addr) -> None:
        try:
            self._socks[network].sendto(data, addr)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            self.counts.send_errors += 1

    def send_raw(self, network: int, addr: Addr, frame: bytes) -> None:
        """A frame routed as it came (already in the tlog as received)."""
        if network < len(self._socks):
            self._sendto(network, frame, addr)

    def send_gcs(self, network: int, frame: bytes) -> None:
        """One of swarmd's own frames to every ground station of `network`."""
        if self.router is None or network >= len(self._socks):
            return
        for gcs in self.router.endpoints(network):
            self._sendto(network, frame, gcs)
        self.counts.frames_out += 1
        if self.tlog is not None:
            self.tlog.write(frame, self.clock.unix(self.clock.now()))

    def send_frames(self, network: int, addrs: list[Addr], frames: list[bytes]) -> None:
        """Frames already encoded on `network`'s codec, frame k to addrs[k]: the setpoints of
        a tick, straight to the socket (a full send buffer drops a frame, as UDP does)."""
        if network >= len(self._transports):
            return
        sock = self._socks[network]
        stamp = self.clock.unix(self.clock.now())
        for frame, addr in zip(frames, addrs, strict=True):
            try:
                sock.sendto(frame, addr)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                self.counts.send_errors += 1
            if self.tlog is not None:
                self.tlog.write(frame, stamp)
        self.counts.frames_out += len(frames)

    def send(self, network: int, addr: Addr, msg: mav.Message) -> None:
        """Encode `msg` on `network`'s codec and send it to `addr`."""
        if network >= len(self._transports):
            return
        frame = self.codecs[network].encode(msg)
        self._transports[network].sendto(frame, addr)
        self.counts.frames_out += 1
        if self.tlog is not None:
            self.tlog.write(frame, self.clock.unix(self.clock.now()))
