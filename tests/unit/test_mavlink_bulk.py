"""The hot path (mavlink_bulk.py) against pymavlink: on any datagram, either it declines (and
pymavlink's path takes it unchanged) or it takes exactly the frames pymavlink accepts, as
HotMessages with the same type, sender, field values, signature verdicts and frame bytes, and
the same signing-stream state afterwards; and it never declines a datagram of good hot frames
from the expected senders: one vehicle's, or several systems' at a shared address (a router's)
in any mix. The fleet-at-once setpoint encoder is pymavlink's packing byte for
byte, signed (here) and unsigned (test_daemon_protocol.py)."""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
from fastcrc.crc16 import mcrf4xx
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import all as dialect  # type: ignore[import-untyped]

from swarmd import mavlink as mav
from swarmd.daemon import protocol
from swarmd.mavlink_bulk import HOT, BulkDecoder, HotMessage, payload_dtype, sender

SYSID = 7
SHARED = {7: 0, 8: 1, 30: 2}  # the systems at a router's address; 9 is not there
KEY = mav.signing_key("bulk")
NOW = 1.8e9  # unix seconds: both ends' signing clocks start from it

u8, u16, u32 = st.integers(0, 255), st.integers(0, 2**16 - 1), st.integers(0, 2**32 - 1)
i16, i32 = st.integers(-(2**15), 2**15 - 1), st.integers(-(2**31), 2**31 - 1)
f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)


def _heartbeat() -> st.SearchStrategy[mav.Message]:
    return st.builds(
        lambda t, a, b, c, s: mav.build(
            "HEARTBEAT", type=t, autopilot=a, base_mode=b, custom_mode=c, system_status=s,
            mavlink_version=3,
        ),
        st.sampled_from([2, 6, 0, 13]), st.sampled_from([12, 8, 0, 3]), u8, u32,
        st.sampled_from([0, 3, 4, 7, 255]),
    )  # fmt: skip


def _position() -> st.SearchStrategy[mav.Message]:
    return st.builds(
        lambda t, la, lo, al, ra, vx, vy, vz, h: mav.build(
            "GLOBAL_POSITION_INT", time_boot_ms=t, lat=la, lon=lo, alt=al, relative_alt=ra,
            vx=vx, vy=vy, vz=vz, hdg=h,
        ),
        u32, i32, i32, i32, i32, i16, i16, i16, u16,
    )  # fmt: skip


def _attitude() -> st.SearchStrategy[mav.Message]:
    return st.builds(
        lambda t, r, p, y, rs, ps, ys: mav.build(
            "ATTITUDE", time_boot_ms=t, roll=r, pitch=p, yaw=y, rollspeed=rs, pitchspeed=ps,
            yawspeed=ys,
        ),
        u32, f32, f32, f32, f32, f32, f32,
    )  # fmt: skip


def _adsb() -> st.SearchStrategy[mav.Message]:
    return st.builds(
        lambda icao, la, lo, alt, hd, hv, vv, cs, tslc, fl, sq: mav.build(
            "ADSB_VEHICLE", ICAO_address=icao, lat=la, lon=lo, altitude_type=0, altitude=alt,
            heading=hd, hor_velocity=hv, ver_velocity=vv, callsign=cs, emitter_type=0,
            tslc=tslc, flags=fl, squawk=sq,
        ),
        u32, i32, i32, i32, u16, u16, i16, st.text("ABCZ09 ", max_size=8), u8, u16, u16,
    )  # fmt: skip


hot = st.one_of(_heartbeat(), _position(), _attitude(), _adsb())
other = st.sampled_from(
    [
        mav.build("SYS_STATUS", onboard_control_sensors_present=1,
                  onboard_control_sensors_enabled=1, onboard_control_sensors_health=1, load=1,
                  voltage_battery=1, current_battery=1, battery_remaining=1, drop_rate_comm=0,
                  errors_comm=0, errors_count1=0, errors_count2=0, errors_count3=0,
                  errors_count4=0),
        mav.build("STATUSTEXT", severity=4, text="hello"),
    ]
)  # fmt: skip


def _v1(msg: mav.Message, sysid: int) -> bytes:
    """`msg` as a MAVLink 1 frame (pymavlink's packing)."""
    m = dialect.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return bytes(cast(Any, msg).pack(m, force_mavlink1=True))


def _wrong_extra(frame: bytes) -> bytes:
    """An unsigned MAVLink 2 frame's CRC recomputed with another message's CRC extra."""
    body = frame[:-2]
    crc = mcrf4xx(bytes([7]), mcrf4xx(body[1:]))
    return body + crc.to_bytes(2, "little")


