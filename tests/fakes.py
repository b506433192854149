"""The fakes of the daemon's two seams, one each, shared through tests/conftest.py:

- `ScriptedFleet`: PX4-like vehicles behind swarmd's in-memory transport
  (swarmd.daemon.transport.MemoryTransport). Each answers COMMAND_LONG with COMMAND_ACK and
  does what it was told at once (arm, take off to the altitude, change mode, return and land),
  flies the velocity setpoints it gets while in OFFBOARD, and streams HEARTBEAT,
  GLOBAL_POSITION_INT, ATTITUDE and EXTENDED_SYS_STATE. Every message swarmd sends to a vehicle
  is kept in `log`, parsed, in order. Faults, per vehicle: `ignore` (a command id ignored, no
  ack, its next n times), `silent` (sends nothing, does nothing: a dead link or process),
  `terminated` (its heartbeat says flight termination). With `router`, every vehicle is
  behind that one address, as behind mavlink-router or a radio's bridge: what swarmd sends
  there goes to the vehicle of its target_system (every vehicle: no target, or 0), and a burst
  of telemetry goes packed, each message type's frames of the whole fleet together.
- `RecordingBridge`: the real MQTT bridge (swarmd.mqtt.bridge: upload and command parsing,
  verdicts) without a broker: what it would publish is kept in `published`.

`Harness` wires both to a real Daemon: no socket, no broker. The fleet also serves one of the
daemon's parts alone (`report` and `send` push its messages on demand, no loop running)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from collections import Counter
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

import numpy as np
import pymap3d  # type: ignore[import-untyped]

from swarmd import mavlink as mav
from swarmd.daemon import protocol
from swarmd.daemon.daemon import Daemon
from swarmd.daemon.settings import LiveResult, Settings
from swarmd.daemon.tick import prepare
from swarmd.daemon.transport import Addr, Datagram, MemoryTransport
from swarmd.datagrams import pack
from swarmd.mission import Mission
from swarmd.mission.convert import fleet_poses
from swarmd.mqtt.bridge import MqttBridge, OnCommand, OnUpload
from swarmd.mqtt.connection import Inbound
from swarmd.mqtt.payloads import Event, MissionStatus, Outbound, Summary
from swarmd.mqtt.settings import MqttSettings

IN_AIR = mav.const("MAV_LANDED_STATE_IN_AIR")
PERIOD = 0.02  # wall seconds between telemetry bursts
GCS_ADDR: Addr = ("127.0.0.9", 14550)  # the ground station the takeover tests fly from
GCS_SYSID = 254  # QGroundControl-like, not swarmd's 255


@dataclass
class Vehicle:
    """One scripted PX4 vehicle: its state, as its heartbeat and telemetry report it."""

    sysid: int
    addr: Addr
    x: float
    y: float
    heading: float
    alt: float = 0.0
    mode: int = protocol.POSCTL
    armed: bool = False
    landed: int = protocol.ON_GROUND
    forward: float = 0.0  # the newest setpoint: m/s ahead
    yaw_rate_cw: float = 0.0  # rad/s clockwise
    codec: mav.Codec = field(init=False)
    boot_ms: int = 1
    ignore: Counter[int] = field(default_factory=Counter)  # command id -> times to ignore it
    silent: bool = False  # nothing sent, nothing done: its link (or process) is dead
    terminated: bool = False  # its heartbeat says MAV_STATE_FLIGHT_TERMINATION

    def __post_init__(self) -> None:
        self.codec = mav.Codec(self.sysid, protocol.AUTOPILOT)


@dataclass(frozen=True)
class Received:
    """A message swarmd sent to a vehicle: whose, and what."""

    sysid: int
    msg: mav.Message

    @property
    def kind(self) -> str:
        return self.msg.get_type()

    def field(self, name: str) -> float:
        return mav.flt(self.msg, name)


class ScriptedFleet:
    """The mission's fleet, at its initial poses on the ground, behind `transport`."""

    def __init__(
        self, mission: Mission, transport: MemoryTransport, scale: float, router: Addr | None = None
    ) -> None:
        self.transport = transport
        self.scale = scale
        self.origin = mission.origin
        self.router = router
        pose = fleet_poses(mission)
        self.vehicles = [
            Vehicle(i + 1, router or ("10.0.0.1", 14600 + i), float(p[0]), float(p[1]), float(p[2]))
            for i, p in enumerate(pose)
        ]
        self._by_addr: dict[Addr, list[Vehicle]] = {}
        for v in self.vehicles:
            self._by_addr.setdefault(v.addr, []).append(v)
        self._parser = mav.Codec(0, 0)
        self.log: list[Received] = []
        self.to_gcs: list[Datagram] = []
        transport.peer = self.receive

    def vehicle(self, sysid: int) -> Vehicle:
        return self.vehicles[sysid - 1]

    def move(self, sysid: int, addr: Addr) -> None:
        """Vehicle `sysid` sends from, and is answered at, `addr` from now on."""
        v = self.vehicle(sysid)
        self._by_addr[v.addr].remove(v)
        v.addr = addr
        self._by_addr.setdefault(addr, []).append(v)

    # What swarmd sends --------------------------------------------------------------------

    def receive(self, d: Datagram) -> None:
        there = self._by_addr.get(d.addr)
        if not there:
            self.to_gcs.append(d)
            return
        for msg in self._parser.parse(d.data).messages:
            if len(there) == 1:
                to = there  # its own address: every frame is its
            else:  # a router's: by target_system, every vehicle for none
                target = int(getattr(msg, "target_system", 0))
                to = [v for v in there if target in (0, v.sysid)]
            for v in to:
                self._obey(v, msg)

    def _obey(self, v: Vehicle, msg: mav.Message) -> None:
        self.log.append(Received(v.sysid, msg))
        if v.silent:
            return
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            v.forward, v.yaw_rate_cw = mav.flt(msg, "vx"), mav.flt(msg, "yaw_rate")
        elif kind == "SET_MODE":
            v.mode = mav.integer(msg, "custom_mode")
        elif kind == "COMMAND_LONG":
            self._command(v, msg)

    def _command(self, v: Vehicle, msg: mav.Message) -> None:
        command = mav.integer(msg, "command")
        p = [mav.flt(msg, f"param{k}") for k in range(1, 8)]
        if v.ignore[command] > 0:
            v.ignore[command] -= 1
            return
        if command == protocol.CMD_ARM:
            v.armed = p[0] == 1.0
        elif command == protocol.CMD_TAKEOFF:
            v.alt, v.landed, v.mode = p[6] - self.origin.alt, IN_AIR, protocol.HOLD
        elif command == protocol.CMD_SET_MODE:
            v.mode = protocol.px4_mode(int(p[1]), int(p[2]))
        elif command in (protocol.CMD_LAND, mav.const("MAV_CMD_NAV_RETURN_TO_LAUNCH")):
            v.alt, v.landed, v.mode = 0.0, protocol.ON_GROUND, protocol.LAND
        ack = mav.build(
            "COMMAND_ACK", command=command, result=protocol.RESULT_ACCEPTED, progress=0,
            result_param2=0, target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
        )  # fmt: skip
        self._send(v, ack)

    # What the vehicles send ---------------------------------------------------------------

    def _send(self, v: Vehicle, msg: mav.Message) -> None:
        if v.silent:
            return
        self.transport.inject(0, v.addr, v.codec.encode(msg))

    def send(self, sysid: int, msg: mav.Message) -> None:
        """`msg` from vehicle `sysid` to swarmd, now."""
        self._send(self.vehicle(sysid), msg)

    def report(self) -> None:
        """One burst of every vehicle's heartbeat and telemetry, now."""
        self._burst(self.vehicles)

    def _burst(self, vehicles: list[Vehicle]) -> None:
        """Each vehicle's heartbeat and telemetry: one datagram a frame from its own address;
        behind a router, packed, the fleet's frames of each message type together."""
        if self.router is None:
            for v in vehicles:
                for msg in self._telemetry(v):
                    self._send(v, msg)
            return
        by_vehicle = [
            [v.codec.encode(m) for m in self._telemetry(v)] for v in vehicles if not v.silent
        ]
        for frames in zip(*by_vehicle, strict=True):  # one message type, every vehicle
            for data, _ in pack(frames):
                self.transport.inject(0, self.router, data)

    async def run(self) -> None:
        """Fly and report, every PERIOD wall seconds, until cancelled."""
        while True:
            dt = PERIOD * self.scale
            for v in self.vehicles:
                if v.mode == protocol.OFFBOARD:
                    v.heading -= v.yaw_rate_cw * dt
                    v.x += v.forward * math.cos(v.heading) * dt
                    v.y += v.forward * math.sin(v.heading) * dt
                v.boot_ms += int(PERIOD * self.scale * 1000)
            self._burst(self.vehicles)
            await asyncio.sleep(PERIOD)

    def _telemetry(self, v: Vehicle) -> list[mav.Message]:
        o = self.origin
        lat, lon, amsl = pymap3d.ned2geodetic(v.y, v.x, -v.alt, o.lat, o.lon, o.alt)
        base = protocol.CUSTOM_MODE_FLAG | (protocol.ARMED_FLAG if v.armed else 0)
        yaw = math.remainder(math.pi / 2 - v.heading, 2 * math.pi)
        return [
            mav.build(
                "HEARTBEAT", type=mav.const("MAV_TYPE_QUADROTOR"),
                autopilot=mav.const("MAV_AUTOPILOT_PX4"), base_mode=base, custom_mode=v.mode,
                system_status=protocol.FLIGHT_TERMINATION if v.terminated
                else mav.const("MAV_STATE_ACTIVE"), mavlink_version=3,
            ),
            mav.build(
                "GLOBAL_POSITION_INT", time_boot_ms=v.boot_ms, lat=round(float(lat) * 1e7),
                lon=round(float(lon) * 1e7), alt=round(float(amsl) * 1e3),
                relative_alt=round(v.alt * 1e3), vx=0, vy=0, vz=0, hdg=0,
            ),
            mav.build(
                "ATTITUDE", time_boot_ms=v.boot_ms, roll=0.0, pitch=0.0, yaw=yaw, rollspeed=0.0,
                pitchspeed=0.0, yawspeed=0.0,
            ),
            mav.build("EXTENDED_SYS_STATE", vtol_state=0, landed_state=v.landed),
        ]  # fmt: skip

    # A ground station through swarmd --------------------------------------------------------

    def from_gcs(self, msg: mav.Message) -> None:
        """`msg` from the ground station at GCS_ADDR to swarmd's port."""
        codec = mav.Codec(GCS_SYSID, 190)
        self.transport.inject(0, GCS_ADDR, codec.encode(msg))

    # Reading the log ----------------------------------------------------------------------

    def commands(self, since: int = 0, sysid: int | None = None) -> list[Received]:
        return [
            r for r in self.log[since:]
            if r.kind == "COMMAND_LONG" and (sysid is None or r.sysid == sysid)
        ]  # fmt: skip

    def setpoints(self, since: int = 0, sysid: int | None = None) -> list[Received]:
        return [
            r for r in self.log[since:]
            if r.kind == "SET_POSITION_TARGET_LOCAL_NED" and (sysid is None or r.sysid == sysid)
        ]  # fmt: skip


