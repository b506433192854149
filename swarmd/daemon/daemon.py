"""The live daemon: the paper's guidance flying MAVLink vehicles.

Phases: discover the fleet by heartbeat; bring every vehicle up (rates, arm, takeoff, setpoint
stream, OFFBOARD) concurrently, one that fails tried again with backoff while the mission flies;
fly the mission, one guidance tick per mission dt on the newest telemetry (loop.py, tick.py);
end (gathered on the target, the mission's duration, the fleet lost, or a signal): hold, then
land (a signal: hold only), and the verdict, `done` or `aborted` with its reasons (finish.py:
a lost fleet or a lost clock is not done). From the first bring-up on, a setpoint goes every dt
to every vehicle in the stream.

Vehicles come and go: one whose heartbeat or pose goes stale leaves the network; once fresh
again, and back in OFFBOARD (swarmd flies it back there from whatever failsafe it chose), it
rejoins with its guidance memory restarted at its pose. A vehicle that reports flight
termination is out for good. One that an operator commands or streams setpoints to through
swarmd (router.py), or takes over MQTT, is held off until released (takeover.py).

Serving (`Settings.serve`): after its mission the daemon stays up, idle, and flies the missions
uploaded over MQTT one after another, each with the first `fleet.count` vehicles heard that
can fly (discovery never stops listening; terminated and silent ones are left out and said, a
mission short of vehicles flies with those it has, one with none is aborted saying so), from
wherever they are. What MQTT asks (uploads, hold, resume, abort, start, takeover, release) is
decided by operations.py, which answers with actions that orders.py carries out.

`Daemon` wires the parts, each handed in or built once, and runs the sequence: the MAVLink link
over a transport (link.py, transport.py), the roster of vehicles (roster.py), the flight
procedures (flight.py), what is told of the mission (journal.py), inbound routing
(dispatch.py), the fleet gathered and brought up (muster.py), the guidance loop (loop.py), the
mission supervised in the air (supervisor.py), its end and result (finish.py), MQTT's asks
decided (operations.py) and carried out (orders.py), the MQTT bridge. What lives for one
mission is a Sortie (sortie.py), built fresh for each: the phases are handed it, the parts
that hear the link or MQTT at any time read the current one (`current`).
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
from collections.abc import Callable, Sequence

import numpy as np

from swarmd import mavlink as mav
from swarmd.clock import Clock, WorldClock
from swarmd.daemon import protocol
from swarmd.daemon.commander import Commander
from swarmd.daemon.contacts import Contacts
from swarmd.daemon.dispatch import Dispatch
from swarmd.daemon.finish import Finish
from swarmd.daemon.flight import Pilot
from swarmd.daemon.journal import Journal, log
from swarmd.daemon.link import COMPID, SYSID, MavlinkLink
from swarmd.daemon.loop import GuidanceLoop
from swarmd.daemon.muster import Muster
from swarmd.daemon.operations import Operations
from swarmd.daemon.orders import Orders
from swarmd.daemon.outlet import Control, Fanout, View, ViewFactory
from swarmd.daemon.queue import Queued
from swarmd.daemon.roster import Roster
from swarmd.daemon.router import Router
from swarmd.daemon.settings import LiveResult, OnMissionDone, Settings, Status, mission_id_of
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.supervisor import Supervisor
from swarmd.daemon.tick import prepare
from swarmd.daemon.transport import Transport, UdpTransport
from swarmd.errors import LinkError
from swarmd.geodesy import Geodesy
from swarmd.mission import Mission
from swarmd.mqtt.bridge import MqttBridge, OnCommand, OnUpload
from swarmd.mqtt.payloads import Outbound

HEARTBEAT_PERIOD = 1.0

MqttFactory = Callable[[OnUpload, OnCommand], MqttBridge]
"""Builds the MQTT bridge, given what it calls with uploads and commands."""


class Daemon:
    """A mission flown live, then (`Settings.serve`) every mission uploaded after it, one after
    another. `await Daemon(settings).run()`; `stop(reason)` ends the mission flying,
    `shutdown(reason)` that and the service. The transport (UDP sockets by default) and the
    MQTT bridge (from `settings.mqtt` by default) may be handed in."""

    sortie: Sortie  # the mission flying now (or the last one flown, while idle)

    def __init__(
        self,
        settings: Settings,
        progress: Callable[[Status], None] | None = None,
        on_mission_done: OnMissionDone | None = None,
        *,
        transport: Transport | None = None,
        mqtt: MqttFactory | None = None,
        views: Sequence[ViewFactory] = (),
    ) -> None:
        self.s = settings
        # Under lockstep, the world's time as the vehicles report it (swarmd.clock).
        clock = WorldClock() if settings.lockstep else Clock(settings.time_scale)
        self.clock = clock
        geodesy = Geodesy.of(settings.mission)  # until the first Sortie: each has its own
        self.roster = roster = Roster(
            geodesy,
            Contacts(0, np.zeros(2), geodesy),
            SYSID,
            COMPID,
            signing=settings.signing_key is not None,
            rebind_after=settings.link_timeout,
        )
        self.router = Router(
            settings.gcs,
            settings.networks,
            learn=settings.learn_gcs,
            limit=settings.gcs_limit,
            timeout=settings.gcs_timeout,
            forwarding=settings.forwarding(),
        )
        if not self.router.forwarding.everything:  # an operator who sees few asks why
            shown = self.router.forwarding.describe()
            log.info("ground stations are shown %s (--gcs-vehicles, --gcs-rate)", shown)
        self.link = link = MavlinkLink(
            transport or UdpTransport(settings.listen),
            settings.networks,
            clock,
            key=settings.signing_key,
            tlog=settings.tlog,
            router=self.router,
        )
        if mqtt is None and settings.mqtt is not None:
            mqtt_settings = settings.mqtt

            def mqtt(on_upload: OnUpload, on_command: OnCommand) -> MqttBridge:
                return MqttBridge(mqtt_settings, on_upload, on_command)

        self._mqtt = mqtt
        self.bridge: MqttBridge | None = None
        self._views = list(views)
        self.views: list[View] = []
        self.outlets = Fanout()  # the bridge and the views, once the daemon runs
        current = self._current
        self.journal = journal = Journal(clock, roster, link, current)
        self.dispatch = Dispatch(clock, roster, self.router, link, journal, current)
        link.attach(self.dispatch.inbound, self.dispatch.from_gcs)
        self.commander = Commander(self._send_to, self._sysid)
        roster.on_ack = self.commander.on_ack
        roster.on_text = journal.vehicle_text
        roster.on_moved = journal.moved
        roster.on_refused = journal.refused
        if isinstance(clock, WorldClock):
            roster.on_time = clock.heard
        self.pilot = pilot = Pilot(roster, self.commander, clock, self._start_stream)
        self.muster = Muster(settings, roster, pilot, link, journal, lambda: self.outlets)
        self.supervisor = Supervisor(
            clock, roster, pilot, journal, current, self.stop, link_timeout=settings.link_timeout
        )
        self.finish = Finish(
            clock,
            roster,
            pilot,
            link,
            journal,
            hold_s=settings.hold_s,
            link_timeout=settings.link_timeout,
        )
        self.ops = Operations(
            settings.serve, settings.networks, settings.ids_per_network, settings.queue
        )
        self.wake = asyncio.Event()  # a mission was queued, or `start`, or a shutdown
        self.orders = Orders(
            self.ops, journal, current, pause=self.supervisor.pause, stop=self.stop, wake=self.wake,
            hold=lambda i: self.supervisor.spawn(journal.attempt(i, pilot.hold(i))),
        )  # fmt: skip
        self.loop = GuidanceLoop(
            clock,
            roster,
            link,
            self._any_gcs,
            journal.vehicle_event,
            self.stop,
            progress,
            link_timeout=settings.link_timeout,
            pose_timeout=settings.pose_timeout,
            read_pause=settings.read_pause,
        )
        self.on_mission_done = on_mission_done
        self.exiting = False
        self.exit_reason = ""  # why the service ended, when not with its mission
        self._begin(settings.mission, mission_id_of(settings.mission))

    def _begin(self, mission: Mission, mission_id: str) -> None:
        """A new mission: its Sortie, fresh."""
        self.sortie = Sortie.of(mission, mission_id, self.s.lockstep)
        if self.s.ticklog is not None:
            self.sortie.ticklog = self.s.ticklog(mission_id, mission)
        self.roster.geodesy, self.roster.contacts = self.sortie.geodesy, self.sortie.contacts
        self.loop.sortie = self.sortie

    # Plumbing ----------------------------------------------------------------------------

    def _current(self) -> Sortie:
        return self.sortie

    def _sysid(self, index: int) -> int:
        return self.roster.keys[index][1]

    def _send_to(self, index: int, msg: mav.Message) -> None:
        network = self.roster.keys[index][0]
        self.link.send(network, self.roster.addr[index], msg)

    def _start_stream(self, index: int) -> None:
        self.sortie.streaming[index] = True

    def _any_gcs(self) -> bool:
        return any(self.router.endpoints(k) for k in range(self.s.networks))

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

    # Phases ------------------------------------------------------------------------------

    async def run(self) -> LiveResult:
        async with contextlib.AsyncExitStack() as stack:
            await stack.enter_async_context(self.link)
            if self._mqtt is not None:  # never waited on: the bridge connects in the background
                bridge = self._mqtt(self.orders.on_upload, self.orders.on_command)
                self.bridge = await stack.enter_async_context(bridge)
                self.bridge.answered = self._tell_views
            control = Control(self.orders.on_upload, self.orders.on_command, self._say)
            for factory in self._views:
                self.views.append(await stack.enter_async_context(factory(control)))
            self.outlets = Fanout([] if self.bridge is None else [self.bridge], self.views)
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
                await self.muster.discover(self.sortie)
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
                    self.muster.assign(self.sortie, "heard", fit=True)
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
                await self.muster.bring_up_all(s)
        except LinkError as exc:  # aborted, its outputs written; a service goes on to the next
            log.warning("%s: %s", s.mission_id, exc)
            self.stop(f"not flown: {exc}", land=False)
        if not s.end.is_set():
            await self.supervisor.fly(s)
        await self.finish.end(s)
        self.ops.queue.ended(s.mission_id, s.phase)  # its verdict kept, with the queue
        result = self.finish.result(s)
        if self.on_mission_done is not None:  # writing figures takes a while: off the loop
            await asyncio.to_thread(self.on_mission_done, result, s.mission, s.mission_id)
        return result

    async def _next(self) -> Queued | None:
        """Idle until a queued mission may fly (None: shut down)."""
        if not self.exiting:
            self.journal.phase("idle")
            log.info("serving: %d missions queued; upload one to fly it", len(self.ops.queue))
        while not self.exiting:
            if (nxt := self.ops.next()) is not None:
                return nxt
            self.wake.clear()
            await self.wake.wait()
        return None

    def _tell_views(self, payload: Outbound) -> None:
        """An answer the MQTT bridge gave (an upload's verdict), to the views."""
        Fanout(views=self.views).publish(payload)

    def _say(self, payload: Outbound) -> None:
        """An answer a view gave, to every outlet."""
        self.outlets.publish(payload)

    def _background_done(self, task: asyncio.Task[None]) -> None:
        """A loop that must run for the whole flight died: a bug. Hold everyone and say so."""
        if task.cancelled() or task.exception() is None:
            return
        log.error("%s failed", task.get_coro(), exc_info=task.exception())
        self.shutdown(f"internal error: {task.exception()!r}")

    async def _heartbeats(self) -> None:
        """swarmd's heartbeat, every HEARTBEAT_PERIOD, to every vehicle and ground station:
        once to each address (behind a router's, every vehicle hears the one copy)."""
        while True:
            beat = protocol.heartbeat(self.sortie.flying_clock())
            for network, addr in self.roster.places():
                self.link.send(network, addr, beat)
            for network in range(self.s.networks):  # swarmd is a component of its own
                self.link.send_gcs_message(network, beat)
            for _, (host, port) in self.router.expire():
                self.journal.event(f"ground station {host}:{port} silent: forgotten")
            await self.clock.sleep(HEARTBEAT_PERIOD)