@st.composite
def datagrams(
    draw: st.DrawFn, senders: tuple[int, ...] = (SYSID,), most: int = 4
) -> list[tuple[mav.Message, str, int, int, int]]:
    """The plan of a datagram of 1..`most` frames: each message, how it is sent or damaged (see
    `_encode`), where and with what byte, and its sender (one of `senders`)."""
    plan = []
    for _ in range(draw(st.integers(1, most))):
        msg = draw(st.one_of(hot, hot, hot, other))
        how = draw(
            st.sampled_from(
                ["good"] * 6
                + ["unsigned", "wrong_key", "replay", "v1", "other_sender", "other_comp"]
                + ["flip", "truncate", "extra", "garbage"]
            )
        )
        plan.append((msg, how, draw(st.integers(0, 200)), draw(u8), draw(st.sampled_from(senders))))
    return plan


def _encode(plan: Any, signed: bool) -> bytes:
    """Each system's own codecs, its signing clock running on from frame to frame."""
    vehicles: dict[int, mav.Codec] = {}
    out, last = [], b""
    for msg, how, at, byte, sysid in plan:
        vehicle = vehicles.setdefault(sysid, mav.Codec(sysid, key=KEY if signed else None, now=NOW))
        stranger = mav.Codec(sysid, key=mav.signing_key("other"), now=NOW + 1)
        plain = mav.Codec(sysid)
        if how == "unsigned":
            frame = plain.encode(msg)
        elif how == "wrong_key":
            frame = stranger.encode(msg)
        elif how == "replay":
            frame = last or vehicle.encode(msg)
        elif how == "v1":
            frame = _v1(msg, sysid)
        elif how == "other_sender":  # a system not at the address (9 is at none)
            frame = mav.Codec(9, key=KEY if signed else None, now=NOW).encode(msg)
        elif how == "other_comp":
            frame = mav.Codec(sysid, 191, key=KEY if signed else None, now=NOW).encode(msg)
        else:
            frame = vehicle.encode(msg)
            if how == "flip":
                k = at % len(frame)
                frame = frame[:k] + bytes([frame[k] ^ (byte or 1)]) + frame[k + 1 :]
            elif how == "truncate":
                frame = frame[: at % len(frame)]
            elif how == "extra" and not signed:
                frame = _wrong_extra(frame)
            elif how == "garbage":
                frame = bytes([byte]) + frame
        last = frame
        out.append(frame)
    return b"".join(out)


def _same(hot: HotMessage, msg: mav.Message) -> None:
    """Every field of pymavlink's `msg` read from `hot` as the roster reads them."""
    # in wire order where pymavlink's are in declaration order: the facade asks only whether
    # one is there (mav.has)
    assert set(hot.get_fieldnames()) == set(cast(Any, msg).get_fieldnames())
    for name in hot.get_fieldnames():
        want = getattr(msg, name)
        got = getattr(hot, name)
        if isinstance(want, str | bytes):  # char[]: up to the first NUL
            text = want.encode("ascii") if isinstance(want, str) else want
            assert got == text.split(b"\0", 1)[0], name
            assert mav.text(hot, name) == mav.text(msg, name), name
        elif isinstance(want, float) and math.isnan(want):
            assert math.isnan(float(got)), name
        else:
            assert got == want, name


def _check(data: bytes, key: bytes | None, at: dict[int, int] | None = None) -> bool:
    """Bulk (falling back to pymavlink, as the link does) vs pymavlink alone, on twin codecs,
    for a datagram from the address of the systems `at` (SYSID's own by default); whether the
    bulk path took the datagram."""
    at = {SYSID: 0} if at is None else at
    bulk_codec, ref = mav.Codec(255, 191, key=key, now=NOW), mav.Codec(255, 191, key=key, now=NOW)
    frames = BulkDecoder(bulk_codec).scan(data, at, protocol.AUTOPILOT)
    want = ref.parse(data)
    if frames is None:
        bulk_codec.parse(data)
    else:
        assert want.errors == want.bad_signatures == 0
        assert [m.get_type() for m in want.messages] == [
            dialect.mavlink_map[f[0]].msgname for f in frames
        ]
        for f, msg in zip(frames, want.messages, strict=True):
            hot = HotMessage(f, sender(f), protocol.AUTOPILOT)
            assert hot.get_type() == msg.get_type()
            assert hot.get_srcSystem() == msg.get_srcSystem()
            assert hot.get_srcSystem() in at
            assert hot.get_srcComponent() == msg.get_srcComponent()
            _same(hot, msg)
            assert mav.signed(hot) == mav.signed(msg)
            assert mav.frame_bytes(hot) == mav.frame_bytes(msg)
    assert bulk_codec.stream_timestamps == ref.stream_timestamps
    assert bulk_codec.signing_timestamp == ref.signing_timestamp
    return frames is not None


@settings(max_examples=400, deadline=None)
@given(datagrams(), st.booleans(), st.booleans())
def test_bulk_takes_exactly_what_pymavlink_takes(plan: Any, signed: bool, checks: bool) -> None:
    """Random frames, damaged or not, signed or not, on a link that checks signatures or not."""
    _check(_encode(plan, signed), KEY if checks else None)


