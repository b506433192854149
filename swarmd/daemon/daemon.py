"""The live daemon: the paper's guidance flying MAVLink vehicles.

Phases: discover the fleet by heartbeat; bring every vehicle up (rates, arm, takeoff, setpoint
stream, OFFBOARD) concurrently; fly the mission, one guidance tick per mission dt on the newest
telemetry (loop.py, tick.py); end (gathered on the target, the mission's duration, the fleet
lost, or a signal): hold, then land (a signal: hold only). From the first bring-up on, a
setpoint goes every dt to every vehicle in the stream.

Vehicles come and go: one whose heartbeat or pose goes stale leaves the network; once fresh
again, and back in OFFBOARD (swarmd flies it back there from whatever failsafe it chose), it
rejoins with its guidance memory restarted at its pose. A vehicle that reports flight
termination is out for good. One that an operator commands through swarmd (router.py) is held
off until handed back in OFFBOARD (takeover.py).

Serving (`Settings.serve`): after its mission the daemon stays up, idle, and flies the missions
uploaded over MQTT one after another, each with the first `fleet.count` vehicles heard
(discovery never stops listening), from wherever they are. What MQTT asks (uploads, hold,
resume, abort, start) is decided by operations.py, which answers with actions this module
carries out.

`Daemon` wires the parts, each handed in or built once: the MAVLink link over a transport
(link.py, transport.py), the roster of vehicles (roster.py), the flight procedures (flight.py),
the guidance loop (loop.py), the operations (operations.py), the MQTT bridge. What lives for
one mission is a Sortie (sortie.py), built fresh for each.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import math
from collections.abc import Callable, Coroutine
from typing import Any

import numpy as np

from swarmd import mavlink as mav
from swarmd.clock import Clock
from swarmd.daemon import gcs, protocol
from swarmd.daemon.commander import Commander
from swarmd.daemon.contacts import Contacts
from swarmd.daemon.flight import BringUp, FlightError, Pilot
from swarmd.daemon.flightlog import Recorder, telemetry
from swarmd.daemon.gcs import GcsReporter
from swarmd.daemon.geo import Geodesy
from swarmd.daemon.link import COMPID, SYSID, MavlinkLink
from swarmd.daemon.loop import GuidanceLoop
from swarmd.daemon.operations import Action, End, Note, Operations, Pause, Resume, View, Warn
from swarmd.daemon.publish import Publisher
from swarmd.daemon.queue import Queued
from swarmd.daemon.roster import Roster
from swarmd.daemon.router import Router, takeover
from swarmd.daemon.router import target_of as router_target
from swarmd.daemon.settings import LiveResult, OnMissionDone, Settings, Status, mission_id_of
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.tick import Carry, prepare
from swarmd.daemon.transport import Addr, Transport, UdpTransport
from swarmd.errors import LinkError
from swarmd.mission import Mission
from swarmd.mqtt.bridge import MqttBridge, OnCommand, OnUpload
from swarmd.mqtt.payloads import CommandName, EventKind, MissionPhase
from swarmd.record.metrics import MetricsAccumulator

log = logging.getLogger(__name__)

HEARTBEAT_PERIOD = 1.0
SUPERVISE_PERIOD = 0.5  # mission seconds between checks for vehicles to fly back
RECOVER_BACKOFF = 5.0  # mission seconds before a failed recovery is tried again

MqttFactory = Callable[[OnUpload, OnCommand], MqttBridge]
"""Builds the MQTT bridge, given what it calls with uploads and commands."""


class Daemon:
    """A mission flown live, then (`Settings.serve`) every mission uploaded after it, one after
    another. `await Daemon(settings).run()`; `stop(reason)` ends the mission flying,
    `shutdown(reason)` that and the service. The transport (UDP sockets by default) and the
    MQTT bridge (from `settings.mqtt` by default) may be handed in."""

    def __init__(
        self,
        settings: Settings,
        progress: Callable[[Status], None] | None = None,
        on_mission_done: OnMissionDone | None = None,
        *,
        transport: Transport | None = None,
        mqtt: MqttFactory | None = None,
    ) -> None:
        self.s = settings
        self.clock = Clock(settings.time_scale)
        geodesy = Geodesy.of(settings.mission)  # until the first Sortie: each has its own
        self.roster = Roster(geodesy, Contacts(0, np.zeros(2), geodesy), SYSID, COMPID)
        self.router = Router(settings.gcs, settings.networks)
        self.link = MavlinkLink(
            transport or UdpTransport(settings.listen),
            settings.networks,
            self.clock,
            key=settings.signing_key,
            tlog=settings.tlog,
            router=self.router,
        )
        self.link.attach(self._inbound, self._from_gcs)
        if mqtt is None and settings.mqtt is not None:
            mqtt_settings = settings.mqtt

            def mqtt(on_upload: OnUpload, on_command: OnCommand) -> MqttBridge:
                return MqttBridge(mqtt_settings, on_upload, on_command)

        self._mqtt = mqtt
        self.bridge: MqttBridge | None = None
        self.commander = Commander(self._send_to, self._sysid)
        self.roster.on_ack = self.commander.on_ack
        self.roster.on_text = self._vehicle_text
        self.pilot = Pilot(self.roster, self.commander, self.clock, self._start_stream)
        self.ops = Operations(settings.serve, settings.networks, settings.ids_per_network)
        self.loop = GuidanceLoop(
            self.clock,
            self.roster,
            self.link,
            self._any_gcs,
            self._vehicle_event,
            self.stop,
            progress,
            link_timeout=settings.link_timeout,
            pose_timeout=settings.pose_timeout,
        )
        self.on_mission_done = on_mission_done
        self.wake = asyncio.Event()  # a mission was queued, or `start`, or a shutdown
        self.exiting = False
        self.exit_reason = ""  # why the service ended, when not with its mission
        self._unused_logged: set[str] = set()
        self._begin(settings.mission, mission_id_of(settings.mission))

    def _begin(self, mission: Mission, mission_id: str) -> None:
        """A new mission: its Sortie, fresh."""
        self.sortie = Sortie.of(mission, mission_id)
        self.roster.geodesy, self.roster.contacts = self.sortie.geodesy, self.sortie.contacts
        self.loop.sortie = self.sortie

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
        s = self.sortie
        if what is None or i is None or s.mission_t0 is None:
            return
        if s.takeovers.take(i, self.clock.now()):
            self._vehicle_event(i, f"taken over by an operator ({what}): held off", gcs.WARNING)

    def _sysid(self, index: int) -> int:
        return self.roster.keys[index][1]

    def _send_to(self, index: int, msg: mav.Message) -> None:
        network = self.roster.keys[index][0]
        self.link.send(network, self.roster.addr[index], msg)

    def _start_stream(self, index: int) -> None:
        self.sortie.streaming[index] = True

    def _any_gcs(self) -> bool:
        return any(self.router.endpoints(k) for k in range(self.s.networks))

    def _vehicle_text(self, index: int, severity: int, text: str) -> None:
        # A vehicle's warnings and worse are worth a line; its chatter ("Landing detected",
        # times 25) is for --verbose logs only.
        level = logging.WARNING if severity <= 4 else logging.DEBUG  # MAV_SEVERITY_WARNING
        log.log(level, "%s says: %s", self.roster.label(index), text)

    def _event(self, text: str) -> None:
        stamp = self.clock.now() - (self.sortie.mission_t0 or 0.0)
        self.sortie.events.append(f"t={stamp:7.1f} s  {text}")
        log.info("%s", text)

    def _vehicle_event(
        self, i: int, text: str, severity: int = gcs.INFO, kind: EventKind | None = None
    ) -> None:
        """An event of one vehicle: logged, told to the ground stations as that vehicle's
        companion, and published on MQTT when it is of a kind the topic tree names."""
        s = self.sortie
        self._event(f"{self.roster.label(i)} {text}")
        if kind is not None and s.publisher is not None:
            s.publisher.event(kind, s.t, text, i)
        if s.reporter is not None:
            network, frame = s.reporter.vehicle(i, gcs.statustext(severity, text))
            self.link.send_gcs(network, frame)

    def _phase(self, phase: MissionPhase) -> None:
        s = self.sortie
        s.phase = phase
        if s.publisher is None:
            return
        s.publisher.phase(s.t, phase, self.roster.size)
        if phase in ("done", "aborted"):
            s.publisher.bridge.set_mission_state(s.mission_id, phase)

    def stop(self, reason: str, land: bool = True) -> None:
        """End the mission: hold every vehicle, then land them unless `land` is False (a
        signal: the operator takes over from the hold)."""
        s = self.sortie
        if not s.end.is_set():
            s.ended = reason
            s.land = land
            s.end.set()

    def shutdown(self, reason: str) -> None:
        """End the mission holding every vehicle, and the service with it (a signal)."""
        self.exiting = True
        self.exit_reason = self.exit_reason or reason
        self.stop(reason, land=False)
        self.wake.set()

    # Operations: MQTT asks, operations.py decides, this carries it out ----------------------

    def _view(self) -> View:
        s = self.sortie
        return View(s.mission_id, s.phase, s.paused)

    def _on_upload(self, mission_id: str, mission: Mission) -> str:
        verdict, actions = self.ops.upload(mission_id, mission, self._view())
        self._do(actions)
        return verdict

    def _on_command(self, name: CommandName) -> None:
        self._do(self.ops.command(name, self._view()))

    def _do(self, actions: list[Action]) -> None:
        s = self.sortie
        for action in actions:
            match action:
                case Note(text):
                    self._event(text)
                case Warn(text):
                    log.warning("%s", text)
                case Pause(in_air):
                    s.paused = True
                    if in_air:
                        self._pause()
                case Resume(in_air):
                    s.paused = False
                    if in_air:
                        s.resumed = True
                        self._event("resumed: flying every vehicle back to OFFBOARD")
                        self._phase("flying")
                case End(reason, land, home):
                    if home and not s.end.is_set():
                        s.return_home = True
                    self.stop(reason, land)
                case _:
                    self.wake.set()

    def _pause(self) -> None:
        """Every vehicle swarmd flies to HOLD where it is; each rejoins on resume."""
        s = self.sortie
        up = s.flying & ~self.roster.terminated & s.takeovers.free
        for i in np.flatnonzero(up).tolist():
            self._spawn(self._try(i, self.pilot.hold(i)))
        if s.carry is not None:
            s.carry = s.carry.out_of_network()
        self._event(f"held: {int(up.sum())} vehicles hold where they are until resume")
        self._phase("held")

    # Phases ------------------------------------------------------------------------------

    async def run(self) -> LiveResult:
        async with contextlib.AsyncExitStack() as stack:
            await stack.enter_async_context(self.link)
            if self._mqtt is not None:  # never waited on: the bridge connects in the background
                bridge = self._mqtt(self._on_upload, self._on_command)
                self.bridge = await stack.enter_async_context(bridge)
            background = [
                asyncio.create_task(self._heartbeats()),
                asyncio.create_task(self.loop.run()),
            ]
            for task in background:
                task.add_done_callback(self._background_done)
            # The compiled guidance is loaded (compiled, the first time on a machine) while the
            # fleet is discovered, so that no tick waits for it.
            warming = asyncio.create_task(asyncio.to_thread(prepare))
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
        s = self.sortie
        try:
            if not s.end.is_set():
                await self._bring_up_all()
        except LinkError as exc:
            if not self.s.serve:
                raise
            log.warning("%s: %s", s.mission_id, exc)  # a service goes on to the next one
            self.stop(f"not flown: {exc}", land=False)
        if not s.end.is_set():
            await self._fly()
        await self._finish()
        result = self._result()
        if self.on_mission_done is not None:  # writing figures takes a while: off the loop
            await asyncio.to_thread(self.on_mission_done, result, s.mission, s.mission_id)
        return result

    async def _next(self) -> Queued | None:
        """Idle until a queued mission may fly (None: shut down)."""
        if not self.exiting:
            self._phase("idle")
            log.info("serving: %d missions queued; upload one to fly it", len(self.ops.queue))
        while not self.exiting:
            if (nxt := self.ops.next()) is not None:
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
                self.link.send_gcs_message(network, beat)
            await self.clock.sleep(HEARTBEAT_PERIOD)

    async def _discover(self) -> None:
        s = self.sortie
        want = s.mission.fleet.count
        where = ", ".join(f"udp:{self.s.listen[0]}:{p}" for p in self.link.ports)
        log.info("waiting for %d vehicles on %s", want, where)
        await self.pilot.until(
            lambda: len(self.roster.candidates) >= want or s.end.is_set(),
            self.s.discovery_timeout,
        )
        if s.end.is_set():
            return
        if not self.roster.candidates:
            raise LinkError(
                f"no vehicle heartbeat on {where} within {self.s.discovery_timeout:g} s: is "
                "sim-autopilot (or the fleet) sending there?"
            )
        extra = self.roster.assign(want)
        self._assign(extra, "answered")

    def _assign(self, extra: list[tuple[int, int]], heard: str) -> None:
        """The mission's fleet is set: per-vehicle state, and say who flies."""
        s = self.sortie
        n, want = self.roster.size, s.mission.fleet.count
        keys = self.roster.keys
        publisher = None if self.bridge is None else Publisher(self.bridge, s.mission_id, keys)
        s.fleet(keys, GcsReporter(keys, self.s.signing_key), publisher)
        self._phase("starting")
        if extra:
            self._event(f"{len(extra)} vehicles beyond the mission's {want} left out: {extra}")
        if n < want:
            self._event(f"only {n} of {want} vehicles {heard}; flying with them")
        else:
            self._event(f"{s.mission_id}: {n} vehicles")

    def _bring_up_plan(self) -> BringUp:
        """Position and attitude at twice the guidance rate: a pose at most half a tick old."""
        m = self.sortie.mission
        return BringUp(2.0 / m.dt, m.fleet.altitude, m.dt)

    async def _bring_up_all(self) -> None:
        plan = self._bring_up_plan()
        s = self.sortie

        async def one(i: int) -> None:
            try:
                await self.pilot.bring_up(i, plan)
                s.flying[i] = True
            except FlightError as exc:
                s.failures[self.roster.label(i)] = str(exc)
                self._event(f"{self.roster.label(i)}: not flying: {exc}")

        await asyncio.gather(*(one(i) for i in range(self.roster.size)))
        if not s.flying.any():
            raise LinkError(
                "no vehicle reached OFFBOARD: "
                + "; ".join(f"{k}: {v}" for k, v in s.failures.items())
            )
        self._event(f"{int(s.flying.sum())} vehicles in OFFBOARD, mission starts")
        self._phase("flying")
        if self.bridge is not None:
            self.bridge.set_mission_state(s.mission_id, "flying")

    # The mission -------------------------------------------------------------------------

    async def _fly(self) -> None:
        s = self.sortie
        m, n, p = s.mission, self.roster.size, s.tick.params
        s.recorder = Recorder(n, s.n_pred)
        s.acc = MetricsAccumulator(
            r=p.spacing.r,
            eps=p.spacing.eps,
            r_ft=p.predators.r_ft,
            dt=m.dt,
            fleet_size=n,
            n_predators=s.n_pred,
        )
        s.carry = Carry.initial(self.roster.poses(), s.n_pred)
        if s.paused:  # `hold` came during bring-up
            self._pause()
        # The cyclic garbage collector runs when it pleases, so a collection can land inside a
        # tick (a late tick). During the mission it runs in each tick's slack instead, after
        # the setpoints are out (what was built before is frozen out of its walks, see run).
        gc.disable()
        s.start_clock(self.clock.now())
        supervisor = asyncio.create_task(self._supervise())
        try:
            await s.end.wait()
        finally:  # no recovery may fly a vehicle back to OFFBOARD after the end
            gc.enable()
            for task in (supervisor, *s.tasks):
                task.cancel()
            await asyncio.gather(supervisor, *s.tasks, return_exceptions=True)

    async def _supervise(self) -> None:
        """Fly back to OFFBOARD any vehicle that is heard again but not in OFFBOARD."""
        plan = self._bring_up_plan()
        r, s = self.roster, self.sortie
        while True:
            await self.clock.sleep(SUPERVISE_PERIOD)
            if s.paused:  # held: every vehicle stays in HOLD until `resume`
                continue
            now = self.clock.now()
            linked = r.linked(now, self.s.link_timeout)
            lost = s.flying & linked & ~r.terminated & (r.custom_mode != protocol.OFFBOARD)
            lost &= s.takeovers.free  # an operator's vehicle is not flown back
            for i in np.flatnonzero(lost).tolist():
                if i in s.recovering or s.retry_at.get(i, -math.inf) > now:
                    continue
                s.recovering.add(i)
                self._spawn(self._recover(i, plan))

    def _spawn(self, step: Coroutine[Any, Any, None]) -> None:
        """A procedure run beside the loop, cancelled when the mission ends."""
        tasks = self.sortie.tasks
        task = asyncio.create_task(step)
        tasks.add(task)
        task.add_done_callback(tasks.discard)

    async def _recover(self, i: int, plan: BringUp) -> None:
        s = self.sortie
        label = self.roster.label(i)
        self._event(
            f"{label} is in {protocol.mode_name(int(self.roster.custom_mode[i]))}: "
            "flying it back to OFFBOARD"
        )
        try:
            await self.pilot.bring_up(i, plan)
        except FlightError as exc:
            s.retry_at[i] = self.clock.now() + RECOVER_BACKOFF
            self._event(f"{label}: recovery failed: {exc}; retrying in {RECOVER_BACKOFF:g} s")
        finally:
            s.recovering.discard(i)

    # The end -----------------------------------------------------------------------------

    async def _finish(self) -> None:
        """Hold everyone in the air, then land them where they are; a signal or an MQTT
        hold leaves them holding; an MQTT abort flies each back to its launch point to land."""
        s = self.sortie
        s.end.set()
        if self.roster.size == 0:
            return
        r = self.roster
        up = np.flatnonzero(s.streaming & ~r.terminated).tolist()
        s.streaming[:] = False
        aborted = s.return_home or s.ended.startswith(
            ("signal", "internal error", "superseded", "not flown")
        )
        final: MissionPhase = "aborted" if aborted else "done"
        if s.return_home:  # abort: straight back to where each took off, and land there
            self._event(f"mission aborted ({s.ended}): {len(up)} vehicles return and land")
            self._phase("landing")
            await asyncio.gather(*(self._try(i, self.pilot.return_home(i)) for i in up))
            self._event("landed")
            self._phase(final)
            return
        self._event(f"mission ended ({s.ended}): holding {len(up)} vehicles")
        await asyncio.gather(*(self._try(i, self.pilot.hold(i)) for i in up))
        if not s.land:
            self._phase("held" if not aborted else final)
            return
        self._phase("landing")
        await self.clock.sleep(self.s.hold_s)
        timeout = s.mission.fleet.altitude / 0.5 + 10.0
        await asyncio.gather(*(self._try(i, self.pilot.land(i, timeout)) for i in up))
        self._event("landed")
        self._phase(final)

    async def _try(self, i: int, step: Any) -> None:
        try:
            await step
        except FlightError as exc:
            self._event(f"{self.roster.label(i)}: {exc}")

    def _result(self) -> LiveResult:
        s, r = self.sortie, self.roster
        recorder = s.recorder or Recorder(r.size, s.n_pred)
        metrics: dict[str, Any] = {"mission": s.mission.name, "seed": s.mission.seed}
        if s.acc is not None:
            metrics.update(s.acc.result())
        metrics["shared_prey_ticks"] = None  # not observable over MAVLink
        metrics.update(
            {
                "wall_time_s": s.wall_time(),
                "ended": s.ended or "not started",
                "vehicles_discovered": r.size,
                "vehicles_flown": int(s.flying.sum()),
                "terminated": int(r.terminated.sum()),
                "bring_up_failures": dict(s.failures),
                **s.timing.result(),
                "telemetry": telemetry(self.link.counts, r.counts, s.contacts),
                "events": list(s.events),
            }
        )
        return LiveResult(metrics, recorder.trajectory(), s.events)
