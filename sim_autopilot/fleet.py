"""The simulated world of a mission: every fleet UAV a MAVLink vehicle with its own UDP socket (or
its lane of its network's shared port, sim_autopilot.netport) and system id, the predators and
the target flown by the model core, in one asyncio process; or the world and the first slice of
the fleet here, the rest served by link processes (sim_autopilot.slicehost) that exchange each
physics tick with this one (sim_autopilot.worldlink).

Physics is the core's `world.advance`, the single definition of the world: the fleet's (u1, u2)
come from each vehicle's flight mode (its offboard setpoints in OFFBOARD), the predators and the
target run Algorithms 3 and 4 with the same tracking controller, and a UAV that comes within
r_down of a predator is terminated for good. Altitude is a separate climb per vehicle (the model
is planar); a vehicle on the ground neither moves nor feels the disturbance.

Fleet index i flies on MAVLink network i // ids_per_network with system id
i % ids_per_network + 1: a system id is one byte, so more than 254 vehicles need several
networks, each with its own id space. Network k sends to the --connect port + k.

All time comes from one Clock (swarmd.clock), which may run faster than the wall clock:
physics, telemetry, timeouts and time_boot_ms are simulated seconds. The mission starts when
the first vehicle of the fleet enters OFFBOARD (one of another process's: at the next tick):
the mission's faults (sim_autopilot.faults) are timed from then, and so is the world's clock.
Under lockstep (sim_autopilot.lockstep) the physics steps once per mission dt, each step once
the setpoints for it have come (in every process: a link process answers the step's request
once its own vehicles have theirs), and the mission starts instead with swarmd's first mission
tick, whichever process's vehicle heard it: the world draws nothing before it, and the streams
and threat reports start again from it (a link process's with the step's RESULT), so that a
flight is the same every time however its bring-up went.
Before it the predators and the target are held at their initial poses (advanced with no
speed and no disturbance, their state kept, and no catch counted), so that from mission time 0
they fly as the offline simulator flies them; the fleet's vehicles move as their flight modes
say (arming, taking off) from the start. The mission's faults, and the command line's from the
start, are applied to the vehicles' sockets,
the vehicles and the world at every physics tick (sim_autopilot.injection).

The world's compiled step is compiled (or loaded from the disk cache) before any vehicle's
socket opens: no vehicle answers a heartbeat or accepts ARM before its physics can run.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import math
import socket
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from sim_autopilot import control, faults, perception, state, telemetry, worldlink
from sim_autopilot.frames import Origin, Pose, with_geodetic
from sim_autopilot.injection import FaultInjector
from sim_autopilot.lockstep import Gate
from sim_autopilot.netport import Ports, VehiclePorts
from sim_autopilot.px4 import Mode
from sim_autopilot.runner import SimVehicle
from sim_autopilot.traffic import Traffic
from sim_autopilot.transport import Addr, Transport, UdpEndpoint, local_address
from sim_autopilot.worldlink import WorldServer
from swarmd import cache
from swarmd.cli.types import IDS_PER_NETWORK
from swarmd.clock import SAME_INSTANT, Clock, StepClock, Timekeeper
from swarmd.core.params import WorldParams
from swarmd.core.plant import disc_disturbance
from swarmd.core.world import World, advance
from swarmd.daemon.demo import FLEET_READY
from swarmd.mission import Mission, fleet_poses, predator_poses, target_pose, world_params

log = logging.getLogger(__name__)

Catches = npt.NDArray[np.int32]  # per fleet vehicle: the predator that caught it, or -1
Rows = npt.NDArray[np.float64]  # threats as rows (icao, x, y, vx, vy): sim_autopilot.worldlink

# A vehicle reports the predators it senses once per mission dt, the rate at which the paper's
# fleet senses them (with 0.5 s between reports, live evasions started late enough to differ
# from the model's), and the target, known to all anyway, every TARGET_PERIOD; under lockstep
# every step, since swarmd then counts a report as a measurement only at its own step
# (swarmd.daemon.contacts), as the model's fleet measures the target at every tick.
TARGET_PERIOD = 0.5  # s
LAST_STREAMS = frozenset({telemetry.ATTITUDE})  # sent after the threat reports of a tick
MAX_CATCH_UP = 5  # physics ticks run back to back after a stall before skipping ahead


@dataclass(frozen=True, slots=True)
class Slot:
    """Where fleet UAV `index` lives on MAVLink."""

    index: int
    network: int
    sysid: int


def slots(count: int, ids_per_network: int = IDS_PER_NETWORK) -> list[Slot]:
    """Fleet index -> (network, system id), networks filled in order."""
    if not 1 <= ids_per_network <= IDS_PER_NETWORK:
        raise ValueError(
            f"ids_per_network must be an int in [1, {IDS_PER_NETWORK}], got {ids_per_network}"
        )
    return [Slot(i, i // ids_per_network, i % ids_per_network + 1) for i in range(count)]


def held(params: WorldParams) -> WorldParams:
    """The world's parameters with the predators and the target held still: no speed (the
    tracking controller's u1 is saturated at each predator's v_max), the target immobile."""
    predators = replace(params.predators, v_max=np.zeros_like(params.predators.v_max))
    return replace(params, predators=predators, target=replace(params.target, mobile=False))


def network_address(connect: Addr, network: int) -> Addr:
    """Where the vehicles of `network` send: the --connect port + network."""
    return connect[0], connect[1] + network


@dataclass(slots=True)
class Stats:
    """What the host reports about itself."""

    ticks: int = 0
    late_ticks: int = 0
    skipped_ticks: int = 0
    caught: list[int] = field(default_factory=list)


class FleetHost:
    """A mission's world, its vehicles and their sockets. `await host.run()` serves it."""

    def __init__(
        self,
        mission: Mission,
        connect: Addr,
        *,
        gcs: Addr | None = None,
        ids_per_network: int = IDS_PER_NETWORK,
        rate_hz: float = 50.0,
        signing_key: bytes | None = None,
        time_scale: float = 1.0,
        link_faults: tuple[faults.Scheduled, ...] = (),
        hosted: range | None = None,
        world_serve: Addr | socket.socket | None = None,
        lockstep: bool = False,
        ports: Ports | None = None,
    ) -> None:
        self.mission = mission
        # The vehicles' sockets: one each (as PX4 SITL), or one per network (netport).
        self.ports: Ports = VehiclePorts() if ports is None else ports
        # The only source of time, simulated seconds: under lockstep, the physics steps taken.
        self.lockstep = lockstep
        self._target_period = mission.dt if lockstep else TARGET_PERIOD
        self.clock: Timekeeper = StepClock(mission.dt) if lockstep else Clock(time_scale)
        self.time_scale = time_scale  # the pace of the steps nobody waits for, under lockstep
        self.gate = Gate()
        self._controller_active = False  # lockstep: swarmd's first mission tick has come
        self.signing_key = signing_key  # MAVLink 2 signing on every vehicle's link if set
        self.params = world_params(mission)
        self._held_params = held(self.params)  # the world before the mission starts
        self.world = World.initial(
            fleet_poses(mission), predator_poses(mission), target_pose(mission)
        )
        self.rng = np.random.default_rng(mission.seed)
        self.connect = connect
        self.gcs = gcs
        self.rate_hz = rate_hz
        self.ids_per_network = ids_per_network
        every = slots(mission.fleet.count, ids_per_network)
        # The fleet indices whose vehicles (links) this process serves: all, or a slice.
        self.hosted = range(len(every)) if hosted is None else hosted
        if not 0 <= self.hosted.start <= self.hosted.stop <= len(every):
            raise ValueError(f"fleet slice {self.hosted.start}:{self.hosted.stop} is not "
                             f"within the fleet's 0:{len(every)}")  # fmt: skip
        self.every = every  # each fleet index's network and system id
        self.first = self.hosted.start  # fleet index of vehicles[0]
        self.slots = every[self.hosted.start : self.hosted.stop]
        # The world's end of the links to processes that serve the rest of the fleet.
        self.world_serve = world_serve
        self.server: WorldServer | None = None
        self.origin = Origin(mission.origin.lat, mission.origin.lon, mission.origin.alt)
        # The physics step is at least as fine as the mission's dt; under lockstep it is the
        # mission's dt, one step per guidance tick, as the offline simulator flies it.
        self.dt = mission.dt / max(1, math.ceil(mission.dt * rate_hz - 1e-9))
        if lockstep:
            self.dt = mission.dt
        self.vehicles: list[SimVehicle] = []
        self.endpoints: list[UdpEndpoint] = []
        self.stats = Stats()
        self.traffic = Traffic()  # what the vehicles hear and do not handle, fleet-wide
        self.faults = faults.schedule(mission) + link_faults  # the command line's: from BOOT
        self.mission_start: float | None = None  # clock time of the first OFFBOARD entry
        self.silent: frozenset[int] = frozenset()  # fleet indices whose link is down now
        self._next_perception = 0.0
        self._next_target = 0.0
        self._pred_prev = self.world.adversaries.pred_pose[:, :2].copy()
        self._target_prev = self.world.adversaries.target_pose[:2].copy()
        self.injector = FaultInjector(self)

    def _vehicle(self, slot: Slot, endpoint: Transport, now: float) -> SimVehicle:
        x, y, heading = (float(v) for v in self.world.fleet_pose[slot.index])
        pose = Pose(x, y, heading, 0.0)
        fleet = self.params.fleet
        initial = state.initial(
            slot.sysid,
            self.origin,
            pose,
            now,
            MPC_XY_VEL_MAX=fleet.speed_max,
            MC_YAWRATE_MAX=math.degrees(fleet.yaw_rate_max),
            MIS_TAKEOFF_ALT=self.mission.fleet.altitude,
        )
        return SimVehicle(initial, pose, endpoint, self.signing_key, self.traffic)

    def warm_up(self) -> None:
        """Compile (or load from the disk cache) the world's step for this mission's shapes,
        on a copy: the host's world and random draws are untouched."""
        if cache.cold():
            log.info("%s", cache.COMPILING)
        n = self.mission.fleet.count
        n_all = n + self.world.adversaries.pred_pose.shape[0] + 1
        zeros = np.zeros(n)
        for params in (self._held_params, self.params):
            advance(self.world, zeros, zeros, params, self.dt, np.zeros((n_all, 2)))

    def populate(self, transports: Sequence[Transport]) -> None:
        """The fleet's vehicles, fleet index i on `transports[i]`, booted now."""
        now = self.clock.now()
        self.vehicles = [
            self._vehicle(s, t, now) for s, t in zip(self.slots, transports, strict=True)
        ]

    def remote(self) -> range:
        """The fleet indices served by other processes (after this one's, to the end)."""
        return range(self.hosted.stop, self.mission.fleet.count)

    async def run(self, ready: asyncio.Event | None = None) -> None:
        """Compile the world's step, then open every vehicle's socket (and wait for the link
        processes of the rest of the fleet, if any) and serve until cancelled."""
        self.warm_up()  # before any socket: nothing answers until the physics can run
        async with contextlib.AsyncExitStack() as stack:
            if self.remote() and self.world_serve is None:
                raise ValueError("a slice of the fleet needs world_serve for the rest")
            if self.world_serve is not None:
                digest = worldlink.mission_digest(self.mission, self.rate_hz, self.ids_per_network)
                server = WorldServer(self.world_serve, digest, self.remote(),
                                     lockstep=self.lockstep)  # fmt: skip
                self.server = await stack.enter_async_context(server)
                host, port = server.address
                log.info("the world served at tcp:%s:%d for fleet slice %d:%d", host, port,
                         self.remote().start, self.remote().stop)  # fmt: skip
            endpoints = await self.open_endpoints(stack)
            self.endpoints = endpoints
            self.populate(endpoints)
            if self.server is not None:
                await self.server.covered.wait()
            log.info("%s: %d vehicles", FLEET_READY, self.mission.fleet.count)
            if ready is not None:
                ready.set()
            async with asyncio.TaskGroup() as group:
                for index, endpoint in enumerate(endpoints):
                    group.create_task(self._receive(index, endpoint))
                group.create_task(self._physics())

    async def open_endpoints(self, stack: contextlib.AsyncExitStack) -> list[UdpEndpoint]:
        """This process's vehicles' endpoints (by `ports`: a socket each or a port per
        network), each network's sending to its swarmd port and the ground station."""
        bind = local_address(self.connect)  # not the remote's own: swarmd may be elsewhere
        return await self.ports.open(
            stack,
            bind,
            self.slots,
            functools.partial(network_address, self.connect),
            () if self.gcs is None else (self.gcs,),
        )

    async def _receive(self, index: int, endpoint: UdpEndpoint) -> None:
        while True:
            data, sender = await endpoint.recv()
            self.receive(index, data, sender, self.clock.now())

    def receive(self, index: int, data: bytes, sender: Addr, now: float) -> None:
        """One datagram for the vehicle at `index` of this process's; the mission starts if
        it entered OFFBOARD."""
        sim = self.vehicles[index]
        sim.receive(data, sender, now)
        if self.lockstep:
            self.gate.heard()
            self._controller_active |= sim.controller_active
        elif self.mission_start is None and sim.state.mode is Mode.OFFBOARD:
            self._start_mission(f"{self._name(self.first + index)} entered OFFBOARD", now)

    async def _lockstep(self) -> None:
        """Under lockstep: each step once the locked vehicles' setpoints for it have come
        (sim_autopilot.lockstep), at the wall clock's pace while none is locked. With link
        processes, the step's REQUEST goes at once and each answers once its own locked
        vehicles are ready: the world steps when every process's are. A link process with
        none locked paces the step before it answers (its commands are then read after the
        pause, as one process reads them), so the world does not pause after the answers."""
        clock = self.clock
        assert isinstance(clock, StepClock)
        while True:
            now = clock.now()
            up = [not e.silent for e in self.endpoints]
            if self.server is None:
                if not await self.gate.wait(self.vehicles, up, now, self.dt):
                    await asyncio.sleep(self.dt / self.time_scale)
                self.step(clock.advance())
                continue
            tick = clock.steps + 1  # one physics tick per step: the same count
            nxt = tick * clock.dt  # the step's time, as clock.advance() will make it
            _, remote = await asyncio.gather(
                self.gate.wait(self.vehicles, up, now, self.dt),
                self.server.exchange(tick, self.mission_time(nxt)),
            )
            now = clock.advance()
            publish = functools.partial(self._publish_remote, tick, now)
            self.step(now, [(range(p.lo, p.hi), c) for p, c in remote], publish)

    async def _physics(self) -> None:
        if self.lockstep:
            await self._lockstep()
            return
        clock = self.clock
        due = clock.now()
        while True:
            due += self.dt
            await clock.sleep_until(due)
            behind = int((clock.now() - due) / self.dt)
            if behind > 0:
                self.stats.late_ticks += 1
            if behind > MAX_CATCH_UP:  # a stall: resynchronise rather than fly a burst
                self.stats.skipped_ticks += behind
                due += behind * self.dt
            if self.server is None:
                self.step(clock.now())
                continue
            now = clock.now()
            tick = self.stats.ticks + 1
            remote = await self.server.exchange(tick, self.mission_time(now))
            publish = functools.partial(self._publish_remote, tick, now)
            self.step(now, [(range(p.lo, p.hi), c) for p, c in remote], publish)

    def _publish_remote(self, tick: int, now: float, caught: Catches, rows: Rows | None) -> None:
        """The world's outcome of `tick`, stepped at `now`, to the link processes."""
        if self.server is not None:
            pose = self.world.fleet_pose
            self.server.publish(tick, pose, caught, rows, self.mission_time(now))

    def mission_time(self, now: float) -> float | None:
        """Mission seconds at clock time `now`: since the first vehicle entered OFFBOARD."""
        return None if self.mission_start is None else now - self.mission_start

    def _start_mission(self, who: str, now: float) -> None:
        self.mission_start = now
        # What the vehicles sense is reported from mission time 0 on, whenever the bring-up
        # ended: the target's every TARGET_PERIOD on the same ticks in every flight.
        self._next_perception = self._next_target = now
        if self.lockstep:  # and every stream from it on: a termination is heard on the same tick
            for sim in self.vehicles:
                sim.state = replace(sim.state, next_due=MappingProxyType({}))
        log.info("%s: the mission starts", who)
        self._apply_faults(now)

    def _name(self, index: int) -> str:
        """'vehicle 3 (sysid 4)' for fleet index 3, with its network when not the first."""
        slot = self.every[index]
        net = f", network {slot.network}" if slot.network else ""
        return f"vehicle {index} (sysid {slot.sysid}{net})"

    def _apply_faults(self, now: float) -> None:
        """Silence the links the schedule says are silent at `now`, restore the others; then
        the other faults (impairments, deaths) by the injector."""
        self.injector.apply(now)
        mine = range(self.first, self.first + len(self.endpoints))
        silent = frozenset(
            i for i in faults.silent(self.faults, self.mission_time(now)) if i in mine
        )
        if silent == self.silent:
            return
        for index in sorted(silent - self.silent):
            self.endpoints[index - self.first].silent = True
            log.info("%s: link silent (mission fault)", self._name(index))
        for index in sorted(self.silent - silent):
            self.endpoints[index - self.first].silent = False
            log.info("%s: link back (mission fault over)", self._name(index))
        self.silent = silent

    def kill_body(self, index: int) -> None:
        """Fleet vehicle `index`'s body out of the world (its process died)."""
        active = self.world.fleet_active.copy()
        active[index] = False
        self.world = self.world._replace(fleet_active=active)

    def boot_body(self, index: int, home: npt.NDArray[np.float64]) -> None:
        """Fleet vehicle `index`'s body back in the world at `home` (its process restarted)."""
        pose, active = self.world.fleet_pose.copy(), self.world.fleet_active.copy()
        pose[index], active[index] = home, True
        self.world = self.world._replace(fleet_pose=pose, fleet_active=active)

    def local_commands(self) -> tuple[list[control.Command], npt.NDArray[np.bool_]]:
        """What this process's vehicles fly this tick, and which of them are airborne."""
        commands = [control.command(v.state, v.pose) for v in self.vehicles]
        airborne = np.array(
            [
                v.pose.alt > 0.0 or c.climb > 0.0
                for v, c in zip(self.vehicles, commands, strict=True)
            ],
            dtype=bool,
        )
        return commands, airborne

    def step(
        self,
        now: float,
        remote: Sequence[tuple[range, worldlink.Commands]] = (),
        publish: Callable[[Catches, Rows | None], None] | None = None,
    ) -> tuple[Catches, Rows | None]:
        """One physics tick of the whole world, then each vehicle's transitions and streams;
        the links silent at `now` first. `remote`: the commands of the slices other processes
        serve, with their world edits (deaths, boots); `publish` is given, as soon as the
        world has stepped (before this process's vehicles send their streams, so that the
        other processes send theirs meanwhile), who was caught by which predator (-1: not
        caught) and the threats to report now (None: none due); so is the return value."""
        if self.faults:
            self._apply_faults(now)
        dt = self.dt
        n = self.mission.fleet.count
        commands, airborne_here = self.local_commands()
        here = slice(self.first, self.first + len(self.vehicles))
        airborne = np.zeros(n, dtype=bool)
        u1, u2 = np.zeros(n), np.zeros(n)
        airborne[here] = airborne_here
        u1[here] = [c.u1 for c in commands]
        u2[here] = [c.u2 for c in commands]
        offboard = [f"a vehicle of fleet slice {span.start}:{span.stop}"
                    for span, c in remote if c.offboard]  # fmt: skip
        home = self.injector.home
        for span, c in remote:
            airborne[span.start : span.stop] = c.airborne
            u1[span.start : span.stop], u2[span.start : span.stop] = c.u1, c.u2
            for i in np.flatnonzero(c.edits).tolist():
                if c.edits[i] == worldlink.KILL:
                    self.kill_body(span.start + i)
                else:
                    self.boot_body(span.start + i, home[span.start + i])
        if self.mission_start is None and self.lockstep:
            # This step flies swarmd's first tick, read at now - dt, whichever process's
            # vehicles heard its ACTIVE heartbeat (all of them had their setpoints by now).
            if self._controller_active or any(c.active for _, c in remote):
                self._start_mission("swarmd flies its first mission tick", now - dt)
        elif self.mission_start is None:  # a vehicle put in OFFBOARD elsewhere than by a datagram
            offboard += [self._name(self.first + i) for i, v in enumerate(self.vehicles)
                         if v.state.mode is Mode.OFFBOARD]  # fmt: skip
            if offboard:
                self._start_mission(f"{offboard[0]} entered OFFBOARD", now)
        u1, u2 = np.where(airborne, u1, 0.0), np.where(airborne, u2, 0.0)
        n_adv = self.world.adversaries.pred_pose.shape[0] + 1
        if self.lockstep and self.mission_start is None:  # held, and nothing drawn
            disturbance = np.zeros((n + n_adv, 2))
        else:
            disturbance = disc_disturbance(self.rng, n + n_adv, self.mission.disturbance.bound)
        disturbance[:n][~airborne] = 0.0
        if self.mission_start is None:  # the world's clock has not started: adversaries held
            disturbance[n:] = 0.0
            still, alive = self.world.adversaries, self.world.fleet_active.copy()
            self.world, caught = advance(self.world, u1, u2, self._held_params, dt, disturbance)
            # Nor does anything catch: no vehicle is lost before the mission.
            self.world = self.world._replace(k=0, t=0.0, adversaries=still, fleet_active=alive)
            caught[:] = -1
        else:
            self.world, caught = advance(self.world, u1, u2, self.params, dt, disturbance)
        self.stats.ticks += 1
        catches: npt.NDArray[np.int32] = np.asarray(caught, dtype=np.int32)
        for hit in np.flatnonzero(catches >= 0).tolist():
            self.stats.caught.append(hit)
        contacts = None
        if now >= self._next_perception - SAME_INSTANT:  # a stepped clock's now is k * dt
            self._next_perception = now + self.mission.dt
            with_target = now >= self._next_target - SAME_INSTANT
            if with_target:
                self._next_target = now + self._target_period
            contacts = self.threats(dt, with_target)
        rows = None if contacts is None else contacts_array(contacts)
        if publish is not None:
            publish(catches, rows)
        self.apply(now, self.world.fleet_pose[here], catches[here], contacts, commands)
        self._pred_prev = self.world.adversaries.pred_pose[:, :2].copy()
        self._target_prev = self.world.adversaries.target_pose[:2].copy()
        return catches, rows

    def apply(
        self,
        now: float,
        pose: npt.NDArray[np.float64],
        caught: npt.NDArray[np.int32],
        contacts: list[perception.Contact] | None,
        commands: Sequence[control.Command],
    ) -> None:
        """A physics tick's outcome for this process's vehicles: their planar poses (the
        altitude climbed by `commands`, each vehicle's own), the catches, the streams and
        the threats each senses."""
        dt = self.dt
        poses = []
        for i, (sim, cmd) in enumerate(zip(self.vehicles, commands, strict=True)):
            x, y, heading = (float(v) for v in pose[i])
            poses.append(Pose(x, y, heading, max(0.0, sim.pose.alt + cmd.climb * dt)))
        for sim, p in zip(self.vehicles, with_geodetic(self.origin, poses), strict=True):
            sim.pose = p
        for hit in np.flatnonzero(caught >= 0).tolist():
            predator = perception.predator_callsign(int(caught[hit]))
            self.vehicles[hit].terminate(f"caught by {predator}")
        # Each vehicle's ATTITUDE goes last, after every threat report: a controller that
        # reads a step once it has every vehicle's position and attitude of it (swarmd under
        # lockstep) has by then what they sensed at that step too.
        held = [sim.publish(now, LAST_STREAMS) for sim in self.vehicles]
        if contacts is not None:
            self._report_threats(contacts)
        for sim, outs in zip(self.vehicles, held, strict=True):
            sim.send(outs)

    def report(self) -> dict[str, int]:
        """The process's stats: physics ticks, late and skipped ticks, catches, and every
        vehicle's counters of dropped, rejected or ignored input, summed; datagrams a link fault
        dropped (fault_dropped, of which _in to the vehicles and _out from them) and the links
        silent now; per message type, what the vehicles heard and do not handle
        (`unhandled[TYPE]`); and with a port per network, the ports' counters (`port_*`)."""
        out = {
            "vehicles": len(self.vehicles),
            "ticks": self.stats.ticks,
            "late_ticks": self.stats.late_ticks,
            "skipped_ticks": self.stats.skipped_ticks,
            "caught": len(self.stats.caught),
        }
        for sim in self.vehicles:
            for name, value in asdict(sim.state.counters).items():
                out[name] = out.get(name, 0) + int(value)
        out["udp_dropped"] = sum(e.dropped for e in self.endpoints)
        fault_in = sum(e.fault_dropped_in for e in self.endpoints)
        fault_out = sum(e.fault_dropped_out for e in self.endpoints)
        out["fault_dropped"] = fault_in + fault_out
        out["fault_dropped_in"] = fault_in
        out["fault_dropped_out"] = fault_out
        out["silent_links"] = len(self.silent)
        out.update(self.traffic.report())
        out["fault_duplicated"] = sum(e.fault_duplicated for e in self.endpoints)
        if self.lockstep:
            out["lockstep_locked_steps"] = self.gate.locked_steps
            out["lockstep_timeouts"] = self.gate.timeouts
            out["lockstep_wait_ms"] = round(self.gate.waited * 1e3)
        out["deaths"], out["boots"] = self.injector.deaths, self.injector.boots
        out.update(self.ports.report())
        return out

    def contacts(self, dt: float) -> list[perception.Contact]:
        """The predators and the target as traffic, velocities by finite difference."""
        adv = self.world.adversaries
        alt = self.mission.fleet.altitude
        out = []
        for p, pose in enumerate(adv.pred_pose):
            vx, vy = (pose[:2] - self._pred_prev[p]) / dt
            icao = perception.ICAO_PREDATOR + p
            name = perception.predator_callsign(p)
            out.append(
                perception.Contact(
                    icao, name, float(pose[0]), float(pose[1]), float(vx), float(vy), alt
                )
            )
        tvx, tvy = (adv.target_pose[:2] - self._target_prev) / dt
        tx, ty = (float(v) for v in adv.target_pose[:2])
        out.append(
            perception.Contact(
                perception.ICAO_TARGET,
                perception.TARGET_CALLSIGN,
                tx,
                ty,
                float(tvx),
                float(tvy),
                0.0,
            )
        )
        return out

    def threats(self, dt: float, with_target: bool) -> list[perception.Contact]:
        """The contacts the vehicles report now: the predators, and the target if due."""
        return [c for c in self.contacts(dt) if with_target or c.icao != perception.ICAO_TARGET]

    def _report_threats(self, raw: list[perception.Contact]) -> None:
        located = with_geodetic(self.origin, [Pose(c.x, c.y, 0.0, c.alt) for c in raw])
        contacts = [replace(c, geo=p.geo) for c, p in zip(raw, located, strict=True)]
        sensing = self.params.fleet.sensing_range
        for sim in self.vehicles:
            if sim.state.terminated is not None:
                continue
            for c in perception.sensed((sim.pose.x, sim.pose.y), contacts, sensing):
                sim.broadcast(perception.adsb_vehicle(self.origin, c))


def contacts_array(contacts: Sequence[perception.Contact]) -> npt.NDArray[np.float64]:
    """Contacts as rows (icao, x, y, vx, vy), as the world link carries them."""
    return np.array([(c.icao, c.x, c.y, c.vx, c.vy) for c in contacts], dtype=np.float64).reshape(
        -1, 5
    )


def contacts_of(
    rows: npt.NDArray[np.float64], n_predators: int, alt: float
) -> list[perception.Contact]:
    """Contacts from rows (icao, x, y, vx, vy); ValueError for an address no threat has."""
    out = []
    for icao_f, x, y, vx, vy in rows.tolist():
        icao = int(icao_f)
        if icao == perception.ICAO_TARGET:
            name = perception.TARGET_CALLSIGN
        elif 0 <= icao - perception.ICAO_PREDATOR < n_predators and icao == icao_f:
            name = perception.predator_callsign(icao - perception.ICAO_PREDATOR)
        else:
            raise ValueError(f"world link: a threat with ICAO address {icao_f!r}")
        out.append(perception.Contact(icao, name, x, y, vx, vy, alt))
    return out