@settings(max_examples=400, deadline=None)
@given(datagrams((7, 8, 30, 7), most=8), st.booleans(), st.booleans())
def test_bulk_takes_exactly_what_pymavlink_takes_at_a_shared_address(
    plan: Any, signed: bool, checks: bool
) -> None:
    """Frames of several systems in one datagram from a router's address (SHARED), damaged or
    not, some from a system not there."""
    _check(_encode(plan, signed), KEY if checks else None, SHARED)


@settings(max_examples=200, deadline=None)
@given(st.lists(hot, min_size=1, max_size=5), st.booleans())
def test_good_hot_frames_take_the_bulk_path(msgs: list[mav.Message], signed: bool) -> None:
    vehicle = mav.Codec(SYSID, key=KEY if signed else None, now=NOW)
    data = b"".join(vehicle.encode(m) for m in msgs)
    assert _check(data, KEY if signed else None)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(sorted(SHARED)), hot), min_size=1, max_size=12),
       st.booleans())  # fmt: skip
def test_good_hot_frames_of_several_systems_take_the_bulk_path(
    rows: list[tuple[int, mav.Message]], signed: bool
) -> None:
    """A router's datagram of its vehicles' telemetry, interleaved, each frame its own sender."""
    codecs = {s: mav.Codec(s, key=KEY if signed else None, now=NOW) for s in SHARED}
    data = b"".join(codecs[s].encode(m) for s, m in rows)
    assert _check(data, KEY if signed else None, SHARED)


def test_one_frame_of_a_system_not_at_the_address_sends_the_whole_datagram_to_pymavlink() -> None:
    pos = mav.build("GLOBAL_POSITION_INT", time_boot_ms=1, lat=1, lon=1, alt=1, relative_alt=1,
                    vx=0, vy=0, vz=0, hdg=0)  # fmt: skip
    data = b"".join(mav.Codec(s, key=KEY, now=NOW).encode(pos) for s in (7, 8, 9))
    daemon = mav.Codec(255, 191, key=KEY, now=NOW)
    assert BulkDecoder(daemon).scan(data, SHARED, protocol.AUTOPILOT) is None
    assert daemon.stream_timestamps == {}  # nothing of it taken
    assert BulkDecoder(daemon).scan(data, {**SHARED, 9: 3}, protocol.AUTOPILOT) is not None
    assert set(daemon.stream_timestamps) == {(0, 7, 1), (0, 8, 1), (0, 9, 1)}


def test_a_replayed_datagram_is_left_to_pymavlink_which_refuses_it() -> None:
    vehicle = mav.Codec(SYSID, key=KEY, now=NOW)
    daemon = mav.Codec(255, 191, key=KEY, now=NOW)
    decoder = BulkDecoder(daemon)
    data = vehicle.encode(mav.build("ATTITUDE", time_boot_ms=1, roll=0, pitch=0, yaw=1,
                                    rollspeed=0, pitchspeed=0, yawspeed=0))  # fmt: skip
    assert decoder.scan(data, {SYSID}, protocol.AUTOPILOT) is not None
    assert decoder.scan(data, {SYSID}, protocol.AUTOPILOT) is None
    assert daemon.parse(data).bad_signatures == 1


def test_payload_dtypes_are_pymavlinks_sizes() -> None:
    for name in HOT:
        assert payload_dtype(name).itemsize == mav.wire_layout(name).size


finite = st.floats(-1e6, 1e6, allow_nan=False, width=32)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(st.integers(1, 254), finite, finite, finite), min_size=0, max_size=30),
    st.integers(0, 2**32 - 1),
    st.lists(u8, min_size=30, max_size=30),
    st.integers(0, 3),
)
def test_signed_batch_setpoints_are_pymavlinks_frames_byte_for_byte(
    rows: list[tuple[int, float, float, float]], boot_ms: int, seqs: list[int], link_id: int
) -> None:
    """Signed, per destination sequence numbers, any link id: the same bytes as pymavlink's
    packing and signing one by one, and the signing clocks left equal."""
    batch = mav.Codec(255, 191, key=KEY, link_id=link_id, now=NOW)
    single = mav.Codec(255, 191, key=KEY, link_id=link_id, now=NOW)
    ids = [r[0] for r in rows]
    fwd, turn, down = (np.array([r[k] for r in rows]) for k in (1, 2, 3))
    seq = seqs[: len(rows)]
    for _ in range(2):
        frames = batch.encode_velocity_setpoints(ids, boot_ms, fwd, turn, down, seq)
        expected = [
            single.encode(protocol.velocity_setpoint(i, boot_ms, float(f), float(t), float(d)), q)
            for i, f, t, d, q in zip(ids, fwd, turn, down, seq, strict=True)
        ]
        assert frames == expected
        assert batch.signing_timestamp == single.signing_timestamp
