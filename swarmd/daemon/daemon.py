"""The live daemon: the paper's guidance flying MAVLink vehicles.

Phases: discover the fleet by heartbeat; bring every vehicle up (rates, arm, takeoff, setpoint
stream, OFFBOARD) concurrently; fly the mission, one guidance tick per mission dt on the newest
telemetry, with the core unchanged; end (gathered on the target, the mission's duration, the
fleet lost, or a signal): hold, then land (a signal: hold only). From the first bring-up on, a
setpoint goes every dt to every vehicle in the stream: its (u1, u2) while it flies in the
network, zero velocity otherwise, with the altitude held by the vertical speed.

Vehicles come and go: one whose heartbeat or pose goes stale leaves the network (the guidance
sees it inactive, the clusters are recomputed); once fresh again, and back in OFFBOARD (swarmd
flies it back there from whatever failsafe it chose), it rejoins with its guidance memory
restarted at its pose. A vehicle that reports flight termination is out for good. One that an
operator commands through swarmd (router.py) is held off until handed back in OFFBOARD.

Around the loop: ground stations get the fleet's traffic and swarmd's own (gcs.py), MQTT gets
the swarm's state (publish.py) and may hold, resume or abort the mission, the tlog gets every
frame.

Serving (`Settings.serve`): after its mission the daemon stays up, idle, and flies the missions
uploaded over MQTT one after another (queue.py), each with the first `fleet.count` vehicles
heard (discovery never stops listening), from wherever they are. `hold` pauses a mission (every
vehicle in HOLD, no ticks, the mission's clock stopped), `resume` flies them back to OFFBOARD;
`abort` returns them home and keeps the queue waiting for `start`; `start` flies the next
queued mission now, ending the one flying with every vehicle held in the air.

This module is the daemon's life: links, discovery, bring-up, the loops, the end. One tick is
in ticking.py, what MQTT asks of it in operations.py (both mixed into Daemon), operators'
takeovers in takeover.py, its settings and results in settings.py.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import math
import time
from collections.abc import Callable, Coroutine
from typing import Any

import numpy as np

from swarmd import mavlink as mav
from swarmd.clock import Clock
from swarmd.core.fleet import FleetMemory
from swarmd.daemon import gcs, protocol
from swarmd.daemon.commander import Commander
from swarmd.daemon.contacts import Contacts
from swarmd.daemon.flight import BringUp, FlightError, Pilot
from swarmd.daemon.gcs import GcsReporter
from swarmd.daemon.geo import Geodesy
from swarmd.daemon.link import COMPID, SYSID, Addr, MavlinkLink
from swarmd.daemon.operations import Operations
from swarmd.daemon.publish import Publisher
from swarmd.daemon.queue import MissionQueue, Queued
from swarmd.daemon.record import Recorder, Timing, telemetry
from swarmd.daemon.roster import Roster
from swarmd.daemon.router import Router, takeover
from swarmd.daemon.router import target_of as router_target
from swarmd.daemon.settings import LiveResult, OnMissionDone, Settings, Status, mission_id_of
from swarmd.daemon.takeover import Takeovers
from swarmd.daemon.ticking import Ticking
from swarmd.errors import LinkError
from swarmd.kernel.guidance import warm_up
from swarmd.mission import Mission, target_pose, world_params
from swarmd.mqtt.bridge import MqttBridge
from swarmd.mqtt.payloads import EventKind, MissionPhase
from swarmd.record.metrics import MetricsAccumulator

log = logging.getLogger(__name__)

HEARTBEAT_PERIOD = 1.0
SUPERVISE_PERIOD = 0.5  # mission seconds between checks for vehicles to fly back
GC_MIDDLE_EVERY = 10  # ticks between collections of the middle generation
GC_FULL_EVERY = 600  # ticks between full collections
RECOVER_BACKOFF = 5.0  # mission seconds before a failed recovery is tried again


class Daemon(Operations, Ticking):
    """A mission flown live, then (`Settings.serve`) every mission uploaded after it, one after
    another. `await Daemon(settings).run()`; `stop(reason)` ends the mission flying,
    `shutdown(reason)` that and the service."""

    def __init__(
        self,
        settings: Settings,
        progress: Callable[[Status], None] | None = None,
        on_mission_done: OnMissionDone | None = None,
    ):
        self.s = settings
        self.clock = Clock(settings.time_scale)
        geodesy = Geodesy.of(settings.mission)  # until _begin: each mission has its own
        self.roster = Roster(geodesy, Contacts(0, np.zeros(2), geodesy), SYSID, COMPID)
        self.router = Router(settings.gcs, settings.networks)
        self.link = MavlinkLink(
            settings.listen,
            settings.networks,
            self._inbound,
            self.clock,
            key=settings.signing_key,
            tlog=settings.tlog,
            router=self.router,
            on_gcs=self._from_gcs,
        )
        self.reporter: GcsReporter | None = None
        self.bridge: MqttBridge | None = None
        self.publisher: Publisher | None = None
        self.commander = Commander(self._send_to, self._sysid)
        self.roster.on_ack = self.commander.on_ack
        self.roster.on_text = self._vehicle_text
        self.pilot = Pilot(self.roster, self.commander, self.clock, self._start_stream)
        self.progress = progress
        self.on_mission_done = on_mission_done
        self.queue = MissionQueue()
        self.auto = True  # fly the next queued mission when one ends (off after an abort)
        self.wake = asyncio.Event()  # a mission was queued, or `start`, or a shutdown
        self.exiting = False
        self.exit_reason = ""  # why the service ended, when not with its mission
        self._unused_logged: set[str] = set()
        self._begin(settings.mission, mission_id_of(settings.mission))
        self._fleet(0)

    def _begin(self, mission: Mission, mission_id: str) -> None:
        """Everything that belongs to one mission, fresh."""
        self.mission = mission
        self.mission_id = mission_id
        self.params = world_params(mission)
        geodesy = Geodesy.of(mission)
        self.n_pred = len(mission.predators.agents)
        self.contacts = Contacts(self.n_pred, target_pose(mission)[:2], geodesy)
        self.roster.geodesy, self.roster.contacts = geodesy, self.contacts
        self.phase: MissionPhase = "starting"
        self.return_home = False
        self.paused = False  # `hold`: every vehicle in HOLD, the guidance and its clock stopped
        self.resumed = False
        self.recovering: set[int] = set()
        self._tasks: set[asyncio.Task[None]] = set()
        self.retry_at: dict[int, float] = {}
        self.failures: dict[str, str] = {}  # vehicle label -> why it never flew
        self.events: list[str] = []
        self.end = asyncio.Event()
        self.ended = ""
        self.land = True
        self.mission_t0: float | None = None
        self.k_last = -1
        self.wall0 = time.perf_counter()
        self.timing = Timing()
        self.recorder: Recorder | None = None
        self.acc: MetricsAccumulator | None = None

    def _fleet(self, n: int) -> None:
        """Per-vehicle state for the roster's fleet of `n`."""
        self.streaming = np.zeros(n, dtype=bool)
        self.flying = np.zeros(n, dtype=bool)  # brought up at least once
        self.u1, self.u2 = np.zeros(n), np.zeros(n)  # the latest guidance command
        self.takeovers = Takeovers(n)
        self.network_of = np.array([k[0] for k in self.roster.keys], dtype=np.int64)
        self.sysid_of = np.array([k[1] for k in self.roster.keys], dtype=np.int64)
        self.was_active = np.zeros(n, dtype=bool)  # in the network at the last tick
        self.ever_active = np.zeros(n, dtype=bool)
        if n:
            self.reporter = GcsReporter(self.roster.keys, self.s.signing_key)
        if n and self.bridge is not None:
            self.publisher = Publisher(self.bridge, self.mission_id, self.roster.keys)

    # Plumbing ----------------------------------------------------------------------------

    def _inbound(self, network: int, addr: Addr, msg: mav.Message) -> None:
        if (
            msg.get_type() == "HEARTBEAT"
            and mav.integer(msg, "type") == protocol.GCS_TYPE
            and not self.router.is_gcs(network, addr)
        ):
            self.router.learn(network, addr)  # a ground station given a link to swarmd
            self._event(f"ground station {addr[0]}:{addr[1]} (sysid {msg.get_srcSystem()}) joined")
            return
        self.roster.handle(network, addr, msg, self.clock.now())
        for kind in self.roster.counts.unused_types.keys() - self._unused_logged:
            self._unused_logged.add(kind)
            log.info("not used by the guidance: %s (counted)", kind)

    def _from_gcs(self, network: int, addr: Addr, msg: mav.Message) -> None:
        """Route a ground station's message to the vehicle it addresses (to every vehicle of
        the network for a broadcast), as it came; note an operator's takeover."""
        del addr
        frame = mav.frame_bytes(msg)
        target = router_target(msg)
        if target == 0:
            vehicles = [a for (net, _), a in self.roster.addresses() if net == network]
        else:
            found = self.roster.address_of(network, target)
            if found is None:
                self.router.unroutable += 1
                return
            vehicles = [found]
        for a in vehicles:
            self.link.send_raw(network, a, frame)
        self.router.frames_to_vehicles += len(vehicles)
        what = takeover(msg)
        i = self.roster.index.get((network, target)) if target else None
        if what is not None and i is not None and self.mission_t0 is not None:
            self._take_over(i, what)

    def _take_over(self, i: int, what: str) -> None:
        """An operator commanded vehicle i: swarmd holds off until it is back in OFFBOARD."""
        if self.takeovers.take(i, self.clock.now()):
            self._vehicle_event(i, f"taken over by an operator ({what}): held off", gcs.WARNING)

    def _sysid(self, index: int) -> int:
        return self.roster.keys[index][1]

    def _send_to(self, index: int, msg: mav.Message) -> None:
        network = self.roster.keys[index][0]
        self.link.send(network, self.roster.addr[index], msg)

    def _start_stream(self, index: int) -> None:
        self.streaming[index] = True

    def _vehicle_text(self, index: int, severity: int, text: str) -> None:
        # A vehicle's warnings and worse are worth a line; its chatter ("Landing detected",
        # times 25) is for --verbose logs only.
        level = logging.WARNING if severity <= 4 else logging.DEBUG  # MAV_SEVERITY_WARNING
        log.log(level, "%s says: %s", self.roster.label(index), text)

    def _mission_time(self) -> float:
        """The newest tick's mission time (a hold stops the mission's clock)."""
        return max(0, self.k_last) * self.mission.dt

    def _event(self, text: str) -> None:
        stamp = self.clock.now() - (self.mission_t0 or 0.0)
        line = f"t={stamp:7.1f} s  {text}"
        self.events.append(line)
        log.info("%s", text)

    def _vehicle_event(
        self, i: int, text: str, severity: int = gcs.INFO, kind: EventKind | None = None
    ) -> None:
        """An event of one vehicle: logged, told to the ground stations as that vehicle's
        companion, and published on MQTT when it is of a kind the topic tree names."""
        self._event(f"{self.roster.label(i)} {text}")
        if kind is not None and self.publisher is not None:
            self.publisher.event(kind, self._mission_time(), text, i)
        if self.reporter is not None:
            network, frame = self.reporter.vehicle(i, gcs.statustext(severity, text))
            self.link.send_gcs(network, frame)

    def stop(self, reason: str, land: bool = True) -> None:
        """End the mission: hold every vehicle, then land them unless `land` is False (a
        signal: the operator takes over from the hold)."""
        if not self.end.is_set():
            self.ended = reason
            self.land = land
            self.end.set()

    def shutdown(self, reason: str) -> None:
        """End the mission holding every vehicle, and the service with it (a signal)."""
        self.exiting = True
        self.exit_reason = self.exit_reason or reason
        self.stop(reason, land=False)
        self.wake.set()

    # Phases ------------------------------------------------------------------------------

    async def run(self) -> LiveResult:
        async with contextlib.AsyncExitStack() as stack:
            await stack.enter_async_context(self.link)
            if self.s.mqtt is not None:  # never waited on: the bridge connects in the background
                bridge = MqttBridge(self.s.mqtt, self._on_upload, self._on_command)
                self.bridge = await stack.enter_async_context(bridge)
            background = [
                asyncio.create_task(self._heartbeats()),
                asyncio.create_task(self._setpoint_loop()),
            ]
            for task in background:
                task.add_done_callback(self._background_done)
            # The compiled guidance is loaded (compiled, the first time on a machine) while the
            # fleet is discovered, so that no tick waits for it.
            warming = asyncio.create_task(asyncio.to_thread(warm_up))
            try:
                await self._discover()
                await warming
                # A full collection of everything loaded so far (the compiled kernels too),
                # now that nothing waits on it, and that much out of every later collection's
                # walk: frozen before the warm-up ended, numba's objects made a full collection
                # in the mission take 50 ms, a late tick.
                gc.collect()
                gc.freeze()
                while True:
                    result = await self._mission()
                    nxt = await self._next() if self.s.serve else None
                    if nxt is None:
                        break
                    self._begin(nxt.mission, nxt.id)
                    extra = self.roster.assign(nxt.mission.fleet.count)
                    self._assign(extra, "heard")
            finally:
                for task in background:
                    task.cancel()
                await asyncio.gather(*background, return_exceptions=True)
                await asyncio.gather(warming, return_exceptions=True)
        return result

    async def _mission(self) -> LiveResult:
        """Bring up, fly and end the mission begun; its result, also to on_mission_done."""
        try:
            if not self.end.is_set():
                await self._bring_up_all()
        except LinkError as exc:
            if not self.s.serve:
                raise
            log.warning("%s: %s", self.mission_id, exc)  # a service goes on to the next one
            self.stop(f"not flown: {exc}", land=False)
        if not self.end.is_set():
            await self._fly()
        await self._finish()
        result = self._result()
        if self.on_mission_done is not None:  # writing figures takes a while: off the loop
            await asyncio.to_thread(self.on_mission_done, result, self.mission, self.mission_id)
        return result

    async def _next(self) -> Queued | None:
        """Idle until a queued mission may fly (None: shut down)."""
        if not self.exiting:
            self._phase("idle")
            log.info("serving: %d missions queued; upload one to fly it", len(self.queue))
        while not self.exiting:
            if self.auto and (nxt := self.queue.pop()) is not None:
                return nxt
            self.wake.clear()
            await self.wake.wait()
        return None

    def _background_done(self, task: asyncio.Task[None]) -> None:
        """A loop that must run for the whole flight died: a bug. Hold everyone and say so."""
        if task.cancelled() or task.exception() is None:
            return
        log.error("%s failed", task.get_coro(), exc_info=task.exception())
        self.shutdown(f"internal error: {task.exception()!r}")

    async def _heartbeats(self) -> None:
        beat = protocol.heartbeat()
        while True:
            for (network, _), addr in self.roster.addresses():
                self.link.send(network, addr, beat)
            for network in range(self.s.networks):  # swarmd is a component of its own
                self.link.send_gcs(network, self.link.codecs[network].encode(beat))
            await self.clock.sleep(HEARTBEAT_PERIOD)

    async def _discover(self) -> None:
        want = self.mission.fleet.count
        where = ", ".join(f"udp:{self.s.listen[0]}:{p}" for p in self.link.ports)
        log.info("waiting for %d vehicles on %s", want, where)
        await self.pilot.until(
            lambda: len(self.roster.candidates) >= want or self.end.is_set(),
            self.s.discovery_timeout,
        )
        if self.end.is_set():
            return
        heard = len(self.roster.candidates)
        if heard == 0:
            raise LinkError(
                f"no vehicle heartbeat on {where} within {self.s.discovery_timeout:g} s: is "
                "sim-autopilot (or the fleet) sending there?"
            )
        extra = self.roster.assign(want)
        self._assign(extra, "answered")

    def _assign(self, extra: list[tuple[int, int]], heard: str) -> None:
        """The mission's fleet is set: per-vehicle state, and say who flies."""
        n, want = self.roster.size, self.mission.fleet.count
        self._fleet(n)
        self._phase("starting")
        if extra:
            self._event(f"{len(extra)} vehicles beyond the mission's {want} left out: {extra}")
        if n < want:
            self._event(f"only {n} of {want} vehicles {heard}; flying with them")
        else:
            self._event(f"{self.mission_id}: {n} vehicles")

    def _bring_up_plan(self) -> BringUp:
        """Position and attitude at twice the guidance rate: a pose at most half a tick old."""
        m = self.mission
        return BringUp(2.0 / m.dt, m.fleet.altitude, m.dt)

    async def _bring_up_all(self) -> None:
        plan = self._bring_up_plan()

        async def one(i: int) -> None:
            try:
                await self.pilot.bring_up(i, plan)
                self.flying[i] = True
            except FlightError as exc:
                self.failures[self.roster.label(i)] = str(exc)
                self._event(f"{self.roster.label(i)}: not flying: {exc}")

        await asyncio.gather(*(one(i) for i in range(self.roster.size)))
        if not self.flying.any():
            raise LinkError(
                "no vehicle reached OFFBOARD: "
                + "; ".join(f"{k}: {v}" for k, v in self.failures.items())
            )
        self._event(f"{int(self.flying.sum())} vehicles in OFFBOARD, mission starts")
        self._phase("flying")
        if self.bridge is not None:
            self.bridge.set_mission_state(self.mission_id, "flying")

    # The mission -------------------------------------------------------------------------

    async def _fly(self) -> None:
        m = self.mission
        n = self.roster.size
        self.recorder = Recorder(n, self.n_pred)
        p = self.params
        self.acc = MetricsAccumulator(
            r=p.spacing.r,
            eps=p.spacing.eps,
            r_ft=p.predators.r_ft,
            dt=m.dt,
            fleet_size=n,
            n_predators=self.n_pred,
        )
        self.memory = FleetMemory.initial(self.roster.poses(), self.n_pred)
        self.was_active = np.zeros(n, dtype=bool)
        self.ever_active = np.zeros(n, dtype=bool)
        if self.paused:  # `hold` came during bring-up
            self._pause()
        # The cyclic garbage collector runs when it pleases, so a collection can land inside a
        # tick (a late tick). During the mission it runs in each tick's slack instead, after
        # the setpoints are out (what was built before is frozen out of its walks, see
        # _discover).
        gc.disable()
        self.mission_t0 = self.clock.now()
        self.k_last = -1
        self.k0 = 0
        supervisor = asyncio.create_task(self._supervise())
        try:
            await self.end.wait()
        finally:  # no recovery may fly a vehicle back to OFFBOARD after the end
            gc.enable()
            for task in (supervisor, *self._tasks):
                task.cancel()
            await asyncio.gather(supervisor, *self._tasks, return_exceptions=True)

    async def _setpoint_loop(self) -> None:
        """Every dt: a guidance tick once the mission runs, the setpoints in any case (dt is
        the current mission's: a served mission may fly at another rate than the one before)."""
        due = self.clock.now()
        while True:
            dt = self.mission.dt
            due += dt
            await self.clock.sleep_until(due)
            behind = math.floor((self.clock.now() - due) / dt)
            if behind > 0:  # a stall: resynchronise rather than fly a burst of ticks
                self.timing.skipped += behind
                due += behind * dt
            if self.mission_t0 is not None and not self.end.is_set() and not self.paused:
                self._tick(due)
                self._collect_garbage()
            else:
                self._send_setpoints(np.zeros(self.streaming.size, dtype=bool))

    def _collect_garbage(self) -> None:
        """The youngest generation every tick, older ones now and then: all in the slack."""
        k = self.k_last
        gc.collect(2 if k % GC_FULL_EVERY == 0 else 1 if k % GC_MIDDLE_EVERY == 0 else 0)

    async def _supervise(self) -> None:
        """Fly back to OFFBOARD any vehicle that is heard again but not in OFFBOARD."""
        plan = self._bring_up_plan()
        r = self.roster
        while True:
            await self.clock.sleep(SUPERVISE_PERIOD)
            if self.paused:  # held: every vehicle stays in HOLD until `resume`
                continue
            now = self.clock.now()
            linked = r.linked(now, self.s.link_timeout)
            lost = self.flying & linked & ~r.terminated & (r.custom_mode != protocol.OFFBOARD)
            lost &= self.takeovers.free  # an operator's vehicle is not flown back
            for i in np.flatnonzero(lost).tolist():
                if i in self.recovering or self.retry_at.get(i, -math.inf) > now:
                    continue
                self.recovering.add(i)
                self._spawn(self._recover(i, plan))

    def _spawn(self, step: Coroutine[Any, Any, None]) -> None:
        """A procedure run beside the loop, cancelled when the mission ends."""
        task = asyncio.create_task(step)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _recover(self, i: int, plan: BringUp) -> None:
        label = self.roster.label(i)
        self._event(
            f"{label} is in {protocol.mode_name(int(self.roster.custom_mode[i]))}: "
            "flying it back to OFFBOARD"
        )
        try:
            await self.pilot.bring_up(i, plan)
        except FlightError as exc:
            self.retry_at[i] = self.clock.now() + RECOVER_BACKOFF
            self._event(f"{label}: recovery failed: {exc}; retrying in {RECOVER_BACKOFF:g} s")
        finally:
            self.recovering.discard(i)

    # The end -----------------------------------------------------------------------------

    async def _finish(self) -> None:
        """Hold everyone in the air, then land them where they are; a signal or an MQTT
        hold leaves them holding; an MQTT abort flies each back to its launch point to land."""
        self.end.set()
        if self.roster.size == 0:
            return
        r = self.roster
        up = np.flatnonzero(self.streaming & ~r.terminated).tolist()
        self.streaming[:] = False
        aborted = self.return_home or self.ended.startswith(
            ("signal", "internal error", "superseded", "not flown")
        )
        final: MissionPhase = "aborted" if aborted else "done"
        if self.return_home:  # abort: straight back to where each took off, and land there
            self._event(f"mission aborted ({self.ended}): {len(up)} vehicles return and land")
            self._phase("landing")
            await asyncio.gather(*(self._try(i, self.pilot.return_home(i)) for i in up))
            self._event("landed")
            self._phase(final)
            return
        self._event(f"mission ended ({self.ended}): holding {len(up)} vehicles")
        await asyncio.gather(*(self._try(i, self.pilot.hold(i)) for i in up))
        if not self.land:
            self._phase("held" if not aborted else final)
            return
        self._phase("landing")
        await self.clock.sleep(self.s.hold_s)
        timeout = self.mission.fleet.altitude / 0.5 + 10.0
        await asyncio.gather(*(self._try(i, self.pilot.land(i, timeout)) for i in up))
        self._event("landed")
        self._phase(final)

    def _phase(self, phase: MissionPhase) -> None:
        self.phase = phase
        if self.publisher is None:
            return
        self.publisher.phase(self._mission_time(), phase, self.roster.size)
        if phase in ("done", "aborted"):
            self.publisher.bridge.set_mission_state(self.mission_id, phase)

    async def _try(self, i: int, step: Any) -> None:
        try:
            await step
        except FlightError as exc:
            self._event(f"{self.roster.label(i)}: {exc}")

    def _result(self) -> LiveResult:
        m = self.mission
        recorder = self.recorder or Recorder(self.roster.size, self.n_pred)
        acc = self.acc
        metrics: dict[str, Any] = {"mission": m.name, "seed": m.seed}
        if acc is not None:
            metrics.update(acc.result())
        metrics["shared_prey_ticks"] = None  # not observable over MAVLink
        metrics.update(self._live_metrics())
        return LiveResult(metrics, recorder.trajectory(), self.events)

    def _live_metrics(self) -> dict[str, Any]:
        r = self.roster
        return {
            "wall_time_s": time.perf_counter() - self.wall0,
            "ended": self.ended or "not started",
            "vehicles_discovered": r.size,
            "vehicles_flown": int(self.flying.sum()),
            "terminated": int(r.terminated.sum()),
            "bring_up_failures": dict(self.failures),
            **self.timing.result(),
            "telemetry": telemetry(self.link.counts, r.counts, self.contacts),
            "events": list(self.events),
        }
