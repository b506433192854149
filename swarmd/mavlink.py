"""The one door to pymavlink for swarmd and sim_autopilot alike: a typed facade over its
untyped dialect, and a Codec per MAVLink endpoint (a vehicle, or the daemon).

Every other module sees `Message` (a Protocol) and the accessors below; `Any` stays here.
"""

from __future__ import annotations

import hashlib
import math
import os
import time

# MAVLink 2 on every frame: QGroundControl drops MAVLink-1 frames other than HEARTBEAT, and
# pymavlink's mavutil picks the v1 or v2 dialect from this variable when it is first imported.
os.environ["MAVLINK20"] = "1"

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, cast

import numpy as np
from fastcrc.crc16 import mcrf4xx  # what pymavlink's own x25crc calls when fastcrc is there
from pymavlink import mavutil  # type: ignore[import-untyped]
from pymavlink.dialects.v20 import all as dialect  # type: ignore[import-untyped]

__all__ = [
    "Codec",
    "Message",
    "Parsed",
    "build",
    "const",
    "enum_name",
    "flt",
    "frame_bytes",
    "integer",
    "mavutil",
    "message_names",
    "msg_id",
    "signed",
    "text",
    "velocity_setpoint",
    "wire_layout",
]

Field = int | float | str | bytes | Sequence[int] | Sequence[float]


class Message(Protocol):
    """What the vehicle reads of a pymavlink message object."""

    def get_type(self) -> str: ...
    def get_srcSystem(self) -> int: ...  # noqa: N802 (pymavlink's name)
    def get_srcComponent(self) -> int: ...  # noqa: N802


def build(name: str, /, **fields: Field) -> Message:
    """A pymavlink message object of type `name` (e.g. "HEARTBEAT"); str fields become char[]."""
    cls = getattr(dialect, f"MAVLink_{name.lower()}_message")
    args = {k: v.encode("ascii", "replace") if isinstance(v, str) else v for k, v in fields.items()}
    return cast(Message, cls(**args))


@dataclass(frozen=True, slots=True)
class WireLayout:
    """How pymavlink's dialect lays out a message's payload (for the bulk path, mavlink_bulk.py)."""

    msgid: int
    crc_extra: int
    unpack_format: str  # struct format of the whole payload, wire order
    fieldnames: tuple[str, ...]  # declaration order
    orders: tuple[int, ...]  # orders[k]: the wire position of fieldnames[k]
    size: int  # bytes of the whole payload


def wire_layout(name: str) -> WireLayout:
    """The payload layout of message type `name`, as pymavlink's generated dialect has it."""
    cls = getattr(dialect, f"MAVLink_{name.lower()}_message")
    return WireLayout(
        int(cls.id), int(cls.crc_extra), str(cls.unpacker.format), tuple(cls.fieldnames),
        tuple(int(k) for k in cls.orders), int(cls.unpacker.size),
    )  # fmt: skip


def message_names() -> list[str]:
    """Every message type of the dialect, by name."""
    return [str(cls.msgname) for cls in dialect.mavlink_map.values()]


def msg_id(name: str) -> int:
    """The numeric id of a message type name."""
    return int(getattr(dialect, f"MAVLINK_MSG_ID_{name.upper()}"))


def velocity_setpoint(
    sysid: int, time_boot_ms: int, forward: float, yaw_rate_cw: float, down: float
) -> Message:
    """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_BODY_NED to the autopilot of `sysid`: forward
    speed (m/s), yaw rate (rad/s, clockwise seen from above, as MAVLink's z axis points down)
    and a vertical speed (m/s, down), the rest ignored (type_mask 1479)."""
    return build(
        "SET_POSITION_TARGET_LOCAL_NED", time_boot_ms=time_boot_ms, target_system=sysid,
        target_component=1, coordinate_frame=BODY_NED, type_mask=VELOCITY_YAW_RATE, x=0.0,
        y=0.0, z=0.0, vx=forward, vy=0.0, vz=down, afx=0.0, afy=0.0, afz=0.0, yaw=0.0,
        yaw_rate=yaw_rate_cw,
    )  # fmt: skip


