"""The guidance loop: every mission dt, a tick (tick.py) on the newest telemetry while the
mission flies, zero-velocity setpoints otherwise; the setpoints out to every vehicle in the
stream first, then the bookkeeping: who left or rejoined, operators' vehicles handed back, the
flight log and metrics, MQTT and the ground stations, and whether the mission ends.

Under lockstep (the clock a WorldClock: sim_autopilot/lockstep.py) a tick waits, after its due
time, until every vehicle in the stream that reported the last step has reported this one
(position and attitude stamped with the step), at most STEP_WAIT wall seconds; the mission's
first tick tells the vehicles that swarmd's mission flies (its HEARTBEAT turns ACTIVE) before
its setpoints, which starts the world's mission clock on that same step.

In real time, no datagram is read in the last `read_pause` wall seconds before each deadline
(at most a tenth of the period) until the tick has sent its setpoints. A tick's timer otherwise
waits behind the datagrams ready when it fires: asyncio runs a turn's I/O callbacks before its
timers, and the tick's task wakes a turn later still. With 1,000 vehicles behind four ports
that is up to eight packed datagrams at 0.4-3 ms each, and a tick 10 ms late now and then. The
hold starts at a time, not by a timer or a task, which would wait their turn behind the same
reads: the first datagram read after it is kept and its socket leaves the selector, so the hold
takes hold within one datagram. What arrives meanwhile waits in the kernel's buffer, in order,
and is read right after the tick: the snapshot is at most that pause older. Under lockstep
nothing is held: reading the fleet's reports is what moves the clock."""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable

import numpy as np

from swarmd.clock import Timekeeper, WorldClock, settle, whole_ms
from swarmd.core.modes import FleetMode
from swarmd.daemon import gcs, protocol
from swarmd.daemon.flightlog import accumulate
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.roster import Roster
from swarmd.daemon.settings import Status
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.takeover import QUIET
from swarmd.daemon.tick import Setpoints, Snapshot, TickOut, hold_setpoints
from swarmd.mqtt.payloads import EventKind

GC_MIDDLE_EVERY = 10  # ticks between collections of the middle generation
GC_FULL_EVERY = 600  # ticks between full collections
STEP_WAIT = 1.0  # lockstep: wall seconds a tick waits for the fleet's reports of its step
PAUSE_SHARE = 0.1  # the most of a period reading may pause (at time scales above 1)

OnChange = Callable[[int, str, int, EventKind | None], None]  # (index, text, severity, kind)