def mode_commands(received: list[Received]) -> list[tuple[int, int]]:
    """(sysid, PX4 custom_mode) of each DO_SET_MODE among `received`."""
    return [
        (r.sysid, protocol.px4_mode(int(r.field("param2")), int(r.field("param3"))))
        for r in received
        if mav.integer(r.msg, "command") == protocol.CMD_SET_MODE
    ]


class RecordingBridge(MqttBridge):
    """The MQTT bridge with no broker: everything published is kept, in order; `upload` and
    `command` hand it messages as the broker would."""

    def __init__(self, on_upload: OnUpload, on_command: OnCommand) -> None:
        super().__init__(MqttSettings.of("mqtt://127.0.0.1:1", swarm_id="test"),
                         on_upload, on_command)  # fmt: skip
        self.published: list[Outbound] = []

    def publish(self, payload: Outbound) -> None:
        self.published.append(payload)

    async def __aenter__(self) -> RecordingBridge:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        del exc_type, exc, tb

    def upload(self, upload_id: str, data: dict[str, Any]) -> None:
        body = json.dumps({"id": upload_id, "mission": data}).encode()
        self.handle(Inbound(self.topic("mission"), body, False))

    def command(self, name: str) -> None:
        self.handle(Inbound(self.topic("command"), json.dumps({"command": name}).encode(), False))

    def verdicts(self, upload_id: str) -> list[str]:
        return [
            p.state for p in self.published if isinstance(p, MissionStatus) and p.id == upload_id
        ]

    def status(self, upload_id: str) -> list[MissionStatus]:
        return [p for p in self.published if isinstance(p, MissionStatus) and p.id == upload_id]

    def phases(self) -> list[tuple[str | None, str]]:
        """(mission id, state) of every summary, repeats collapsed."""
        out: list[tuple[str | None, str]] = []
        for p in self.published:
            if isinstance(p, Summary) and (not out or out[-1] != (p.mission_id, p.mission_state)):
                out.append((p.mission_id, p.mission_state))
        return out

    def events(self, kind: str) -> list[Event]:
        return [p for p in self.published if isinstance(p, Event) and p.kind == kind]


