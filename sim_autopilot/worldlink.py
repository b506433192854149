"""The link between the process that owns a mission's world and the processes that own the
MAVLink links of slices of its fleet (sim-autopilot --world-serve / --world / --processes).

One process owns the world: it alone steps the physics (swarmd.core.world.advance over the
whole fleet, the predators and the target) and draws the disturbance, from one generator in
fleet-index order. Every other process owns the vehicles (state machines, codecs, UDP sockets)
of a contiguous slice of fleet indices. Each physics tick, over one TCP connection per link
process, in lockstep:

    world -> link  REQUEST  tick, mission time
    link -> world  COMMANDS its slice's (u1, u2) and airborne flags, its vehicles' deaths and
                   boots (mission faults), whether one of them is in OFFBOARD; under lockstep
                   whether swarmd's mission flies (its ACTIVE heartbeat heard)
    world -> link  RESULT   its slice's poses (x, y, heading), who was caught by which
                   predator, the threats to report (when perception is due), the mission time
                   of the step (the mission may start with it)

So the world's trajectory is a function of the mission, the seed and the vehicles' commands
tick by tick, whatever process computed which command: the same as in one process.

Under lockstep (sim_autopilot.lockstep; both ends must say --lockstep, checked at HELLO) the
link process's clock is the world's: tick k is world time k * dt, a REQUEST must be for the
tick after the last, and the link answers it only once its own locked vehicles have their
setpoints for the step (its own Gate, its own counted timeout), so the world steps once every
process's vehicles are ready; with none locked it paces the step (--time-scale) before it
answers, as one process does before it steps.

Frames are a 4-byte big-endian length and a payload whose first byte is its kind; numbers are
little-endian float64 / int32 / int8 arrays of exactly the sizes the header and the slice say.
The port is a control plane between processes of one simulation, unauthenticated: serve it on
loopback or a private network. Still, every frame is checked (size, kind, tick, finite
numbers, flags in range) and a bad one ends the connection with an error naming it.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import logging
import math
import socket
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarmd.errors import LinkError
from swarmd.mission import Mission

log = logging.getLogger(__name__)

PROTOCOL = 2  # 2: lockstep (HELLO's flag, COMMANDS' ACTIVE, RESULT's mission time)
MAX_FRAME = 1 << 24  # bytes: far above any fleet's frame, far below what would exhaust memory
HELLO_MAX = 4096

HELLO, WELCOME, REQUEST, COMMANDS, RESULT = 1, 2, 3, 4, 5
_REQUEST = struct.Struct("<BQd")  # kind, tick, mission time (NaN: not started)
_COMMANDS = struct.Struct("<BQIB")  # kind, tick, n, flags (OFFBOARD | ACTIVE)
_RESULT = struct.Struct("<BQIId")  # kind, tick, n, contacts, mission time (NaN: not started)

# COMMANDS' flags: a vehicle of the slice is in OFFBOARD; under lockstep, one of them heard
# swarmd's ACTIVE heartbeat (its mission flies).
OFFBOARD, ACTIVE = 1, 2
FLAGS = OFFBOARD | ACTIVE

# A vehicle's world edit in COMMANDS (from its process's fault injector).
NO_EDIT, KILL, BOOT = 0, 1, 2

Array = npt.NDArray[np.float64]


def mission_digest(mission: Mission, rate_hz: float, ids_per_network: int) -> str:
    """What two processes must agree on to share a world: the mission (seed included), the
    physics rate and the networks' id spaces."""
    text = json.dumps(
        [mission.model_dump(mode="json"), rate_hz, ids_per_network], sort_keys=True
    ).encode()
    return hashlib.sha256(text).hexdigest()


@dataclass(frozen=True, slots=True)
class Commands:
    """One slice's input to a physics tick, in fleet-index order."""

    tick: int
    u1: Array
    u2: Array
    airborne: npt.NDArray[np.bool_]
    edits: npt.NDArray[np.int8]  # NO_EDIT, KILL or BOOT per vehicle
    offboard: bool  # one of its vehicles is in OFFBOARD
    active: bool = False  # lockstep: one of its vehicles heard swarmd's ACTIVE heartbeat


@dataclass(frozen=True, slots=True)
class Result:
    """One slice's output of a physics tick: poses (n, 3) x, y, heading; caught[i] the
    predator that caught vehicle i this tick or -1; contacts (m, 5) icao, x, y, vx, vy, or
    None when no threat report is due; the world's mission time at the step (None: the
    mission has not started)."""

    tick: int
    pose: Array
    caught: npt.NDArray[np.int32]
    contacts: Array | None
    mission_time: float | None = None


