"""How MAVLink frames share UDP datagrams, for swarmd and the simulator's shared ports alike:
as many whole frames a datagram as fit, in order (as ArduPilot packs its own; MAVLink receivers,
pymavlink, MAVSDK, QGroundControl and mavlink-router, parse a datagram as a byte stream)."""

from __future__ import annotations

import logging
import socket
from collections.abc import Sequence

__all__ = [
    "HEADER_V1",
    "HEADER_V2",
    "MAX_DATAGRAM",
    "RECEIVE_BUFFER",
    "SIGNATURE",
    "SIGNED",
    "V1",
    "V2",
    "frame_end",
    "grow_receive_buffer",
    "pack",
]

log = logging.getLogger(__name__)

RECEIVE_BUFFER = 4 << 20  # bytes: a whole network's burst of one physics tick, with room

V2, V1 = 0xFD, 0xFE  # MAVLink 2 and 1 frame markers
HEADER_V2, HEADER_V1 = 10, 6  # bytes of header, the marker included
SIGNED = 0x01  # MAVLink 2 incompat flag: SIGNATURE bytes follow the CRC
SIGNATURE = 13  # link id, 6-byte timestamp, 6 bytes of signature


def frame_end(data: bytes, pos: int) -> int:
    """Where the MAVLink frame starting at `data[pos]` ends by its header: the header, the
    payload, 2 bytes of CRC and, for a signed MAVLink 2 frame, the signature (as pymavlink
    counts it: it consumes that many bytes whatever is wrong inside); 0 if `data[pos]` is no
    frame marker or the header is cut. It may lie past the end of `data` (a cut frame)."""
    left = len(data) - pos
    marker = data[pos]
    if marker == V2 and left >= HEADER_V2 + 2:
        return pos + HEADER_V2 + data[pos + 1] + 2 + (SIGNATURE if data[pos + 2] & SIGNED else 0)
    if marker == V1 and left >= HEADER_V1 + 2:
        return pos + HEADER_V1 + data[pos + 1] + 2
    return 0


# The most bytes packed into one datagram: under an Ethernet MTU (1500) after the IP and UDP
# headers, with room for IP options or a tunnel's header, so that no datagram is fragmented.
MAX_DATAGRAM = 1400


def pack(frames: Sequence[bytes], limit: int = MAX_DATAGRAM) -> list[tuple[bytes, int]]:
    """`frames` (to one destination) joined in order into datagrams of at most `limit` bytes,
    each with how many frames it holds; a frame is never split (a longer one goes alone)."""
    out: list[tuple[bytes, int]] = []
    run: list[bytes] = []
    size = 0
    for frame in frames:
        if run and size + len(frame) > limit:
            out.append((b"".join(run), len(run)))
            run, size = [], 0
        run.append(frame)
        size += len(frame)
    if run:
        out.append((b"".join(run), len(run)))
    return out


def grow_receive_buffer(sock: socket.socket, size: int = RECEIVE_BUFFER) -> None:
    """A socket that a whole MAVLink network talks to (swarmd's, a shared port's) gets hundreds
    of datagrams at once, every vehicle's on one physics tick; the default buffer (~200 KiB,
    ~300 small datagrams) would drop some. The kernel caps the size at net.core.rmem_max."""
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
    got = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    if got < size:
        log.info("UDP receive buffer %d bytes (net.core.rmem_max caps it)", got)
