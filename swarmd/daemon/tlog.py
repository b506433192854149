"""flight.tlog: every MAVLink frame in and out, in the telemetry-log format QGroundControl,
MAVProxy and pymavlink's mavlogfile read: per frame, a big-endian uint64 of Unix time in
microseconds, then the frame's bytes. A tlog is created, never opened over an existing one: a
recorded flight is never truncated (`swarmd run` gives a second run in the same folder its
own, see swarmd.cli.run)."""

from __future__ import annotations

import struct
from pathlib import Path
from types import TracebackType
from typing import BinaryIO

from swarmd.errors import ConfigError

_STAMP = struct.Struct(">Q")


class Tlog:
    """`with Tlog(path) as log: log.write(frame, unix_time)`; buffered, flushed on close (a
    killed process leaves all but its last 0.1 s or so: the guidance ticks are journalled
    apart, swarmd.daemon.ticklog)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: BinaryIO | None = None
        self.frames = 0

    def __enter__(self) -> Tlog:
        try:
            self._file = self.path.open("xb")
        except FileExistsError:
            exists = f"{self.path}: already exists; a recorded flight is never overwritten"
            raise ConfigError(exists) from None
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def write(self, frame: bytes, unix_time: float) -> None:
        """One frame stamped with `unix_time` (seconds)."""
        if self._file is None:
            return
        self._file.write(_STAMP.pack(int(unix_time * 1e6)) + frame)
        self.frames += 1
