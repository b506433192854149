"""A ground station that connects to every vehicle it hears as QGroundControl does
(`src/Vehicle/InitialConnectStateMachine.cc`, see ../shared/MAVLINK-VEHICLE.md): per vehicle,
all vehicles at once, REQUEST_MESSAGE for AUTOPILOT_VERSION, AVAILABLE_MODES,
COMPONENT_METADATA and PROTOCOL_VERSION (each answered or refused), the whole parameter list
(the missing ones read again one by one), then the mission, fence and rally counts. It keeps
when each vehicle finished, so a test can check that every one connects and a benchmark can
time it. Used by tests/integration/test_qgc_connect.py and benchmarks/qgc_connect.py.

Retries are QGroundControl's in spirit, not its exact timeouts: a request unanswered within
RETRY_S is sent again, up to TRIES times, and a vehicle that runs out of tries is failed with the
step it was in."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field

from swarmd import mavlink as mav

SYSID, COMPID = 255, 190  # QGroundControl's ids
RETRY_S = 1.0  # wall seconds before a request is sent again
TRIES = 5
PARAM_QUIET_S = 0.5  # no PARAM_VALUE for this long: read the missing ones one by one
REQUEST_MESSAGE = 512
AUTOPILOT_VERSION, AVAILABLE_MODES, COMPONENT_METADATA, PROTOCOL_VERSION = 148, 435, 397, 300
MISSION_TYPES = (0, 1, 2)  # mission, fence, rally
HEARTBEAT_S = 1.0


class ConnectError(Exception):
    """A vehicle that did not connect, with the step it stopped at."""


@dataclass
class Vehicle:
    """What the station learnt of one vehicle, and when (wall seconds from its heartbeat)."""

    sysid: int
    heard_at: float
    done_at: float | None = None
    failed: str | None = None
    steps: dict[str, float] = field(default_factory=dict)
    acks: dict[int, int] = field(default_factory=dict)  # requested message id -> MAV_RESULT
    request_acks: list[int] = field(default_factory=list)  # results of REQUEST_MESSAGE acks
    version: bool = False
    params: dict[int, str] = field(default_factory=dict)  # index -> name
    param_count: int | None = None
    param_rereads: int = 0
    counts: dict[int, int] = field(default_factory=dict)  # mission type -> MISSION_COUNT

    @property
    def seconds(self) -> float | None:
        return None if self.done_at is None else self.done_at - self.heard_at


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, station: QgcStation) -> None:
        self.station = station

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.station.received(data, addr)


class QgcStation:
    """``async with QgcStation(swarmd) as s:`` heartbeats to `peer` (QGroundControl with a UDP
    link to it), connects to every autopilot it hears; ``await s.connected(n)``. Without a
    peer it sends every datagram to every address it heard from, as QGroundControl's UDP link
    does with the vehicles that send to it (PX4 SITL's GCS link)."""

    def __init__(
        self, peer: tuple[str, int] | None, bind: tuple[str, int] = ("127.0.0.1", 0)
    ) -> None:
        self.peer = peer
        self.peers: dict[tuple[str, int], None] = {}  # heard from, in order
        self.bind = bind
        self.first_heard: float | None = None
        self.codec = mav.Codec(SYSID, COMPID)
        self.vehicles: dict[int, Vehicle] = {}
        self.frames_in = 0
        self.misaddressed = 0  # replies meant for another station or vehicle
        self._wake: dict[int, asyncio.Event] = defaultdict(asyncio.Event)
        self._tasks: list[asyncio.Task[None]] = []
        self._transport: asyncio.DatagramTransport | None = None

    @property
    def port(self) -> int:
        assert self._transport is not None
        return int(self._transport.get_extra_info("sockname")[1])

    async def __aenter__(self) -> QgcStation:
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Protocol(self), local_addr=self.bind
        )
        self._transport = transport
        self._tasks.append(asyncio.create_task(self._heartbeats()))
        return self

    async def __aexit__(self, *exc: object) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self._transport is not None:
            self._transport.close()

    def send(self, msg: mav.Message) -> None:
        assert self._transport is not None
        frame = self.codec.encode(msg)
        for peer in [self.peer] if self.peer is not None else list(self.peers):
            self._transport.sendto(frame, peer)

    async def _heartbeats(self) -> None:
        beat = mav.build(
            "HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=4,
            mavlink_version=3,
        )  # fmt: skip
        while True:
            self.send(beat)
            await asyncio.sleep(HEARTBEAT_S)

    async def connected(self, count: int, timeout: float) -> list[Vehicle]:
        """Until `count` vehicles connected or failed (at most `timeout` wall seconds)."""
        end = time.monotonic() + timeout

        def settled() -> int:
            vehicles = self.vehicles.values()
            return sum(v.done_at is not None or v.failed is not None for v in vehicles)

        while settled() < count and time.monotonic() < end:
            await asyncio.sleep(0.02)
        return sorted(self.vehicles.values(), key=lambda v: v.sysid)

    # Inbound ----------------------------------------------------------------------------

    def received(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.peer is None:
            self.peers.setdefault(addr)
        for msg in self.codec.parse(data).messages:
            self.frames_in += 1
            self._take(msg)

    def _take(self, msg: mav.Message) -> None:
        sysid, kind = msg.get_srcSystem(), msg.get_type()
        if msg.get_srcComponent() != 1:
            return
        v = self.vehicles.get(sysid)
        if v is None:
            if kind == "HEARTBEAT":
                v = self.vehicles[sysid] = Vehicle(sysid, time.monotonic())
                self.first_heard = self.first_heard or v.heard_at
                self._tasks.append(asyncio.create_task(self._connect(v)))
            return
        if mav.has(msg, "target_system") and mav.integer(msg, "target_system") not in (0, SYSID):
            self.misaddressed += 1
            return
        if mav.has(msg, "target_component") and mav.integer(msg, "target_component") not in (
            0,
            COMPID,
        ):
            self.misaddressed += 1
            return
        if kind == "COMMAND_ACK" and mav.integer(msg, "command") == REQUEST_MESSAGE:
            # It does not say which message: requests go one at a time (see _sequence).
            v.request_acks.append(mav.integer(msg, "result"))
        elif kind == "AUTOPILOT_VERSION":
            v.version = True
        elif kind == "PARAM_VALUE":
            v.param_count = mav.integer(msg, "param_count")
            v.params[mav.integer(msg, "param_index")] = mav.text(msg, "param_id")
        elif kind == "MISSION_COUNT":
            v.counts[mav.integer(msg, "mission_type")] = mav.integer(msg, "count")
        self._wake[sysid].set()

    # The sequence -----------------------------------------------------------------------

    async def _until(
        self, v: Vehicle, done: Callable[[], bool], request: mav.Message, step: str
    ) -> None:
        """Send `request` until `done()` holds, RETRY_S apart, TRIES times."""
        for _ in range(TRIES):
            self.send(request)
            end = time.monotonic() + RETRY_S
            while not done():
                left = end - time.monotonic()
                if left <= 0:
                    break
                wake = self._wake[v.sysid]
                wake.clear()
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(wake.wait(), left)
            if done():
                v.steps[step] = time.monotonic() - v.heard_at
                return
        raise ConnectError(f"sysid {v.sysid}: no answer to {step} after {TRIES} tries")

    async def _connect(self, v: Vehicle) -> None:
        try:
            await self._sequence(v)
        except ConnectError as exc:
            v.failed = str(exc)
        else:
            v.done_at = time.monotonic()

    def _command(self, v: Vehicle, command: int, *params: float) -> mav.Message:
        p = [*params, *[0.0] * (7 - len(params))]
        return mav.build(
            "COMMAND_LONG", target_system=v.sysid, target_component=1, command=command,
            confirmation=0, **{f"param{k + 1}": p[k] for k in range(7)},
        )  # fmt: skip

    async def _sequence(self, v: Vehicle) -> None:
        acks = v.request_acks
        for wanted in (AUTOPILOT_VERSION, AVAILABLE_MODES, COMPONENT_METADATA, PROTOCOL_VERSION):
            before = len(acks)

            def answered(before: int = before, wanted: int = wanted) -> bool:
                return v.version if wanted == AUTOPILOT_VERSION else len(acks) > before

            request = self._command(v, REQUEST_MESSAGE, float(wanted))
            await self._until(v, answered, request, f"REQUEST_MESSAGE {wanted}")
            if len(acks) > before:
                v.acks[wanted] = acks[before]
        await self._params(v)
        for kind in MISSION_TYPES:
            ask = mav.build(
                "MISSION_REQUEST_LIST", target_system=v.sysid, target_component=1,
                mission_type=kind,
            )  # fmt: skip

            def counted(k: int = kind) -> bool:
                return k in v.counts

            await self._until(v, counted, ask, f"MISSION_REQUEST_LIST {kind}")

    async def _params(self, v: Vehicle) -> None:
        """PARAM_REQUEST_LIST, then each missing index read until the set is whole."""
        listed = mav.build("PARAM_REQUEST_LIST", target_system=v.sysid, target_component=1)

        def whole() -> bool:
            return v.param_count is not None and len(v.params) >= v.param_count

        self.send(listed)
        for _ in range(TRIES):
            quiet_since, seen = time.monotonic(), len(v.params)
            while not whole() and time.monotonic() - quiet_since < PARAM_QUIET_S:
                await asyncio.sleep(0.02)
                if len(v.params) != seen:
                    quiet_since, seen = time.monotonic(), len(v.params)
            if whole():
                v.steps["parameters"] = time.monotonic() - v.heard_at
                return
            if v.param_count is None:
                self.send(listed)
                continue
            for index in sorted(set(range(v.param_count)) - v.params.keys()):
                v.param_rereads += 1
                self.send(
                    mav.build(
                        "PARAM_REQUEST_READ", target_system=v.sysid, target_component=1,
                        param_id=b"", param_index=index,
                    )
                )  # fmt: skip
        raise ConnectError(f"sysid {v.sysid}: parameters incomplete ({len(v.params)} of "
                           f"{v.param_count})")  # fmt: skip