def encode_hello(digest: str, lo: int, hi: int, lockstep: bool = False) -> bytes:
    body = {"protocol": PROTOCOL, "mission": digest, "slice": [lo, hi], "lockstep": lockstep}
    return bytes([HELLO]) + json.dumps(body).encode()


def decode_hello(payload: bytes) -> tuple[str, int, int, bool]:
    """(digest, lo, hi, lockstep) of a HELLO, or LinkError naming what is wrong."""
    if not payload or payload[0] != HELLO or len(payload) > HELLO_MAX:
        raise LinkError("world link: expected a HELLO frame first")
    try:
        body = json.loads(payload[1:])
        protocol = body["protocol"]
        if protocol != PROTOCOL:
            raise LinkError(f"world link: protocol {protocol!r}, this process speaks {PROTOCOL}")
        digest, (lo, hi), lockstep = body["mission"], body["slice"], body["lockstep"]
    except (ValueError, KeyError, TypeError):
        raise LinkError("world link: a malformed HELLO") from None
    if not (isinstance(digest, str) and isinstance(lo, int) and isinstance(hi, int)):
        raise LinkError("world link: a malformed HELLO")
    if not isinstance(lockstep, bool):
        raise LinkError(f"world link: a HELLO whose lockstep is {lockstep!r}, not true or false")
    return digest, lo, hi, lockstep


def encode_welcome(error: str | None = None) -> bytes:
    return bytes([WELCOME]) + json.dumps({"error": error}).encode()


def decode_welcome(payload: bytes) -> None:
    """Nothing if the world took the slice; LinkError with the world's reason if not."""
    if not payload or payload[0] != WELCOME or len(payload) > HELLO_MAX:
        raise LinkError("world link: expected a WELCOME frame")
    try:
        error = json.loads(payload[1:])["error"]
    except (ValueError, KeyError, TypeError):
        raise LinkError("world link: a malformed WELCOME") from None
    if error is not None:
        raise LinkError(f"the world refused this slice: {error}")


def encode_request(tick: int, mission_time: float | None) -> bytes:
    return _REQUEST.pack(REQUEST, tick, math.nan if mission_time is None else mission_time)


def decode_request(payload: bytes) -> tuple[int, float | None]:
    if len(payload) != _REQUEST.size or payload[0] != REQUEST:
        raise LinkError(f"world link: expected a REQUEST frame of {_REQUEST.size} bytes")
    _, tick, t = _REQUEST.unpack(payload)
    if math.isinf(t):
        raise LinkError("world link: a REQUEST with an infinite mission time")
    return tick, None if math.isnan(t) else t


def encode_commands(c: Commands) -> bytes:
    n = len(c.u1)
    flags = OFFBOARD * c.offboard | ACTIVE * c.active
    return b"".join(
        (
            _COMMANDS.pack(COMMANDS, c.tick, n, flags),
            np.ascontiguousarray(c.u1, "<f8").tobytes(),
            np.ascontiguousarray(c.u2, "<f8").tobytes(),
            np.ascontiguousarray(c.airborne, "u1").tobytes(),
            np.ascontiguousarray(c.edits, "i1").tobytes(),
        )
    )


def decode_commands(payload: bytes, tick: int, n: int) -> Commands:
    """A COMMANDS frame for `tick` of a slice of `n` vehicles, checked."""
    head = _COMMANDS.size
    if len(payload) != head + n * 18 or payload[0] != COMMANDS:
        raise LinkError(f"world link: expected a COMMANDS frame of {head + n * 18} bytes")
    _, got, count, flags = _COMMANDS.unpack_from(payload)
    if got != tick or count != n:
        raise LinkError(f"world link: COMMANDS for tick {got} of {count}, expected {tick} of {n}")
    if flags & ~FLAGS:
        raise LinkError(f"world link: COMMANDS flags {flags:#04x}, only {FLAGS:#04x} are defined")
    u1 = np.frombuffer(payload, "<f8", n, head).astype(np.float64)
    u2 = np.frombuffer(payload, "<f8", n, head + 8 * n).astype(np.float64)
    airborne = np.frombuffer(payload, "u1", n, head + 16 * n)
    edits = np.frombuffer(payload, "i1", n, head + 17 * n).astype(np.int8)
    if not (np.isfinite(u1).all() and np.isfinite(u2).all()):
        raise LinkError("world link: a non-finite command")
    if (airborne > 1).any() or ((edits < NO_EDIT) | (edits > BOOT)).any():
        raise LinkError("world link: a flag out of range in COMMANDS")
    return Commands(
        got,
        u1,
        u2,
        airborne.astype(bool),
        edits,
        offboard=bool(flags & OFFBOARD),
        active=bool(flags & ACTIVE),
    )


