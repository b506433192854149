"""MAVLink 2 message signing on a vehicle's link (MAVLINK-VEHICLE.md, "Message signing")."""

from __future__ import annotations

import hashlib

import pytest

from sim_autopilot.frames import Origin, Pose
from sim_autopilot.runner import SimVehicle
from sim_autopilot.state import initial
from sim_autopilot.transport import MemoryTransport
from swarmd import mavlink as mav
from swarmd.mavlink import Codec, signing_key

KEY = signing_key("swarm passphrase")
GCS = ("127.0.0.1", 14550)
NOW = 1_800_000_000.0  # a fixed wall-clock second for the signing timestamps


def ping(seq: int) -> mav.Message:
    return mav.build("PING", time_usec=1, seq=seq, target_system=0, target_component=0)


def test_the_key_is_the_sha256_of_the_passphrase() -> None:
    assert hashlib.sha256(b"swarm passphrase").digest() == KEY
    with pytest.raises(ValueError, match="32 bytes"):
        Codec(1, key=b"short")


def test_outgoing_frames_are_signed() -> None:
    plain = Codec(1).encode(ping(1))
    signed = Codec(1, key=KEY, now=NOW).encode(ping(1))
    assert signed[2] & 0x01  # MAVLINK_IFLAG_SIGNED
    assert len(signed) == len(plain) + 13  # link id, 6-byte timestamp, 6-byte signature


def test_only_frames_signed_with_the_key_and_fresh_are_accepted() -> None:
    rx = Codec(1, key=KEY, now=NOW)
    gcs = Codec(255, 190, key=KEY, now=NOW + 1.0)
    frame = gcs.encode(ping(1))
    assert [m.get_type() for m in rx.parse(frame).messages] == ["PING"]
    replay = rx.parse(frame)
    assert (replay.messages, replay.bad_signatures) == ((), 1)
    unsigned = rx.parse(Codec(255, 190).encode(ping(2)))
    assert (unsigned.messages, unsigned.bad_signatures) == ((), 1)
    # A forged frame from the same ids with a later timestamp is rejected and must not poison
    # the stream: the genuine sender's next frame still passes (pymavlink alone would refuse it).
    forged = rx.parse(Codec(255, 190, key=signing_key("wrong"), now=NOW + 60).encode(ping(3)))
    assert (forged.messages, forged.bad_signatures) == ((), 1)
    assert [m.get_type() for m in rx.parse(gcs.encode(ping(4))).messages] == ["PING"]


def test_px4s_unsigned_exceptions_pass() -> None:
    rx = Codec(1, key=KEY, now=NOW)
    radio = mav.build(
        "RADIO_STATUS", rssi=1, remrssi=1, txbuf=100, noise=0, remnoise=0, rxerrors=0, fixed=0
    )
    parsed = rx.parse(Codec(255, 190).encode(radio))
    assert [m.get_type() for m in parsed.messages] == ["RADIO_STATUS"]


def test_a_signed_vehicle_ignores_unsigned_commands_and_counts_them() -> None:
    transport = MemoryTransport()
    state = initial(5, Origin(47.0, 8.0, 400.0), Pose(0, 0, 0, 0), 0.0)
    vehicle = SimVehicle(state, Pose(0, 0, 0, 0), transport, signing_key=KEY)
    arm = mav.build(
        "COMMAND_LONG", target_system=5, target_component=1, command=400, confirmation=0,
        param1=1, param2=0, param3=0, param4=0, param5=0, param6=0, param7=0,
    )  # fmt: skip
    vehicle.receive(Codec(255, 190).encode(arm), GCS, 1.0)
    assert not vehicle.state.armed
    assert transport.sent == []
    assert vehicle.state.counters.bad_signatures == 1
    vehicle.receive(Codec(255, 190, key=KEY).encode(arm), GCS, 1.1)
    assert vehicle.state.armed
    acks = [m for data, _ in transport.sent for m in Codec(1, key=KEY).parse(data).messages]
    assert [m.get_type() for m in acks] == ["COMMAND_ACK"]