class Harness:
    """A Daemon flying a ScriptedFleet through the in-memory transport, its MQTT a
    RecordingBridge."""

    def __init__(
        self, mission: Mission, scale: float = 10.0, router: Addr | None = None, **settings: Any
    ) -> None:
        # The compiled laws loaded (compiled, on a cold cache) before any clock runs: at 10x,
        # a minute of compiling inside the run would be ten minutes of mission time.
        prepare()
        self.transport = MemoryTransport()
        self.fleet = ScriptedFleet(mission, self.transport, scale, router)
        self.done: list[tuple[str, LiveResult]] = []
        self.bridge: RecordingBridge | None = None

        def bridge(on_upload: OnUpload, on_command: OnCommand) -> MqttBridge:
            self.bridge = RecordingBridge(on_upload, on_command)
            return self.bridge

        def done(result: LiveResult, flown: Mission, mission_id: str) -> None:
            del flown
            self.done.append((mission_id, result))

        self.daemon = Daemon(
            Settings(mission, time_scale=scale, **settings),
            on_mission_done=done,
            transport=self.transport,
            mqtt=bridge,
        )

    @property
    def mqtt(self) -> RecordingBridge:
        assert self.bridge is not None, "the daemon builds its bridge when it runs"
        return self.bridge

    async def until(self, check: Callable[[], bool], what: str, timeout: float = 20.0) -> None:
        """Wait (wall seconds) for `check()`."""
        end = asyncio.get_running_loop().time() + timeout
        while not check():
            assert asyncio.get_running_loop().time() < end, f"never: {what}"
            await asyncio.sleep(0.01)

    async def sleep(self, mission_s: float) -> None:
        await self.daemon.clock.sleep(mission_s)

    def fly(self, script: Callable[[Harness], Awaitable[None]]) -> Harness:
        """Run the daemon until its first mission flies, then `script`, then shut it down."""

        async def main() -> None:
            fleet = asyncio.create_task(self.fleet.run())
            running = asyncio.create_task(self.daemon.run())
            try:
                await self.until(
                    lambda: self.daemon.sortie.mission_t0 is not None or running.done(),
                    "the first mission flies",
                )
                await script(self)
            finally:
                self.daemon.shutdown("test over")
                await asyncio.wait_for(running, 30)
                fleet.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await fleet

        asyncio.run(main())
        return self


def speeds(received: list[Received]) -> np.ndarray:
    """|forward speed| and |yaw rate| of each setpoint among `received`."""
    return np.array([[abs(r.field("vx")), abs(r.field("yaw_rate"))] for r in received])
