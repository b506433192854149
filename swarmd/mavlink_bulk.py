"""The MAVLink hot path: the frames every vehicle sends every tick (HEARTBEAT, ATTITUDE,
GLOBAL_POSITION_INT, ADSB_VEHICLE) found in a datagram and decoded into light `HotMessage`s,
without pymavlink's parse; everything else stays pymavlink's (mavlink.py).

A datagram is taken here only if it is nothing but well-formed MAVLink 2 frames of those types
from the senders expected (the systems at the datagram's address: one vehicle's own, or several
behind a router or a radio's bridge, each frame of its own sender): the frame marker, the
length, the CRC with the message's CRC extra, and with signing on the signature and its
timestamp, checked as pymavlink's `MAVLink.decode` and `check_signature` do (mavlink.py's
`_verified_first`: a stream, (link id, system id, component id), moves its timestamp on
verified frames only). Anything else (another type, MAVLink 1, a bad CRC, a wrong or missing
signature, a replay, garbage, a truncated tail, a sender not expected) makes the whole datagram
`None`: the caller hands it to `Codec.parse` unchanged, which counts and refuses exactly what
pymavlink refuses. A router's datagram mixes types (a vehicle's SYS_STATUS beside its
neighbours' positions): `runs` cuts one that is nothing but whole frames at its frames' bounds
into runs that may be hot and runs that are not, and each run is taken or handed to pymavlink
in turn, in order. That is pymavlink's own reading: its parser consumes a frame's whole length
whatever is wrong inside it (CRC, signature, type), and `Codec.parse` starts each datagram with
an empty buffer, so the frames of a datagram parse alike together or run by run, the signing
streams moving in the same order. The signing state is the codec's own (one per MAVLink
network), so the two paths share every stream's timestamps.

The payload dtypes (field names in wire order, sizes, offsets) are made from the dialect's own
unpack formats and field orders, so the wire layout is written once, in pymavlink's generated
dialect.
"""

from __future__ import annotations

import hashlib
import re
import struct
from collections.abc import Container
from dataclasses import dataclass
from typing import Any

import numpy as np
from fastcrc.crc16 import mcrf4xx

from swarmd import mavlink as mav
from swarmd.datagrams import HEADER_V2, SIGNATURE, SIGNED, V2, frame_end

__all__ = ["HOT", "BulkDecoder", "HotMessage", "payload_dtype", "runs", "sender"]

HOT = ("HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT", "ADSB_VEHICLE")
_NEW_STREAM_SLACK = 6000 * 1000  # pymavlink: a new stream may be a minute behind, 10 us units

_NUMPY = {"B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4", "Q": "<u8",
          "q": "<i8", "f": "<f4", "d": "<f8", "c": "S1"}  # fmt: skip


def payload_dtype(name: str) -> np.dtype[Any]:
    """The numpy dtype of message `name`'s payload in wire order (fields by size, as MAVLink 2
    lays them out), from pymavlink's unpack format and field order for it."""
    layout = mav.wire_layout(name)
    items = re.findall(r"(\d*)([a-zA-Z])", layout.unpack_format.lstrip("<"))
    at_wire = {pos: layout.fieldnames[k] for k, pos in enumerate(layout.orders)}
    fields: list[tuple[Any, ...]] = []
    for j, (count, code) in enumerate(items):
        if code == "s":
            fields.append((at_wire[j], f"S{count or 1}"))
        elif count and int(count) > 1:
            fields.append((at_wire[j], _NUMPY[code], (int(count),)))
        else:
            fields.append((at_wire[j], _NUMPY[code]))
    dtype = np.dtype(fields)
    if dtype.itemsize != layout.size:  # the layout is pymavlink's, or nothing
        raise AssertionError(f"{name}: dtype of {dtype.itemsize} bytes for {layout.size}")
    return dtype


@dataclass(frozen=True, slots=True)
class _Kind:
    name: str
    crc_extra: bytes
    size: int  # the full payload (MAVLink 2 may send it with its trailing zeros cut)
    dtype: np.dtype[Any]
    unsigned_ok: bool  # taken unsigned with signing on (mav.UNSIGNED_ALLOWED)
    unpack: struct.Struct  # the payload in wire order, for HotMessage


_KINDS = {
    mav.msg_id(name): _Kind(
        name,
        bytes([mav.wire_layout(name).crc_extra]),
        payload_dtype(name).itemsize,
        payload_dtype(name),
        name in mav.UNSIGNED_ALLOWED,
        struct.Struct(mav.wire_layout(name).unpack_format),
    )
    for name in HOT
}

Frame = tuple[int, bytes, bool, bytes]  # (msgid, payload zero-padded to full size, signed, frame)
# A frame's sender is its own: `sender(frame)` (the system id in its header).


