"""The mission in the air, beside the guidance loop (loop.py): the flight log and the mission's
clock started, then every SUPERVISE_PERIOD:
- any vehicle swarmd flies that is heard again but not in OFFBOARD (a failsafe chose another
  mode) flown back there, a failed recovery tried again after RECOVER_BACKOFF;
- any vehicle whose bring-up failed (muster.py), heard and not terminated, brought up again
  with exponential backoff (BRING_UP_BACKOFF, doubling, at most BRING_UP_BACKOFF_CAP mission
  seconds between tries, for as long as the mission flies); one that comes up joins the
  network with its guidance memory started at its pose then (the one it had was made at the
  mission's start, where it may no longer be);
- the fleet lost, ending the mission, once no vehicle flown has been heard (a heartbeat within
  the link timeout) at any check for LOST_GRACE mission seconds: the supervisor's own checks,
  so that a stall of swarmd's loop is not taken for silence of the fleet.
A hold flies every vehicle to HOLD where it is. An operator's vehicle (takeover.py) and a
terminated one are left alone. Everything it starts ends with the mission."""

from __future__ import annotations

import asyncio
import dataclasses
import gc
import math
from collections.abc import Callable, Coroutine
from typing import Any

import numpy as np

from swarmd.clock import Timekeeper
from swarmd.core.estimates import memory_ticks
from swarmd.core.fleet import restart
from swarmd.core.geometry import BoolArray
from swarmd.daemon import protocol
from swarmd.daemon.flight import BringUp, FlightError, Pilot
from swarmd.daemon.flightlog import Recorder
from swarmd.daemon.journal import Current, Journal
from swarmd.daemon.muster import bring_up_plan
from swarmd.daemon.roster import Roster
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.tick import Carry
from swarmd.mission import target_pose
from swarmd.record.estimation import EstimationAccumulator
from swarmd.record.metrics import MetricsAccumulator

SUPERVISE_PERIOD = 0.5  # mission seconds between checks for vehicles to fly back
RECOVER_BACKOFF = 5.0  # mission seconds before a failed recovery is tried again
BRING_UP_BACKOFF = 1.0  # mission seconds before a failed bring-up's first retry, then doubled
BRING_UP_BACKOFF_CAP = 10.0  # at most this many between tries
LOST_GRACE = 2.0  # mission seconds with no vehicle heard, at every check, before the fleet is lost


