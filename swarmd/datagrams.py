"""How MAVLink frames share UDP datagrams, for swarmd and the simulator's shared ports alike:
as many whole frames a datagram as fit, in order (as ArduPilot packs its own; MAVLink receivers,
pymavlink, MAVSDK, QGroundControl and mavlink-router, parse a datagram as a byte stream)."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["MAX_DATAGRAM", "pack"]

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