def const(name: str) -> int:
    """A MAVLink enum value by its name, e.g. const("MAV_CMD_NAV_TAKEOFF") == 22."""
    return int(getattr(dialect, name))


def enum_name(enum: str, value: int) -> str:
    """The name of `value` in MAVLink enum `enum` ("MAV_RESULT", 2 -> "MAV_RESULT_DENIED"),
    or "<enum> <value>" for a value the dialect does not know."""
    entry = dialect.enums.get(enum, {}).get(value)
    return str(entry.name) if entry is not None else f"{enum} {value}"


def frame_bytes(msg: Message) -> bytes:
    """The wire bytes of a parsed message (its whole frame, signature included)."""
    return bytes(cast(Any, msg).get_msgbuf())


def signed(msg: Message) -> bool:
    """Whether the frame of a parsed message carried a signature that verified (always False
    on a codec without a key, which checks none)."""
    return bool(cast(Any, msg).get_signed())


def has(msg: Message, name: str) -> bool:
    """Whether the message has a field `name` (e.g. target_system)."""
    return name in cast(Any, msg).get_fieldnames()


def flt(msg: Message, name: str) -> float:
    """A numeric field as float (NaN stays NaN)."""
    return float(getattr(msg, name))


def integer(msg: Message, name: str) -> int:
    """An integer field."""
    return int(getattr(msg, name))


def text(msg: Message, name: str) -> str:
    """A char[] field as str (pymavlink already strips the NUL padding)."""
    value = getattr(msg, name)
    return value.decode("ascii", "replace") if isinstance(value, bytes) else str(value)


def fields(msg: Message) -> dict[str, object]:
    """All fields, for tests and logs."""
    return dict(cast(Any, msg).to_dict())


def is_finite(*values: float) -> bool:
    """True when no value is NaN or infinite."""
    return all(math.isfinite(v) for v in values)


@dataclass(frozen=True, slots=True)
class Parsed:
    """What one datagram held: the good messages and how many frames were bad."""

    messages: tuple[Message, ...]
    errors: int  # bad prefix, bad CRC, bad length, truncated tail
    bad_signatures: int = 0  # unsigned, wrongly signed or replayed, with signing on


BODY_NED = int(dialect.MAV_FRAME_BODY_NED)
VELOCITY_YAW_RATE = 0x05C7  # type_mask: use velocity and yaw rate, ignore the rest
_SETPOINT_ID = int(dialect.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED)
_SETPOINT_CRC_EXTRA = int(dialect.MAVLink_set_position_target_local_ned_message.crc_extra)
# The whole MAVLink 2 frame of an unsigned SET_POSITION_TARGET_LOCAL_NED: header, payload in
# wire order (by field size), CRC. Its last payload byte is the frame (never 0), so MAVLink 2's
# trailing-zero truncation never shortens it.
_SETPOINT_FRAME = np.dtype(
    [
        ("stx", "u1"),
        ("len", "u1"),
        ("incompat", "u1"),
        ("compat", "u1"),
        ("seq", "u1"),
        ("sysid", "u1"),
        ("compid", "u1"),
        ("msgid", "<u2"),
        ("msgid_hi", "u1"),
        ("time_boot_ms", "<u4"),
        ("x", "<f4"),
        ("y", "<f4"),
        ("z", "<f4"),
        ("vx", "<f4"),
        ("vy", "<f4"),
        ("vz", "<f4"),
        ("afx", "<f4"),
        ("afy", "<f4"),
        ("afz", "<f4"),
        ("yaw", "<f4"),
        ("yaw_rate", "<f4"),
        ("type_mask", "<u2"),
        ("target_system", "u1"),
        ("target_component", "u1"),
        ("frame", "u1"),
    ]
)  # fmt: skip  (the CRC, 2 more bytes, is appended per frame)
_SETPOINT_PAYLOAD = _SETPOINT_FRAME.itemsize - 10

