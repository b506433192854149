"""flight.tlog as pymavlink's own log reader sees it: every frame, in order, with its Unix time
to the microsecond, whichever system sent it."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd import mavlink as mav
from swarmd.daemon.tlog import Tlog
from swarmd.errors import ConfigError
from swarmd.mavlink import mavutil

T0_US = 1_765_000_000_123_457  # a December 2025 Unix time, in microseconds


def frames_for(sysids: list[int]) -> list[tuple[int, str, bytes]]:
    """One frame per entry: (sysid, type, bytes), alternating message types."""
    codecs: dict[int, mav.Codec] = {}
    out: list[tuple[int, str, bytes]] = []
    for i, sysid in enumerate(sysids):
        codec = codecs.setdefault(sysid, mav.Codec(sysid))
        if i % 3 == 0:
            msg = mav.build("HEARTBEAT", type=2, autopilot=12, base_mode=0, custom_mode=0,
                            system_status=4, mavlink_version=3)  # fmt: skip
        elif i % 3 == 1:
            msg = mav.build("ATTITUDE", time_boot_ms=i, roll=0.0, pitch=0.0, yaw=0.1 * i,
                            rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0)  # fmt: skip
        else:
            msg = mav.build("GLOBAL_POSITION_INT", time_boot_ms=i, lat=473977420 + i,
                            lon=85455940, alt=500_000, relative_alt=0, vx=0, vy=0, vz=0,
                            hdg=0)  # fmt: skip
        out.append((sysid, msg.get_type(), codec.encode(msg)))
    return out


def read_back(path: Path) -> list[tuple[int, str, int, bytes]]:
    """(sysid, type, timestamp in us, frame bytes) of every message pymavlink reads."""
    log = mavutil.mavlink_connection(str(path))
    out: list[tuple[int, str, int, bytes]] = []
    try:
        while (msg := log.recv_match()) is not None:
            out.append((msg.get_srcSystem(), msg.get_type(), round(msg._timestamp * 1e6),
                        mav.frame_bytes(msg)))  # fmt: skip
    finally:
        log.close()
    return out


def write(path: Path, frames: list[tuple[int, str, bytes]], stamps_us: list[int]) -> int:
    with Tlog(path) as log:
        for (_, _, frame), us in zip(frames, stamps_us, strict=True):
            log.write(frame, us / 1e6)
        return log.frames


def test_frames_from_several_vehicles_read_back_in_order_with_their_times(tmp_path: Path) -> None:
    sysids = [1, 2, 3, 1, 254, 2, 3, 3, 1]
    frames = frames_for(sysids)
    stamps = [T0_US + 1 + 7_919 * i for i in range(len(frames))]
    path = tmp_path / "flight.tlog"
    assert write(path, frames, stamps) == len(frames)
    got = read_back(path)
    expected = [(s, kind, us, frame) for (s, kind, frame), us in zip(frames, stamps, strict=True)]
    assert got == expected


def test_frames_sharing_a_timestamp_keep_their_order(tmp_path: Path) -> None:
    frames = frames_for([5, 6, 5, 6])
    stamps = [T0_US, T0_US, T0_US + 1, T0_US + 1]
    path = tmp_path / "flight.tlog"
    write(path, frames, stamps)
    assert [(s, us) for s, _, us, _ in read_back(path)] == list(
        zip([5, 6, 5, 6], stamps, strict=True)
    )


def test_an_empty_log_reads_as_no_messages(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    assert write(path, [], []) == 0
    assert read_back(path) == []


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.integers(1, 254), st.integers(0, 5_000_000)), min_size=1, max_size=30),
    st.integers(1_500_000_000_000_000, 2_000_000_000_000_000),
)
def test_any_increasing_microsecond_times_read_back_exactly(
    steps: list[tuple[int, int]], start_us: int
) -> None:
    sysids = [s for s, _ in steps]
    stamps: list[int] = []
    t = start_us
    for _, dt in steps:
        t += dt
        stamps.append(t)
    frames = frames_for(sysids)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "flight.tlog"
        write(path, frames, stamps)
        got = read_back(path)
    assert [(s, us) for s, _, us, _ in got] == list(zip(sysids, stamps, strict=True))
    assert [frame for *_, frame in got] == [frame for *_, frame in frames]


def test_an_existing_tlog_is_never_truncated(tmp_path: Path) -> None:
    """A second swarmd on the same folder must not destroy the first one's recorded flight."""
    path = tmp_path / "flight.tlog"
    frames = frames_for([1, 2, 3])
    write(path, frames, [T0_US, T0_US + 1, T0_US + 2])
    before = path.read_bytes()
    with pytest.raises(ConfigError, match="never overwritten"), Tlog(path):
        pass
    assert path.read_bytes() == before