class Supervisor:
    """Flies the current Sortie's mission until its end, keeping its vehicles in OFFBOARD."""

    def __init__(
        self,
        clock: Timekeeper,
        roster: Roster,
        pilot: Pilot,
        journal: Journal,
        current: Current,
        stop: Callable[[str], None],
        *,
        link_timeout: float,
    ) -> None:
        self.stop = stop  # end the mission, and why
        self.clock = clock
        self.roster = roster
        self.pilot = pilot
        self.journal = journal
        self.current = current
        self.link_timeout = link_timeout

    async def fly(self, s: Sortie) -> None:
        """From the vehicles up to the mission's end: the log and metrics made, the clock
        started (the loop ticks from then on), supervised until `s.end`."""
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
        if s.ticklog is not None:  # the journal's parameters and fleet, before any tick
            s.ticklog.start(s.acc, s.network_of, s.sysid_of)
        s.est = EstimationAccumulator(
            n_predators=s.n_pred,
            dt=m.dt,
            r=p.spacing.r,
            memory_ticks=memory_ticks(p.estimation.memory, m.dt),
        )
        s.carry = Carry.initial(self.roster.poses(), s.n_pred, target_pose(m)[:2])
        if s.paused:  # `hold` came during bring-up
            self.pause()
        # The cyclic garbage collector runs when it pleases, so a collection can land inside a
        # tick (a late tick). During the mission it runs in each tick's slack instead, after
        # the setpoints are out (what was built before is frozen out of its walks, see
        # Daemon.run).
        gc.disable()
        s.start_clock(self.clock.now())
        supervisor = asyncio.create_task(self.supervise(s))
        try:
            await s.end.wait()
        finally:  # no recovery may fly a vehicle back to OFFBOARD after the end
            gc.enable()
            for task in (supervisor, *s.tasks):
                task.cancel()
            await asyncio.gather(supervisor, *s.tasks, return_exceptions=True)

    async def supervise(self, s: Sortie) -> None:
        """Fly back to OFFBOARD any vehicle that is heard again but not in OFFBOARD, bring up
        again those whose bring-up failed, and end the mission if the fleet is lost."""
        plan = bring_up_plan(s.mission)
        r = self.roster
        silent_since: float | None = None  # the first check of a run with no vehicle heard
        while True:
            await self.clock.sleep(SUPERVISE_PERIOD)
            now = self.clock.now()
            linked = r.linked(now, self.link_timeout)
            if (s.flying & ~r.terminated & linked).any():
                silent_since = None
            elif silent_since is None:
                silent_since = now
            elif now - silent_since >= LOST_GRACE:
                self.lost(s, now)
                return
            if s.paused:  # held: every vehicle stays in HOLD until `resume`
                continue
            self.retry_bring_ups(s, plan, now, linked)
            lost = s.flying & linked & ~r.terminated & (r.custom_mode != protocol.OFFBOARD)
            lost &= s.takeovers.free  # an operator's vehicle is not flown back
            for i in np.flatnonzero(lost).tolist():
                if i in s.recovering or s.retry_at.get(i, -math.inf) > now:
                    continue
                s.recovering.add(i)
                self.spawn(self.recover(i, plan))

    def lost(self, s: Sortie, now: float) -> None:
        """No vehicle flown heard for long enough: the mission ends, the fleet lost."""
        r = self.roster
        unheard = [float(now - r.heartbeat_t[i]) for i in np.flatnonzero(s.flying).tolist()]
        silent = min(unheard, default=math.inf)
        dead = int((s.flying & r.terminated).sum())
        quiet = int(s.flying.sum()) - dead
        why = f"{quiet} silent, {dead} terminated"
        self.stop(f"fleet lost at {s.t:.1f} s: no vehicle heard for {silent:.1f} s ({why})")

    def retry_bring_ups(self, s: Sortie, plan: BringUp, now: float, linked: BoolArray) -> None:
        """Bring up again, when its backoff is over, each vehicle whose bring-up failed and
        that is heard, not terminated and no operator's."""
        r = self.roster
        down = ~s.flying & linked & ~r.terminated & s.takeovers.free
        for i in np.flatnonzero(down).tolist():
            if r.label(i) not in s.failures or i in s.recovering:
                continue
            if i not in s.retry_at:  # failed at the bring-up: its first retry
                s.bring_up_tries.setdefault(i, 1)
                s.retry_at[i] = now + BRING_UP_BACKOFF
            if s.retry_at[i] > now:
                continue
            s.recovering.add(i)
            self.spawn(self.bring_up_again(i, plan))

    async def bring_up_again(self, i: int, plan: BringUp) -> None:
        """Vehicle `i`, whose bring-up failed, brought up; the next try set if it fails."""
        s, r = self.current(), self.roster
        label = r.label(i)
        tries = s.bring_up_tries[i] = s.bring_up_tries.get(i, 1) + 1
        try:
            await self.pilot.bring_up(i, plan)
        except FlightError as exc:
            wait = min(BRING_UP_BACKOFF * 2.0 ** (tries - 1), BRING_UP_BACKOFF_CAP)
            s.retry_at[i] = self.clock.now() + wait
            s.failures[label] = str(exc)
            self.journal.event(
                f"{label}: bring-up try {tries} failed: {exc}; next try in {wait:g} s"
            )
        else:
            s.flying[i] = True
            del s.failures[label]
            s.retry_at.pop(i, None)
            if s.carry is not None:  # its memory starts where it is, not where it was
                rows = np.arange(r.size) == i
                memory = restart(s.carry.memory, rows, r.poses())
                s.carry = dataclasses.replace(s.carry, memory=memory)
            self.journal.event(f"{label}: up at bring-up try {tries}: joins the network")
        finally:
            s.recovering.discard(i)

    def pause(self) -> None:
        """Every vehicle swarmd flies to HOLD where it is; each rejoins on resume."""
        s = self.current()
        up = s.flying & ~self.roster.terminated & s.takeovers.free
        for i in np.flatnonzero(up).tolist():
            self.spawn(self.journal.attempt(i, self.pilot.hold(i)))
        if s.carry is not None:
            s.carry = s.carry.out_of_network()
        self.journal.event(f"held: {int(up.sum())} vehicles hold where they are until resume")
        self.journal.phase("held")

    def spawn(self, step: Coroutine[Any, Any, None]) -> None:
        """A procedure run beside the loop, cancelled when the mission ends."""
        tasks = self.current().tasks
        task = asyncio.create_task(step)
        tasks.add(task)
        task.add_done_callback(tasks.discard)

    async def recover(self, i: int, plan: BringUp) -> None:
        """Vehicle `i` back to OFFBOARD from whatever mode it is in."""
        s = self.current()
        label = self.roster.label(i)
        self.journal.event(
            f"{label} is in {protocol.mode_name(int(self.roster.custom_mode[i]))}: "
            "flying it back to OFFBOARD"
        )
        try:
            await self.pilot.bring_up(i, plan)
        except FlightError as exc:
            s.retry_at[i] = self.clock.now() + RECOVER_BACKOFF
            text = f"{label}: recovery failed: {exc}; retrying in {RECOVER_BACKOFF:g} s"
            self.journal.event(text)
        finally:
            s.recovering.discard(i)