# What PX4 accepts unsigned even with signing on (MAVLINK-VEHICLE.md).
UNSIGNED_ALLOWED = frozenset({"RADIO_STATUS", "ADSB_VEHICLE", "COLLISION"})
_SIGNING_EPOCH = 1420070400  # 2015-01-01, the origin of MAVLink 2 signing timestamps


def signing_key(passphrase: str) -> bytes:
    """The 32-byte signing key of a passphrase: its SHA-256, as MAVProxy and QGC derive it."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def _verified_first(mav: Any) -> Any:
    """pymavlink's check_signature with its stream timestamp updated only for a frame whose
    signature verifies. pymavlink stores the timestamp before checking the signature, so one
    forged frame with a future timestamp would make every later genuine frame of that stream
    look like a replay; the MAVLink signing spec accepts timestamps of verified frames only."""
    original = mav.check_signature

    def check(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        stamps = mav.signing.stream_timestamps
        key = (msgbuf[-13], src_system, src_component)
        before = stamps.get(key)
        ok = bool(original(msgbuf, src_system, src_component))
        if not ok:
            if before is None:
                stamps.pop(key, None)
            else:
                stamps[key] = before
        return ok

    return check


class Codec:
    """Encode and parse MAVLink 2 as system `sysid`, component `compid` (pymavlink's 255/0
    defaults replaced). One per vehicle: the sequence number is per sender."""

    def __init__(
        self,
        sysid: int,
        compid: int = 1,
        key: bytes | None = None,
        link_id: int = 0,
        now: float | None = None,
    ) -> None:
        self._mav: Any = dialect.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._mav.robust_parsing = True  # bad frames come back as data, not exceptions
        if key is not None:
            self._sign(key, link_id, time.time() if now is None else now)

    def _sign(self, key: bytes, link_id: int, now: float) -> None:
        """MAVLink 2 signing (pymavlink's): sign every frame sent; accept only frames signed
        with `key` and newer than the last from their stream (replays are rejected), except the
        messages PX4 takes unsigned."""
        if len(key) != 32:
            raise ValueError(f"a MAVLink signing key is 32 bytes, got {len(key)}")
        allowed = {msg_id(name) for name in UNSIGNED_ALLOWED}
        signing = self._mav.signing
        signing.secret_key = key
        signing.sign_outgoing = True
        signing.link_id = link_id
        signing.timestamp = int(max(0.0, now - _SIGNING_EPOCH) * 100_000)  # 10 us units
        signing.allow_unsigned_callback = lambda _mav, msgid: msgid in allowed
        self._mav.check_signature = _verified_first(self._mav)

    @property
    def signed(self) -> bool:
        return self._mav.signing.secret_key is not None

    @property
    def key(self) -> bytes | None:
        """The signing key, None on an unsigned link."""
        key = self._mav.signing.secret_key
        return None if key is None else bytes(key)

    @property
    def stream_timestamps(self) -> dict[tuple[int, int, int], int]:
        """The newest verified timestamp of each signing stream (link id, system, component):
        pymavlink's own table, which the bulk path (mavlink_bulk.py) reads and moves on too."""
        return cast(dict[tuple[int, int, int], int], self._mav.signing.stream_timestamps)

    @property
    def signing_timestamp(self) -> int:
        """The signing clock (10 us units since 2015): the next frame sent is stamped with it;
        a frame received verified moves it on to its own timestamp if newer."""
        return int(self._mav.signing.timestamp)

    @signing_timestamp.setter
    def signing_timestamp(self, value: int) -> None:
        self._mav.signing.timestamp = value

    @property
    def sysid(self) -> int:
        return int(self._mav.srcSystem)

    def encode(self, msg: Message, seq: int | None = None) -> bytes:
        """The frame of `msg` from this codec's ids; advances the sequence number (or numbers
        it `seq`, a destination's own: a signed frame is packed with it, then signed)."""
        mav = self._mav
        if seq is not None:
            mav.seq = seq
        buf = bytes(cast(Any, msg).pack(mav))
        mav.seq = (mav.seq + 1) % 256
        return buf

    def encode_velocity_setpoints(
        self,
        target_system: Sequence[int],
        time_boot_ms: int,
        forward: np.ndarray,
        yaw_rate: np.ndarray,
        down: np.ndarray,
        seq: Sequence[int] | None = None,
    ) -> list[bytes]:
        """SET_POSITION_TARGET_LOCAL_NED frames, body frame, velocity + yaw rate (type_mask
        1479), one per target system, as `encode` would make them one by one (the tests hold
        the bytes equal) but built for the whole fleet at once: at hundreds of vehicles per
        tick, pymavlink's per-message packing is most of the daemon's latency. On a signed
        link each frame is signed as pymavlink's `sign_packet` does (link id, the signing
        clock, one tick more per frame, SHA-256 of key and frame cut to 48 bits), and the
        clock left where pymavlink would leave it. `seq`: each frame's sequence number (its
        destination's), instead of this codec's running on."""
        n = len(target_system)
        mav = self._mav
        rows = np.zeros(n, dtype=_SETPOINT_FRAME)
        key = self.key
        rows["stx"] = 0xFD
        rows["len"] = _SETPOINT_PAYLOAD
        rows["incompat"] = 0 if key is None else 1  # MAVLINK_IFLAG_SIGNED
        rows["seq"] = (mav.seq + np.arange(n)) % 256 if seq is None else seq
        rows["sysid"] = mav.srcSystem
        rows["compid"] = mav.srcComponent
        rows["msgid"] = _SETPOINT_ID
        rows["time_boot_ms"] = time_boot_ms
        rows["vx"] = forward
        rows["vz"] = down
        rows["yaw_rate"] = yaw_rate
        rows["type_mask"] = VELOCITY_YAW_RATE
        rows["target_system"] = target_system
        rows["target_component"] = 1
        rows["frame"] = BODY_NED
        raw = rows.tobytes()
        size = _SETPOINT_FRAME.itemsize
        extra = bytes([_SETPOINT_CRC_EXTRA])
        mav.seq = (mav.seq + n) % 256
        # CRC-16/MCRF4XX over header and payload, then the CRC extra, little-endian at the end.
        frames = [
            (f := raw[k * size : (k + 1) * size])
            + mcrf4xx(extra, mcrf4xx(f[1:])).to_bytes(2, "little")
            for k in range(n)
        ]
        if key is None:
            return frames
        signing = mav.signing
        link, stamp = bytes([signing.link_id]), int(signing.timestamp)
        signing.timestamp = stamp + n
        sha = hashlib.sha256
        return [
            (g := f + link + (stamp + k).to_bytes(6, "little")) + sha(key + g).digest()[:6]
            for k, f in enumerate(frames)
        ]

    def parse(self, datagram: bytes) -> Parsed:
        """Every frame of one UDP datagram. A frame never spans datagrams, so a partial frame
        left at the end is counted as an error and discarded rather than glued to the next."""
        mav = self._mav
        good: list[Message] = []
        errors = 0
        try:
            frames = mav.parse_buffer(datagram) or []
        except Exception:  # a trust boundary: nothing from the wire may escape
            frames, errors = [], 1
        bad_signatures = 0
        for frame in frames:
            kind = frame.get_type()
            if kind == "BAD_DATA" and getattr(frame, "reason", "") == "Invalid signature":
                bad_signatures += 1
            elif kind == "BAD_DATA":
                errors += 1
            else:
                good.append(cast(Message, frame))
        if mav.buf_len() > 0:
            errors += 1
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = dialect.HEADER_LEN_V1 + 2
        return Parsed(tuple(good), errors, bad_signatures)
