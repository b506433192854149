"""The fault injector of a fleet host: the pure schedule (sim_autopilot.faults) applied, each
physics tick, to the host's sockets, vehicles and world. A host serving a slice of the fleet
(sim_autopilot.worldlink) acts on its slice's, the world's part through `kill_body` and
`boot_body`, which the host of a slice sends to the world's process as edits.

Link impairments set each socket's chains (its generators seeded from the mission seed and the
fleet index). A process death closes the vehicle's socket and takes its body out of the world
(inactive: nothing moves it, no predator hunts it, no one collides with it); when the window
ends the vehicle boots as PX4 SITL does when its process is restarted: a new vehicle, disarmed
on the ground at its home (where the mission put it), parameters at their defaults, its socket
bound to the same port again. A vehicle caught by a predator before it died stays lost.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Sequence
from dataclasses import replace
from typing import Any, Protocol

from sim_autopilot import faults
from sim_autopilot.runner import SimVehicle
from sim_autopilot.transport import UdpEndpoint
from swarmd.clock import Timekeeper
from swarmd.core.world import World
from swarmd.mission import Mission


class Host(Protocol):
    """What the injector acts on: a fleet host (sim_autopilot.fleet.FleetHost)."""

    mission: Mission
    clock: Timekeeper
    world: World
    first: int  # the fleet index of vehicles[0] and endpoints[0]: a process serves a slice
    faults: tuple[faults.Scheduled, ...]
    endpoints: list[UdpEndpoint]
    vehicles: list[SimVehicle]

    @property
    def slots(self) -> Sequence[Any]: ...  # sim_autopilot.fleet.Slot, given back to _vehicle
    def mission_time(self, now: float) -> float | None: ...
    def _vehicle(self, slot: Any, endpoint: UdpEndpoint, now: float) -> SimVehicle: ...
    def _name(self, index: int) -> str: ...
    def kill_body(self, index: int) -> None: ...
    def boot_body(self, index: int, home: Any) -> None: ...


log = logging.getLogger(__name__)

DIED = "process died"  # the termination reason a dead vehicle carries until it boots


class FaultInjector:
    """Applies `host.faults` to `host` at each call of `apply(now)`."""

    def __init__(self, host: Host) -> None:
        self.host = host
        self.home = host.world.fleet_pose.copy()  # where a restarted vehicle boots
        self.dead: frozenset[int] = frozenset()
        self.lost: set[int] = set()  # caught before they died: never boot again
        self.deaths = 0
        self.boots = 0
        self._acting: tuple[bool, ...] | None = None
        self._seeded = 0  # endpoints given their generators so far
        self._opening: set[asyncio.Task[None]] = set()

    def apply(self, now: float) -> None:
        """Impair, kill and boot as the schedule says at clock time `now`."""
        host = self.host
        t = host.mission_time(now)
        self._seed()
        acting = tuple(faults.acting(f, t) for f in host.faults)
        if acting != self._acting:
            self._acting = acting
            for i, endpoint in enumerate(host.endpoints, host.first):
                endpoint.chain_in = faults.channels(host.faults, i, "to_vehicle", t)
                endpoint.chain_out = faults.channels(host.faults, i, "from_vehicle", t)
        mine = range(host.first, host.first + len(host.vehicles))
        dead = frozenset(i for i in faults.dead(host.faults, t) if i in mine)
        for index in sorted(dead - self.dead):
            self._kill(index)
        for index in sorted(self.dead - dead):
            self._boot(index, now)
        self.dead = dead

    def _seed(self) -> None:
        host = self.host
        if self._seeded == len(host.endpoints):
            return
        self._acting = None  # new sockets: their chains are set below
        for i in range(self._seeded, len(host.endpoints)):
            endpoint = host.endpoints[i]
            index = host.first + i  # the fleet index: the same fates whatever the split
            endpoint.rng_in = faults.link_rng(host.mission.seed, index, "to_vehicle")
            endpoint.rng_out = faults.link_rng(host.mission.seed, index, "from_vehicle")
            endpoint.time_scale = host.clock.scale
        self._seeded = len(host.endpoints)

    def _kill(self, index: int) -> None:
        host = self.host
        here = index - host.first
        sim = host.vehicles[here]
        host.endpoints[here].close()
        if sim.state.terminated is not None:
            self.lost.add(index)
        sim.state = replace(sim.state, terminated=DIED, setpoint=None)
        host.kill_body(index)
        self.deaths += 1
        log.info("%s: process died (mission fault)", host._name(index))

    def _boot(self, index: int, now: float) -> None:
        host = self.host
        if index in self.lost:
            return
        host.boot_body(index, self.home[index])
        here = index - host.first  # its place in this process's vehicles and sockets
        endpoint = host.endpoints[here]
        fresh = host._vehicle(host.slots[here], endpoint, now)
        sim = host.vehicles[here]  # the same shell (its receive task holds it), booted afresh
        sim.state, sim.pose, sim.codec = fresh.state, fresh.pose, fresh.codec
        task = asyncio.get_running_loop().create_task(endpoint.reopen())
        self._opening.add(task)
        task.add_done_callback(self._opening.discard)
        self.boots += 1
        log.info("%s: process restarted, on the ground at home (mission fault over)",
                 host._name(index))  # fmt: skip