class GuidanceLoop:
    """Ticks the Sortie it is given (`sortie`, replaced for each mission) over the roster,
    sending through the link."""

    sortie: Sortie

    def __init__(
        self,
        clock: Timekeeper,
        roster: Roster,
        link: MavlinkLink,
        any_gcs: Callable[[], bool],
        on_change: OnChange,
        on_end: Callable[[str], None],
        progress: Callable[[Status], None] | None = None,
        *,
        link_timeout: float,
        pose_timeout: float,
        read_pause: float,
    ) -> None:
        self.clock = clock
        self.roster = roster
        self.link = link
        self.any_gcs = any_gcs
        self.progress = progress
        self.link_timeout = link_timeout
        self.pose_timeout = pose_timeout
        self.read_pause = read_pause
        self.on_change = on_change  # a vehicle's event, to be told
        self.on_end = on_end  # the mission ends, and why

    async def run(self) -> None:
        """Every dt: a guidance tick once the mission runs, the setpoints in any case (dt is
        the current mission's: a served mission may fly at another rate than the one before)."""
        due = self.clock.now()
        while True:
            dt = self.sortie.mission.dt
            due += dt
            pause = self.pause_before(dt)
            if pause > 0.0:
                wall = (due - pause - self.clock.now()) / self.clock.scale
                self.link.hold_from(time.monotonic() + wall)
            try:
                due = await self.turn(due, dt)
            finally:
                if pause > 0.0:
                    self.link.release()

    def pause_before(self, dt: float) -> float:
        """Mission seconds before a deadline in which no datagram is read (module docstring):
        none under lockstep, whose clock has no ratio to the wall's."""
        scale = self.clock.scale
        if not math.isfinite(scale) or self.read_pause <= 0.0:
            return 0.0
        return min(self.read_pause * scale, PAUSE_SHARE * dt)

    async def turn(self, due: float, dt: float) -> float:
        """The tick due at `due`, or the setpoints that hold: the deadline it was flown at,
        moved on past the whole periods of `dt` a stall missed."""
        await self.clock.sleep_until(due)
        if isinstance(self.clock, WorldClock):
            await self.step_reported(self.clock, self.sortie, due)
        s = self.sortie
        behind = math.floor((self.clock.now() - due) / dt)
        if behind > 0:  # a stall: resynchronise rather than fly a burst of ticks
            s.timing.skipped += behind
            due += behind * dt
        if s.mission_t0 is not None and not s.end.is_set() and not s.paused:
            self.tick(s, due)
            self.collect_garbage(s.k_last)
        else:
            altitude = s.mission.fleet.altitude
            self.send(s, hold_setpoints(self.roster.rel_alt, altitude))
        return due

    async def step_reported(self, clock: WorldClock, s: Sortie, due: float) -> None:
        """Lockstep: until every vehicle in the stream that reported the step before `due`
        has reported the step at `due` (or STEP_WAIT wall seconds: one that went quiet is not
        waited for again)."""
        r = self.roster
        if s.streaming.size != r.size:
            return
        step_ms = s.mission.dt * 1000.0
        due_ms = due * 1000.0
        last = np.minimum(r.position_ms, r.attitude_ms)
        # Terminated or not: a vehicle lost at this step says so in a HEARTBEAT ahead of its
        # position and attitude of the step (sim_autopilot.vehicle.terminate), which the tick
        # must read too, or its pose at the loss is the step before's by chance of arrival.
        # One that stopped reporting is not expected: it did not report the step before.
        expected = s.streaming & (last >= due_ms - 1.5 * step_ms)
        if not expected.any():
            return
        since = due_ms - 0.5 * step_ms

        def reported() -> bool:
            last = np.minimum(r.position_ms[expected], r.attitude_ms[expected])
            return bool((last >= since).all())

        if not await settle(clock.changed, reported, STEP_WAIT):
            s.timing.step_waits += 1

    def snapshot(self, s: Sortie, due: float) -> Snapshot:
        """The newest telemetry and threat picture, for the tick due at `due`; operators'
        vehicles back in OFFBOARD are handed back to the swarm first."""
        k, elapsed, resumed = s.advance(due)
        now = self.clock.now()
        r = self.roster
        offboard = r.custom_mode == protocol.OFFBOARD
        for i in s.takeovers.update(offboard, now):
            why = f"in OFFBOARD, no operator's setpoint for {QUIET:g} s"
            self.on_change(i, f"handed back to the swarm ({why})", gcs.INFO, "handed_back")
        return Snapshot(
            t=k * s.mission.dt,
            elapsed=elapsed,
            pose=r.poses(),
            rel_alt=r.rel_alt.copy(),
            fresh=r.fresh(now, self.link_timeout, self.pose_timeout),
            offboard=offboard & r.armed,  # a disarmed vehicle is not flying, whatever its mode
            terminated=r.terminated.copy(),
            free=s.takeovers.free,
            flying=s.flying.copy(),
            picture=s.contacts.picture(now, r.size),
            velocity=r.vel.copy(),
            pose_age=whole_ms(now - r.position_t),
            resumed=resumed,
        )

    def tick(self, s: Sortie, due: float) -> None:
        wall0 = time.perf_counter()
        read_at = self.clock.now()  # the telemetry's instant (the snapshot has no await)
        snap = self.snapshot(s, due)
        assert s.carry is not None  # made by the daemon before the clock starts
        out, s.carry = s.tick(snap, s.carry)
        wall1 = time.perf_counter()
        if snap.t == 0.0 and not snap.resumed:  # the mission's first tick: it flies
            beat = protocol.heartbeat(flying=True)
            for network, addr in self.roster.places():  # once an address: a router's too
                self.link.send(network, addr, beat)
        self.send(s, out.setpoints)
        wall2 = time.perf_counter()
        behind = self.clock.now() - due  # mission seconds after the deadline, setpoints out
        s.timing.put(wall2 - wall0, wall2 - wall1, behind, s.mission.dt)
        for c in out.changes:  # the bookkeeping waits until the setpoints are out
            self.on_change(c.index, c.text, c.severity, c.kind)
        self.record(s, snap, out, read_at)
        if out.end is not None:
            self.on_end(out.end)

    def send(self, s: Sortie, sp: Setpoints) -> None:
        """One setpoint to every vehicle in the stream, batched per network; none to one a
        ground station streams setpoints to (its operator flies it: takeover.py)."""
        r = self.roster
        if sp.forward.size != s.streaming.size:
            return  # the roster is being reassigned: the next mission's fleet is not set yet
        boot_ms = int(self.clock.now() * 1000) & 0xFFFFFFFF
        foreign = s.takeovers.streamed(self.clock.now())
        to = np.flatnonzero(s.streaming & ~r.terminated & ~foreign)
        networks = s.network_of[to]
        for network in np.unique(networks).tolist():
            rows = to[networks == network]
            self.link.send_setpoints(
                network, [r.addr[i] for i in rows.tolist()], s.sysid_of[rows].tolist(),
                boot_ms, sp.forward[rows], sp.turn_cw[rows], sp.down[rows],
            )  # fmt: skip

    def record(self, s: Sortie, snap: Snapshot, out: TickOut, read_at: float) -> None:
        """The tick into the flight log (and its journal, stamped with the clock's time of the
        telemetry read at `read_at`) and the metrics, out to MQTT and the ground stations."""
        t, pose, mode, info, picture = snap.t, snap.pose, out.mode, out.info, snap.picture
        acc, recorder = s.acc, s.recorder
        assert acc is not None  # both made by the daemon before the clock starts
        assert recorder is not None
        accumulate(acc, t, pose, mode, info, picture.pred_pos, picture.pred_seen, picture.target)
        if s.est is not None and s.carry is not None:
            # Live, the estimates are compared with the newest report of any vehicle.
            seen = np.append(picture.pred_seen, True)
            truth = np.where(seen[:, None], np.vstack((picture.pred_pos, picture.target)), np.nan)
            s.est.update(
                t, s.carry.memory.estimates, out.active, truth, info.cluster, info.n_clusters
            )
        pred_pose = np.column_stack((picture.pred_pos, picture.pred_heading))
        target = np.array([picture.target[0], picture.target[1], 0.0])
        recorder.put(t, pose, mode, info.cluster, pred_pose, target, snap.terminated)
        if s.ticklog is not None:  # on disk at once: a killed swarmd's outputs are rebuilt
            timing = (s.timing.latency[-1], s.timing.sending[-1], s.timing.behind[-1])
            s.ticklog.tick(
                t, self.clock.unix(read_at), pose, mode, out.active, snap.terminated, info,
                pred_pose, picture.pred_seen, picture.target, timing,
            )  # fmt: skip
        if s.publisher is not None:
            s.publisher.tick(snap, out, acc)
        if s.reporter is not None and self.any_gcs():
            boot_ms = int(self.clock.now() * 1000) & 0xFFFFFFFF
            frames, swarm = s.reporter.tick(t, boot_ms, mode, info.cluster, info.n_clusters)
            for network, frame in frames:
                self.link.send_gcs(network, frame)
            for msg in swarm:
                for network in range(self.link.networks):
                    self.link.send_gcs_message(network, msg)
        if self.progress is not None:
            names = {FleetMode(c).name.lower(): int((mode == c).sum()) for c in FleetMode}
            alive = mode.size - int(np.count_nonzero(snap.terminated))
            self.progress(Status(t, names, info.n_clusters, alive, mode.size))

    @staticmethod
    def collect_garbage(k: int) -> None:
        """The youngest generation every tick, older ones now and then: all in the slack."""
        gc.collect(2 if k % GC_FULL_EVERY == 0 else 1 if k % GC_MIDDLE_EVERY == 0 else 0)