def encode_result(r: Result) -> bytes:
    contacts = np.zeros((0, 5)) if r.contacts is None else r.contacts
    m1 = len(contacts) + (r.contacts is not None)
    t = math.nan if r.mission_time is None else r.mission_time
    return b"".join(
        (
            _RESULT.pack(RESULT, r.tick, len(r.pose), m1, t),
            np.ascontiguousarray(r.pose, "<f8").tobytes(),
            np.ascontiguousarray(r.caught, "<i4").tobytes(),
            np.ascontiguousarray(contacts, "<f8").tobytes(),
        )
    )


def decode_result(payload: bytes, tick: int, n: int, n_predators: int) -> Result:
    """A RESULT frame for `tick` of a slice of `n` vehicles in a world of `n_predators`."""
    head = _RESULT.size
    if len(payload) < head or payload[0] != RESULT:
        raise LinkError("world link: expected a RESULT frame")
    _, got, count, m1, t = _RESULT.unpack_from(payload)
    m = m1 - 1  # 0 on the wire: no report due
    if got != tick or count != n or m > n_predators + 1:
        raise LinkError(f"world link: RESULT for tick {got} of {count}, expected {tick} of {n}")
    if math.isinf(t):
        raise LinkError("world link: a RESULT with an infinite mission time")
    size = head + n * 28 + max(m, 0) * 40
    if len(payload) != size:
        raise LinkError(f"world link: a RESULT frame of {len(payload)} bytes, expected {size}")
    pose = np.frombuffer(payload, "<f8", 3 * n, head).reshape(n, 3).astype(np.float64)
    caught = np.frombuffer(payload, "<i4", n, head + 24 * n).astype(np.int32)
    contacts = None
    if m >= 0:
        contacts = np.frombuffer(payload, "<f8", 5 * m, head + 28 * n).reshape(m, 5).copy()
    if not np.isfinite(pose).all() or (contacts is not None and not np.isfinite(contacts).all()):
        raise LinkError("world link: a non-finite number in RESULT")
    if ((caught < -1) | (caught >= n_predators)).any():
        raise LinkError("world link: a catch by no predator of this world in RESULT")
    return Result(got, pose, caught, contacts, None if math.isnan(t) else t)


async def read_frame(reader: asyncio.StreamReader, limit: int = MAX_FRAME) -> bytes:
    """One frame's payload; LinkError if the peer closed or announces more than `limit`."""
    try:
        (size,) = struct.unpack(">I", await reader.readexactly(4))
        if not 0 < size <= limit:
            raise LinkError(f"world link: a frame of {size} bytes (at most {limit})")
        return await reader.readexactly(size)
    except (asyncio.IncompleteReadError, ConnectionError):
        raise LinkError("world link: the other process closed the connection") from None


def write_frame(writer: asyncio.StreamWriter, payload: bytes) -> None:
    writer.write(struct.pack(">I", len(payload)) + payload)


@dataclass(slots=True)
class Peer:
    """A link process the world serves: its slice [lo, hi) and its connection."""

    lo: int
    hi: int
    reader: asyncio.StreamReader
    writer: asyncio.StreamWriter


def check_slice(lo: int, hi: int, free: Sequence[range]) -> str | None:
    """Why slice [lo, hi) cannot be taken from the `free` ranges, or None if it can."""
    if not lo < hi:
        return f"slice {lo}:{hi} is empty"
    if not any(lo >= r.start and hi <= r.stop for r in free):
        free_text = ", ".join(f"{r.start}:{r.stop}" for r in free) or "none"
        return f"slice {lo}:{hi} is not free (free: {free_text})"
    return None


def taken(free: list[range], lo: int, hi: int) -> list[range]:
    """The free ranges with [lo, hi) taken out (it lies within one of them)."""
    out: list[range] = []
    for r in free:
        if lo >= r.start and hi <= r.stop:
            out.extend(x for x in (range(r.start, lo), range(hi, r.stop)) if x)
        else:
            out.append(r)
    return out


HELLO_TIMEOUT = 10.0  # wall s for a connecting link process to say which slice it owns
TICK_TIMEOUT = 30.0  # wall s for every link process to answer one tick: a hung one ends it


