"""A process that serves the MAVLink links of a slice of a mission's fleet while another
process owns the world (sim-autopilot --world tcp:HOST:PORT --slice LO:HI).

It holds the slice's vehicles, as the fleet host does (their state machines, codecs and UDP
endpoints, a socket each or its own port per network, each network sending to --connect's port
+ network), and their faults: a silent or
impaired link is its own socket's business; a death or a boot is also the world's, so it goes
to the world's process as an edit with the tick's commands. It steps no physics: each tick
(sim_autopilot.worldlink) it answers the world's request with what its vehicles fly, then
takes the outcome (poses, catches, threats) and sends each vehicle's streams. Mission time is
the world's, given with each request.

Under lockstep (sim_autopilot.lockstep) its time is the world's too: its StepClock follows the
world's ticks (tick k is world time k * dt, so its vehicles' time_boot_ms is the world's), it
answers a request only once its own locked vehicles have their setpoints for the step (its
Gate, with its own counted timeout; with none locked, after the pause one process makes before
such a step, by its own --time-scale: the world's then sets no pace), and it tells the world
whether swarmd's ACTIVE heartbeat reached one of its vehicles; its vehicles' streams start
again with the step the world's RESULT says the mission started on, as the world's own do.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging

import numpy as np
import numpy.typing as npt

from sim_autopilot import control, worldlink
from sim_autopilot.fleet import FleetHost, contacts_of
from sim_autopilot.px4 import Mode
from sim_autopilot.transport import Addr
from swarmd.clock import StepClock
from swarmd.errors import LinkError
from swarmd.mission import Mission

log = logging.getLogger(__name__)


class SliceHost(FleetHost):
    """The vehicles of fleet indices `hosted`, their world at `world` (a WorldServer)."""

    def __init__(
        self,
        mission: Mission,
        connect: Addr,
        world: Addr,
        hosted: range,
        *,
        world_wait: float = 30.0,
        **options: object,
    ) -> None:
        super().__init__(mission, connect, hosted=hosted, **options)  # type: ignore[arg-type]
        if not hosted:
            raise ValueError(f"fleet slice {hosted.start}:{hosted.stop} is empty")
        self.world_addr = world
        self.world_wait = world_wait
        self._mission_t: float | None = None
        self._edits = np.zeros(len(hosted), dtype=np.int8)
        self._commands: list[control.Command] = []

    def mission_time(self, now: float) -> float | None:
        """The world's mission time at its last request."""
        del now
        return self._mission_t

    def receive(self, index: int, data: bytes, sender: Addr, now: float) -> None:
        """One datagram for the vehicle at `index` of the slice (the world starts the
        mission, told by the next tick's commands)."""
        sim = self.vehicles[index]
        sim.receive(data, sender, now)
        if self.lockstep:
            self.gate.heard()
            self._controller_active |= sim.controller_active

    def kill_body(self, index: int) -> None:
        self._edits[index - self.first] = worldlink.KILL

    def boot_body(self, index: int, home: npt.NDArray[np.float64]) -> None:
        del home  # the world's process has the same: the mission's initial poses
        self._edits[index - self.first] = worldlink.BOOT

    def commands(self, tick: int, mission_time: float | None) -> worldlink.Commands:
        """The slice's answer to the world's request for `tick`: faults applied first."""
        self._mission_t = mission_time
        self._edits[:] = worldlink.NO_EDIT
        if self.faults:
            self._apply_faults(self.clock.now())
        commands, airborne = self.local_commands()
        self._commands = commands
        u1 = np.where(airborne, [c.u1 for c in commands], 0.0)
        u2 = np.where(airborne, [c.u2 for c in commands], 0.0)
        offboard = any(v.state.mode is Mode.OFFBOARD for v in self.vehicles)
        return worldlink.Commands(tick, u1, u2, airborne, self._edits.copy(), offboard,
                                  active=self._controller_active)  # fmt: skip

    async def step_request(self, tick: int) -> bool:
        """Under lockstep, before answering the request for `tick`: wait (Gate) until the
        slice's locked vehicles have their setpoints at the world's time of the last tick,
        or with none locked pause as one process does before such a step (so that what it
        flies is read after the pause there too), then move the clock to `tick`'s, as the
        world's moves before it steps; whether a vehicle was waited for. LinkError for a tick
        that is not the next."""
        clock = self.clock
        assert isinstance(clock, StepClock)
        if tick != clock.steps + 1:
            raise LinkError(f"world link: a REQUEST for tick {tick} under lockstep, expected "
                            f"{clock.steps + 1}")  # fmt: skip
        up = [not e.silent for e in self.endpoints]
        locked = await self.gate.wait(self.vehicles, up, clock.now(), self.dt)
        if not locked:
            await asyncio.sleep(self.dt / self.time_scale)
        clock.advance()
        return locked

    def outcome(self, result: worldlink.Result) -> None:
        """The world's outcome of the tick the last commands were for."""
        n_pred = self.world.adversaries.pred_pose.shape[0]
        contacts = None
        if result.contacts is not None:
            try:
                contacts = contacts_of(result.contacts, n_pred, self.mission.fleet.altitude)
            except ValueError as error:
                raise LinkError(str(error)) from None
        now = self.clock.now()
        if self.lockstep and self.mission_start is None and result.mission_time is not None:
            # The world started the mission with this step (read at now - dt): mission time 0
            # there, as the world's own _start_mission has it, and every stream from it on.
            self._mission_t = 0.0
            self._start_mission("the world says swarmd flies its first mission tick", now - self.dt)
        if self.lockstep:
            self._mission_t = result.mission_time
        self.stats.ticks += 1
        self.stats.caught.extend(np.flatnonzero(result.caught >= 0).tolist())
        self.apply(now, result.pose, result.caught, contacts, self._commands)

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Join the world, open the slice's sockets, then serve the world's ticks and the
        vehicles' datagrams until cancelled or the world goes away (LinkError)."""
        lo, hi = self.hosted.start, self.hosted.stop
        reader, writer = await worldlink.connect(self.world_addr, self.world_wait)
        try:
            digest = worldlink.mission_digest(self.mission, self.rate_hz, self.ids_per_network)
            hello = worldlink.encode_hello(digest, lo, hi, self.lockstep)
            worldlink.write_frame(writer, hello)
            await writer.drain()
            worldlink.decode_welcome(await worldlink.read_frame(reader, worldlink.HELLO_MAX))
            async with contextlib.AsyncExitStack() as stack:
                self.endpoints = await self.open_endpoints(stack)
                self.populate(self.endpoints)
                log.info("fleet slice %d:%d served: %d vehicles, their world at tcp:%s:%d",
                         lo, hi, len(self.vehicles), *self.world_addr)  # fmt: skip
                if ready is not None:
                    ready.set()
                async with asyncio.TaskGroup() as group:
                    for index, endpoint in enumerate(self.endpoints):
                        group.create_task(self._receive(index, endpoint))
                    group.create_task(self._serve_world(reader, writer))
        finally:
            writer.close()

    async def _serve_world(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        n = len(self.vehicles)
        n_pred = self.world.adversaries.pred_pose.shape[0]
        while True:
            tick, mission_time = worldlink.decode_request(await worldlink.read_frame(reader))
            if self.lockstep:
                await self.step_request(tick)
            worldlink.write_frame(
                writer, worldlink.encode_commands(self.commands(tick, mission_time))
            )
            await writer.drain()
            payload = await worldlink.read_frame(reader)
            self.outcome(worldlink.decode_result(payload, tick, n, n_pred))
