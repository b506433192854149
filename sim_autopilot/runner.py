"""One simulated vehicle at the edge: a codec, a transport, the pure vehicle, and its pose
integrated with the core's unicycle (swarmd.core.plant). The multi-vehicle world loop, with
swarmd.core.world.advance, will drive `SimVehicle.receive` and `SimVehicle.step` the same way."""

from __future__ import annotations

import asyncio
from dataclasses import replace

import numpy as np

from sim_autopilot import params, telemetry, vehicle
from sim_autopilot.control import command
from sim_autopilot.frames import Pose
from sim_autopilot.lockstep import controller_active
from sim_autopilot.state import VehicleState
from sim_autopilot.traffic import Traffic
from sim_autopilot.transport import Addr, Transport, UdpEndpoint
from swarmd import mavlink as mav
from swarmd.core.plant import unicycle_step
from swarmd.mavlink import Codec


class SimVehicle:
    """The mutable shell around one pure VehicleState: bytes in, bytes out. What it hears and
    does not handle goes to `traffic`, shared by the fleet (its own one when not given)."""

    def __init__(
        self,
        state: VehicleState,
        pose: Pose,
        transport: Transport,
        signing_key: bytes | None = None,
        traffic: Traffic | None = None,
    ) -> None:
        self.state = state
        self.pose = pose
        self.transport = transport
        self.codec = Codec(state.sysid, key=signing_key)
        self.traffic = Traffic() if traffic is None else traffic
        self.controller_active = False  # an onboard controller said its mission flies

    def _send(self, outs: list[vehicle.Out], sender: Addr | None) -> None:
        for out in outs:
            data = self.codec.encode(out.msg)
            if out.to_sender and sender is not None:
                self.transport.send(data, sender)
            else:
                self.transport.broadcast(data)

    def receive(self, data: bytes, sender: Addr, now: float) -> None:
        """Handle one datagram from `sender`."""
        parsed = self.codec.parse(data)
        self.state = vehicle.count_parse_errors(self.state, parsed.errors, parsed.bad_signatures)
        if parsed.errors or parsed.bad_signatures:
            self.traffic.malformed(sender, parsed.errors, parsed.bad_signatures)
        signed = self.codec.signed  # then only a signed frame (not RADIO_STATUS, say) counts
        if any(mav.signed(m) or not signed for m in parsed.messages):
            self.transport.heard(sender)  # a frame it accepts from `sender`: a peer
        for msg in parsed.messages:
            if controller_active(msg) and (mav.signed(msg) or not signed):
                self.controller_active = True
            unknown = self.state.counters.unknown_messages
            self.state, outs = vehicle.handle(self.state, msg, now, self.pose)
            if self.state.counters.unknown_messages != unknown:
                self.traffic.unhandled_message(msg.get_type(), sender)
            self._send(outs, sender)

    def step(self, now: float, dt: float) -> None:
        """Advance the physics by dt, make time-driven transitions, send the streams due."""
        cmd = command(self.state, self.pose)
        p = self.pose
        xyh = unicycle_step(
            np.array([[p.x, p.y, p.heading]]), np.array([cmd.u1]), np.array([cmd.u2]), dt
        )[0]
        alt = max(0.0, p.alt + cmd.climb * dt)
        self.pose = Pose(float(xyh[0]), float(xyh[1]), float(xyh[2]), alt)
        self.publish(now)

    def publish(self, now: float, held: frozenset[int] = frozenset()) -> list[vehicle.Out]:
        """Time-driven transitions at the current pose, then the telemetry streams due; those
        of the streams in `held` are returned instead, for the caller to `send` later."""
        self.state, outs = vehicle.tick(self.state, now, self.pose)
        self._send(outs, None)
        self.state, ids = telemetry.due(self.state, now)
        later = []
        for msgid in ids:
            out = vehicle.Out(telemetry.build(msgid, self.state, self.pose, now), False)
            if msgid in held:
                later.append(out)
            else:
                self._send([out], None)
        return later

    def send(self, outs: list[vehicle.Out]) -> None:
        """Frames `publish` held back, to the stream's destinations."""
        self._send(outs, None)

    def broadcast(self, msg: mav.Message) -> None:
        """Send one message to every destination of the vehicle's streams."""
        self._send([vehicle.Out(msg, False)], None)

    def terminate(self, reason: str) -> None:
        """Inactivate the vehicle for good."""
        self.state, outs = vehicle.terminate(self.state, reason)
        self._send(outs, None)

    def set_param(self, name: str, value: float) -> None:
        """Set a parameter from the process (not over MAVLink), e.g. a mission's speed limit."""
        self.state = replace(self.state, params=params.with_value(self.state.params, name, value))


async def run(sim: SimVehicle, endpoint: UdpEndpoint, dt: float = 0.02) -> None:
    """Serve `sim` on `endpoint` until cancelled: datagrams as they come, physics every dt."""
    loop = asyncio.get_running_loop()

    async def receive() -> None:
        while True:
            data, sender = await endpoint.recv()
            sim.receive(data, sender, loop.time())

    async def physics() -> None:
        nxt = loop.time()
        while True:
            nxt += dt
            await asyncio.sleep(max(0.0, nxt - loop.time()))
            sim.step(loop.time(), dt)

    async with asyncio.TaskGroup() as group:
        group.create_task(receive())
        group.create_task(physics())
