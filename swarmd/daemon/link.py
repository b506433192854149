"""swarmd's MAVLink links: one codec per MAVLink network (its signing streams) over a Transport
(transport.py: UDP sockets, or memory in the tests). Vehicles are answered at the address they
send from. swarmd's own frames (255/191) are numbered per destination address (each vehicle's,
each ground station's): a receiver sees only its part of swarmd's traffic, and counts every gap
in a sender's sequence as loss (one counter for everything showed MAVProxy 9.1 %).

`async with MavlinkLink(...) as link:` opens the transport; every parsed frame goes to
`on_message(network, addr, msg)` (or `on_gcs` when a ground station sent it, forwarding the
rest to the ground stations as a router does, as far as the router's forwarding lets it: some
vehicles, thinned) and to the tlog, every frame sent too.

The hot path (`attach_hot`): a datagram from a fleet address (a vehicle's own, or a router's
that several vehicles share) holding nothing but good HEARTBEAT, ATTITUDE, GLOBAL_POSITION_INT
and ADSB_VEHICLE frames of the autopilots of fleet vehicles at that address (mavlink_bulk.py)
is not parsed by pymavlink: checked as pymavlink checks it (CRC, signature, replay), its frames
go to `on_message` one by one, each as a light HotMessage of its own sender instead of a
pymavlink object; any other datagram goes to pymavlink whole, except a router's that mixes
hot frames with others (its vehicles' SYS_STATUS, acks): that one is cut at its frames' bounds
(mavlink_bulk.runs) and each run taken hot or parsed by pymavlink, in order.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import numpy as np

from swarmd import mavlink as mav
from swarmd.clock import Timekeeper
from swarmd.daemon.forwarding import INSTANCE_FIELDS
from swarmd.daemon.protocol import AUTOPILOT
from swarmd.daemon.router import Router
from swarmd.daemon.tlog import Tlog
from swarmd.daemon.transport import Addr, Transport
from swarmd.mavlink_bulk import HOT, BulkDecoder, Frame, HotMessage, payload_dtype, runs, sender

log = logging.getLogger(__name__)


# Where the hot messages of INSTANCE_FIELDS (ADSB_VEHICLE's ICAO_address, a uint32) sit in their
# payload, for the forwarding's rate cap per aircraft reported.
def _offset(name: str) -> int:
    fields = payload_dtype(name).fields
    assert fields is not None
    return int(fields[INSTANCE_FIELDS[mav.msg_id(name)]][1])


_INSTANCE_AT = {mav.msg_id(n): _offset(n) for n in HOT if mav.msg_id(n) in INSTANCE_FIELDS}

OnMessage = Callable[[int, Addr, mav.Message], None]
# (network, addr) -> the fleet vehicles there, {system id: fleet index}, or None
Owner = Callable[[int, Addr], Mapping[int, int] | None]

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


def _ignore(network: int, addr: Addr, msg: mav.Message) -> None:
    del network, addr, msg


class MavlinkLink:
    """The codecs and tlog of every MAVLink network swarmd speaks on, over one transport."""

    def __init__(
        self,
        transport: Transport,
        networks: int,
        clock: Timekeeper,
        *,
        key: bytes | None = None,
        tlog: Tlog | None = None,
        router: Router | None = None,
    ) -> None:
        self.transport = transport
        self.networks = networks
        self.router = router
        self.clock = clock
        self.tlog = tlog
        self.codecs = [mav.Codec(SYSID, COMPID, key=key, link_id=k) for k in range(networks)]
        self.seqs: list[dict[Addr, int]] = [{} for _ in range(networks)]  # the next, per address
        self.counts = LinkCounts()
        self.on_message: OnMessage = _ignore
        self.on_gcs: OnMessage | None = None
        self.decoders = [BulkDecoder(codec) for codec in self.codecs]
        self.owner: Owner | None = None

    def attach(self, on_message: OnMessage, on_gcs: OnMessage | None = None) -> None:
        """Who hears what comes in: the vehicles' frames, and the ground stations'."""
        self.on_message, self.on_gcs = on_message, on_gcs

    def attach_hot(self, owner: Owner) -> None:
        """The hot path: `owner(network, addr)` says which fleet vehicles `addr` is the known
        address of ({system id: fleet index}, or None); only their hot frames skip pymavlink."""
        self.owner = owner

    async def __aenter__(self) -> MavlinkLink:
        await self.transport.open(self.networks, self._received, self._send_error)
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.transport.close()

    @property
    def ports(self) -> list[int]:
        return self.transport.ports

    def hold_from(self, when: float) -> None:
        """From `when` (time.monotonic seconds) on, read nothing until `release`: what comes
        meanwhile waits, in order."""
        self.transport.hold_from(when)

    def release(self) -> None:
        """Read what waited, in order, and what comes."""
        self.transport.release()

    def _send_error(self) -> None:
        self.counts.send_errors += 1

    def _received(self, network: int, datagrams: list[tuple[bytes, Addr]]) -> None:
        """Datagrams read from `network`'s socket (UdpTransport: one), in the order they came."""
        owner, router = self.owner, self.router
        if owner is None:
            for data, addr in datagrams:
                self._parse(network, data, addr)
            return
        decoder = self.decoders[network]
        for data, addr in datagrams:
            from_gcs = router is not None and router.is_gcs(network, addr)
            own = None if from_gcs else owner(network, addr)
            if own is None:
                self._parse(network, data, addr)
                continue
            frames = decoder.scan(data, own, AUTOPILOT)
            if frames is not None:
                self._hot(network, addr, data, frames)
                continue
            parts = runs(data, own, AUTOPILOT) if len(own) > 1 else None
            if parts is None or len(parts) == 1:  # one vehicle's, or nothing to take
                self._parse(network, data, addr)
                continue
            self.counts.datagrams_in += 1  # a router's mixed datagram, run by run in order
            for run, may in parts:
                frames = decoder.scan(run, own, AUTOPILOT) if may else None
                if frames is None:
                    self._parse(network, run, addr, whole=False)
                else:
                    self._hot(network, addr, run, frames, whole=False)

    def _hot(
        self, network: int, addr: Addr, data: bytes, frames: list[Frame], whole: bool = True
    ) -> None:
        """`data`'s hot `frames` to the handler, the tlog and the ground stations (`whole`:
        `data` is a datagram, not a run of one)."""
        router, tlog = self.router, self.tlog
        self.counts.datagrams_in += int(whole)
        self.counts.frames_in += len(frames)
        for frame in frames:
            hot = HotMessage(frame, sender(frame), AUTOPILOT)
            self._handle(self.on_message, network, addr, hot)
        if tlog is not None:
            stamp = self.clock.unix(self.clock.now())
            for frame in frames:
                tlog.write(frame[3], stamp)
        if router is not None and (forward := router.endpoints(network)):
            if router.forwarding.everything:
                out, sent = data, len(frames)
            else:
                out, sent = self._admitted_hot(network, frames, router)
            for gcs in forward if out else ():
                self._sendto(network, out, gcs)
            router.frames_to_gcs += sent * len(forward)

    def _handle(self, handle: OnMessage, network: int, addr: Addr, msg: mav.Message) -> None:
        try:
            handle(network, addr, msg)
        except Exception:  # a trust boundary: no frame may stop the daemon
            self.counts.handler_errors += 1
            if self.counts.handler_errors == 1:
                log.exception("handling %s from %s failed (counted)", msg.get_type(), addr)

    def _parse(self, network: int, data: bytes, addr: Addr, whole: bool = True) -> None:
        """One datagram (or, not `whole`, a run of a datagram's frames) through pymavlink (the
        full path)."""
        self.counts.datagrams_in += int(whole)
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
            self._handle(handle, network, addr, msg)
        if forward and parsed.messages and router is not None:
            if router.forwarding.everything:
                out, sent = data if clean else b"".join(good), len(parsed.messages)
            else:
                out, sent = self._admitted(network, parsed.messages, router)
            for gcs in forward if out else ():
                self._sendto(network, out, gcs)
            router.frames_to_gcs += sent * len(forward)

    @staticmethod
    def _admitted(
        network: int, messages: Sequence[mav.Message], router: Router
    ) -> tuple[bytes, int]:
        """The frames of a datagram the forwarding lets through now, joined, and how many."""
        admit, t = router.forwarding.admit, router.wall()
        out = []
        for msg in messages:
            m: Any = msg  # a pymavlink message: a field is an attribute (fast)
            msgid = m.get_msgId()
            addressed = getattr(m, "target_system", 0) != 0
            field = INSTANCE_FIELDS.get(msgid)
            instance = 0 if field is None else int(getattr(m, field, 0))
            if admit(network, m.get_srcSystem(), msgid, addressed, t, instance):
                out.append(mav.frame_bytes(msg))
        return b"".join(out), len(out)

    @staticmethod
    def _admitted_hot(network: int, frames: Sequence[Frame], router: Router) -> tuple[bytes, int]:
        """`_admitted` for the hot path's frames (none addressed to a system), each of its own
        sender: an INSTANCE_FIELDS type's instance read from its payload by its wire layout."""
        admit, t = router.forwarding.admit, router.wall()
        out = []
        for msgid, payload, _signed, frame in frames:
            offset = _INSTANCE_AT.get(msgid)
            instance = (
                0 if offset is None else int.from_bytes(payload[offset : offset + 4], "little")
            )
            if admit(network, frame[5], msgid, False, t, instance):  # its sender (sender())
                out.append(frame)
        return b"".join(out), len(out)

    def _sendto(self, network: int, data: bytes, addr: Addr) -> None:
        if not self.transport.sendto(network, data, addr):
            self.counts.send_errors += 1

    def _log(self, frame: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(frame, self.clock.unix(self.clock.now()))

    def send_raw(self, network: int, addr: Addr, frame: bytes) -> None:
        """A frame routed as it came (already in the tlog as received)."""
        if network < self.networks:
            self._sendto(network, frame, addr)

    def send_gcs(self, network: int, frame: bytes) -> None:
        """A frame of swarmd as a vehicle's companion (its system id, component 191) to every
        ground station of `network`, if that vehicle is shown (into the tlog all the same)."""
        if self.router is None or network >= self.networks:
            return
        if self.router.forwarding.shown(network, frame[5] if frame[0] == 0xFD else frame[3]):
            for gcs in self.router.endpoints(network):  # as the vehicle's companion: if shown
                self._sendto(network, frame, gcs)
        self.counts.frames_out += 1
        self._log(frame)

    def _seq(self, network: int, addr: Addr) -> int:
        """The sequence number of swarmd's next frame to `addr`, taken."""
        seqs = self.seqs[network]
        seq = seqs.get(addr, 0)
        seqs[addr] = (seq + 1) & 0xFF
        return seq

    def send_gcs_message(self, network: int, msg: mav.Message) -> None:
        """`msg` from swarmd itself (255/191) to every ground station of `network`, packed
        (and signed) for each with its own sequence number; into the tlog once."""
        if self.router is None or network >= self.networks:
            return
        codec = self.codecs[network]
        frame = b""
        for gcs in self.router.endpoints(network):
            out = codec.encode(msg, self._seq(network, gcs))
            self._sendto(network, out, gcs)
            frame = frame or out
        self.counts.frames_out += 1
        self._log(frame or codec.encode(msg))

    def send_setpoints(
        self,
        network: int,
        addrs: list[Addr],
        sysids: list[int],
        boot_ms: int,
        forward: np.ndarray,
        turn_cw: np.ndarray,
        down: np.ndarray,
    ) -> None:
        """A tick's velocity setpoints on `network`, vehicle k (system sysids[k]) at addrs[k],
        encoded for the whole network at once, sent packed per address (transport.per_address: the
        vehicles behind one router's address share datagrams); a full send buffer drops a
        datagram, as UDP does, each of its frames counted."""
        if network >= self.networks:
            return
        seqs, seq = self.seqs[network], []  # inline: about 0.2 us a frame
        for a in addrs:
            q = seqs.get(a, 0)
            seq.append(q)
            seqs[a] = (q + 1) & 0xFF
        frames = self.codecs[network].encode_velocity_setpoints(
            sysids, boot_ms, forward, turn_cw, down, seq
        )
        self.counts.send_errors += self.transport.send_batch(network, frames, addrs)
        if self.tlog is not None:
            stamp = self.clock.unix(self.clock.now())
            for frame in frames:
                self.tlog.write(frame, stamp)
        self.counts.frames_out += len(frames)

    def send(self, network: int, addr: Addr, msg: mav.Message) -> None:
        """Encode `msg` on `network`'s codec and send it to `addr` (buffered, never dropped)."""
        if network >= self.networks:
            return
        frame = self.codecs[network].encode(msg, self._seq(network, addr))
        self.transport.sendto(network, frame, addr, buffered=True)
        self.counts.frames_out += 1
        self._log(frame)