def runs(data: bytes, sysids: Container[int], compid: int) -> list[tuple[bytes, bool]] | None:
    """`data` cut into runs of consecutive whole frames, each with whether it may be hot (all
    MAVLink 2 frames of a HOT type from component `compid` of one of `sysids`: `scan` checks
    the rest), if the datagram is nothing but whole frames by their lengths (MAVLink 1 or 2);
    None otherwise (garbage, a truncated tail), when it goes to pymavlink whole."""
    out: list[tuple[bytes, bool]] = []
    kinds = _KINDS
    pos, start, end = 0, 0, len(data)
    hot = False
    while pos < end:
        stop = frame_end(data, pos)
        if not stop or stop > end:
            return None
        may = (
            data[pos] == V2
            and not data[pos + 2] & ~SIGNED
            and (data[pos + 7] | data[pos + 8] << 8 | data[pos + 9] << 16) in kinds
            and data[pos + 5] in sysids
            and data[pos + 6] == compid
        )
        if pos > start and may != hot:
            out.append((data[start:pos], hot))
            start = pos
        hot = may
        pos = stop
    if end > start:
        out.append((data[start:end], hot))
    return out


def sender(frame: Frame) -> int:
    """The system id that sent a hot frame (MAVLink 2 header byte 5)."""
    return frame[3][5]


class BulkDecoder:
    """The hot frames of one MAVLink network's datagrams, checked with its codec's key and
    signing streams."""

    def __init__(self, codec: mav.Codec) -> None:
        self.codec = codec

    def scan(  # noqa: PLR0911
        self, data: bytes, sysids: Container[int], compid: int
    ) -> list[Frame] | None:
        """Every frame of `data`, if it holds one or more good hot frames, each from component
        `compid` of one of `sysids` (any mix of them), and nothing else; None otherwise (then
        nothing of it was taken: the signing streams are unchanged). One return per reason a
        frame is not the hot path's."""
        key = self.codec.key
        stamps: dict[tuple[int, int, int], int] = {}  # this datagram's, committed at the end
        clock = self.codec.signing_timestamp if key is not None else 0
        kinds = _KINDS
        out: list[Frame] = []
        pos, end = 0, len(data)
        while pos < end:
            if end - pos < HEADER_V2 + 2 or data[pos] != V2:
                return None
            plen, incompat = data[pos + 1], data[pos + 2]
            sysid = data[pos + 5]
            if incompat & ~SIGNED or sysid not in sysids or data[pos + 6] != compid:
                return None
            msgid = data[pos + 7] | data[pos + 8] << 8 | data[pos + 9] << 16
            kind = kinds.get(msgid)
            if kind is None:
                return None
            body = pos + HEADER_V2 + plen
            stop = body + 2 + (SIGNATURE if incompat else 0)
            if stop > end:
                return None
            crc = mcrf4xx(kind.crc_extra, mcrf4xx(data[pos + 1 : body]))
            if crc != data[body] | data[body + 1] << 8:
                return None
            signed = False
            if key is not None:
                if incompat:
                    stream = (data[body + 2], sysid, compid)
                    stamp = int.from_bytes(data[body + 3 : body + 9], "little")
                    last = stamps.get(stream)
                    if last is None:
                        last = self.codec.stream_timestamps.get(stream)
                    if last is not None:
                        if stamp <= last:
                            return None  # a replay: pymavlink refuses it (or takes it unsigned)
                    elif stamp + _NEW_STREAM_SLACK < clock:
                        return None
                    digest = hashlib.sha256(key + data[pos : stop - 6]).digest()
                    if digest[:6] != data[stop - 6 : stop]:
                        return None
                    stamps[stream] = stamp
                    clock = max(clock, stamp)
                    signed = True
                elif not kind.unsigned_ok:
                    return None
            payload = data[pos + HEADER_V2 : body]
            if plen < kind.size:
                payload += bytes(kind.size - plen)
            elif plen > kind.size:
                payload = payload[: kind.size]  # extensions this dialect has not: pymavlink's cut
            out.append((msgid, payload, signed, data[pos:stop]))
            pos = stop
        if stamps:
            self.codec.stream_timestamps.update(stamps)
            self.codec.signing_timestamp = clock
        return out or None


class HotMessage:
    """One hot frame as a message (mavlink.Message and its accessors: the fields as attributes,
    char[] cut at the first NUL as pymavlink cuts it): the roster's own per-message handlers
    read it as they read pymavlink's, without pymavlink's parse."""

    def __init__(self, frame: Frame, sysid: int, compid: int) -> None:
        msgid, payload, signed, raw = frame
        kind = _KINDS[msgid]
        values = kind.unpack.unpack(payload)
        for name, value in zip(kind.dtype.names or (), values, strict=True):
            setattr(self, name, value.split(b"\0", 1)[0] if isinstance(value, bytes) else value)
        self._type, self._src, self._comp = kind.name, sysid, compid
        self._signed, self._frame = signed, raw
        self._names = kind.dtype.names or ()

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:  # noqa: N802 (pymavlink's name)
        return self._src

    def get_srcComponent(self) -> int:  # noqa: N802
        return self._comp

    def get_signed(self) -> bool:
        return self._signed

    def get_msgbuf(self) -> bytes:
        return self._frame

    def get_fieldnames(self) -> tuple[str, ...]:
        return self._names
