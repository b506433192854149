"""One guidance tick of the whole swarm as one compact binary message for the console's
WebSocket (the layout is in swarmd/web/CONSOLE.md): little-endian, each array whole and aligned
to 4 bytes so that the page reads it through typed-array views with no per-vehicle object. A
1,000-UAV frame is about 22 kB, 220 kB/s at 10 Hz; the same state as JSON is four times that.

Pure: a `SwarmFrame` (swarmd.daemon.outlet) in, bytes out, and back (`decode`, for tests and
the benchmark)."""

from __future__ import annotations

import struct

import numpy as np

from swarmd.daemon.outlet import SwarmFrame

VERSION = 1
HEADER = struct.Struct("<BBHId2f")  # version, reserved, m, n, t, target x, target y
IN_NETWORK, TERMINATED = 1, 2  # the bits of a vehicle's flags


def _pad(n: int) -> bytes:
    return b"\0" * (-n % 4)


def encode(f: SwarmFrame) -> bytes:
    """The frame's bytes (CONSOLE.md, "Binary frames")."""
    n, m = f.mode.size, f.pred_seen.size
    f32 = np.dtype("<f4")
    flags = f.active.astype(np.uint8) * IN_NETWORK | f.terminated.astype(np.uint8) * TERMINATED
    cluster = np.clip(f.cluster, -1, 32767).astype("<i2").tobytes()
    modes = np.clip(f.mode, 0, 255).astype(np.uint8).tobytes()
    parts = [
        HEADER.pack(VERSION, 0, m, n, f.t, *np.asarray(f.target, dtype=float)[:2]),
        np.ascontiguousarray(f.pose[:, :3].T, dtype=f32).tobytes(),
        np.asarray(f.age, dtype=f32).tobytes(),
        cluster,
        _pad(len(cluster)),
        modes,
        flags.tobytes(),
        _pad(2 * n),
        np.ascontiguousarray(f.pred_pose[:, :3].T, dtype=f32).tobytes(),
        f.pred_seen.astype(np.uint8).tobytes(),
    ]
    return b"".join(parts)


def decode(data: bytes) -> SwarmFrame:
    """A frame back from its bytes (the page's reading, in Python); ValueError if malformed."""
    if len(data) < HEADER.size:
        raise ValueError(f"frame: {len(data)} bytes, shorter than its {HEADER.size}-byte header")
    version, _, m, n, t, tx, ty = HEADER.unpack_from(data)
    if version != VERSION:
        raise ValueError(f"frame: version {version}, expected {VERSION}")
    at = HEADER.size

    def take(dtype: str, count: int) -> np.ndarray:
        nonlocal at
        size = np.dtype(dtype).itemsize * count
        if at + size > len(data):
            raise ValueError(f"frame: cut short at byte {len(data)} of {n} vehicles, {m} threats")
        out = np.frombuffer(data, dtype=dtype, count=count, offset=at)
        at += size
        return out

    pose = take("<f4", 3 * n).reshape(3, n).T.astype(float)
    age = take("<f4", n).astype(float)
    cluster = take("<i2", n).astype(np.int64)
    at += -2 * n % 4
    mode = take("u1", n).astype(np.int64)
    flags = take("u1", n)
    at += -2 * n % 4
    pred_pose = take("<f4", 3 * m).reshape(3, m).T.astype(float)
    seen = take("u1", m).astype(bool)
    return SwarmFrame(
        t, pose, age, mode, cluster, (flags & IN_NETWORK) > 0, (flags & TERMINATED) > 0,
        pred_pose, seen, np.array([tx, ty]),
    )  # fmt: skip