class WorldServer:
    """The world's end: accepts link processes until their slices cover `remote`, then
    exchanges each tick with all of them. `async with WorldServer(...) as server:`."""

    def __init__(
        self,
        listen: tuple[str, int] | socket.socket,
        digest: str,
        remote: range,
        *,
        lockstep: bool = False,
    ) -> None:
        self._listen = listen
        self._digest = digest
        self.lockstep = lockstep  # the link processes must say the same in their HELLO
        self.free: list[range] = [remote] if remote else []
        self.peers: list[Peer] = []
        self.covered = asyncio.Event()
        if not self.free:
            self.covered.set()
        self._server: asyncio.Server | None = None

    async def __aenter__(self) -> WorldServer:
        if isinstance(self._listen, socket.socket):
            self._server = await asyncio.start_server(self._accept, sock=self._listen)
        else:
            host, port = self._listen
            self._server = await asyncio.start_server(self._accept, host, port)
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._server is not None:
            self._server.close()
        for p in self.peers:
            p.writer.close()

    @property
    def address(self) -> tuple[str, int]:
        """Where it listens (host, port)."""
        if self._server is None:
            raise RuntimeError("WorldServer is not open")
        host, port = self._server.sockets[0].getsockname()[:2]
        return str(host), int(port)

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = writer.get_extra_info("peername")
        nodelay(writer)
        try:
            payload = await asyncio.wait_for(read_frame(reader, HELLO_MAX), HELLO_TIMEOUT)
            digest, lo, hi, lockstep = decode_hello(payload)
        except (LinkError, TimeoutError) as error:
            log.warning("world link from %s refused: %s", peer, error or "no HELLO in time")
            writer.close()
            return
        if digest != self._digest:
            why: str | None = "another mission, seed, physics rate or ids per network"
        elif lockstep != self.lockstep:
            why = (f"the world {'flies' if self.lockstep else 'does not fly'} in lockstep and "
                   f"the slice {'does' if lockstep else 'does not'}: give both or neither "
                   "--lockstep")  # fmt: skip
        else:
            why = check_slice(lo, hi, self.free)
        write_frame(writer, encode_welcome(why))
        if why is not None:
            log.warning("world link from %s refused: %s", peer, why)
            with contextlib.suppress(ConnectionError):
                await writer.drain()
            writer.close()
            return
        self.free = taken(self.free, lo, hi)
        self.peers = sorted([*self.peers, Peer(lo, hi, reader, writer)], key=lambda p: p.lo)
        log.info("the links of fleet slice %d:%d joined from %s", lo, hi, peer)
        if not self.free:
            self.covered.set()

    async def exchange(self, tick: int, mission_time: float | None) -> list[tuple[Peer, Commands]]:
        """Ask every link process for its commands of `tick`; all of them, in slice order."""
        request = encode_request(tick, mission_time)
        for p in self.peers:
            write_frame(p.writer, request)

        async def one(p: Peer) -> tuple[Peer, Commands]:
            try:
                await p.writer.drain()
            except ConnectionError:
                raise LinkError(
                    f"world link: the process of slice {p.lo}:{p.hi} went away"
                ) from None
            return p, decode_commands(await read_frame(p.reader), tick, p.hi - p.lo)

        try:
            async with asyncio.timeout(TICK_TIMEOUT), asyncio.TaskGroup() as group:
                tasks = [group.create_task(one(p)) for p in self.peers]
        except TimeoutError:
            raise LinkError(f"world link: a link process did not answer tick {tick}") from None
        return [t.result() for t in tasks]

    def publish(
        self,
        tick: int,
        pose: Array,
        caught: npt.NDArray[np.int32],
        contacts: Array | None,
        mission_time: float | None = None,
    ) -> None:
        """Send every link process its slice of the tick's result."""
        for p in self.peers:
            sl = slice(p.lo, p.hi)
            result = Result(tick, pose[sl], caught[sl], contacts, mission_time)
            write_frame(p.writer, encode_result(result))


Stream = tuple[asyncio.StreamReader, asyncio.StreamWriter]


async def connect(world: tuple[str, int], wait: float) -> Stream:
    """A connection to the world process, tried every half second for `wait` wall s."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + wait
    while True:
        try:
            reader, writer = await asyncio.open_connection(*world)
        except OSError as error:
            if loop.time() >= deadline:
                raise LinkError(
                    f"no world process at tcp:{world[0]}:{world[1]}: {error.strerror or error}"
                ) from None
            await asyncio.sleep(0.5)
            continue
        nodelay(writer)
        return reader, writer


def nodelay(writer: asyncio.StreamWriter) -> None:
    """No Nagle delay: each tick's small frames go at once, not after the peer's ACK."""
    sock = writer.get_extra_info("socket")
    if sock is not None:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
