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
        self.vehicles[index].receive(data, sender, now)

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
        return worldlink.Commands(tick, u1, u2, airborne, self._edits.copy(), offboard)

    def outcome(self, result: worldlink.Result) -> None:
        """The world's outcome of the tick the last commands were for."""
        n_pred = self.world.adversaries.pred_pose.shape[0]
        contacts = None
        if result.contacts is not None:
            try:
                contacts = contacts_of(result.contacts, n_pred, self.mission.fleet.altitude)
            except ValueError as error:
                raise LinkError(str(error)) from None
        self.stats.ticks += 1
        self.stats.caught.extend(np.flatnonzero(result.caught >= 0).tolist())
        self.apply(self.clock.now(), result.pose, result.caught, contacts, self._commands)

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Join the world, open the slice's sockets, then serve the world's ticks and the
        vehicles' datagrams until cancelled or the world goes away (LinkError)."""
        lo, hi = self.hosted.start, self.hosted.stop
        reader, writer = await worldlink.connect(self.world_addr, self.world_wait)
        try:
            digest = worldlink.mission_digest(self.mission, self.rate_hz, self.ids_per_network)
            worldlink.write_frame(writer, worldlink.encode_hello(digest, lo, hi))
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
            worldlink.write_frame(
                writer, worldlink.encode_commands(self.commands(tick, mission_time))
            )
            await writer.drain()
            payload = await worldlink.read_frame(reader)
            self.outcome(worldlink.decode_result(payload, tick, n, n_pred))
