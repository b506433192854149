"""The mission in the air, beside the guidance loop (loop.py): the flight log and the mission's
clock started, then every SUPERVISE_PERIOD any vehicle swarmd flies that is heard again but
not in OFFBOARD (a failsafe chose another mode) flown back there, a failed recovery tried again
after RECOVER_BACKOFF; a hold flies every vehicle to HOLD where it is. An operator's vehicle
(takeover.py) and a terminated one are left alone. Everything it starts ends with the mission."""

from __future__ import annotations

import asyncio
import gc
import math
from collections.abc import Coroutine
from typing import Any

import numpy as np

from swarmd.clock import Clock
from swarmd.core.estimates import memory_ticks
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


class Supervisor:
    """Flies the current Sortie's mission until its end, keeping its vehicles in OFFBOARD."""

    def __init__(
        self,
        clock: Clock,
        roster: Roster,
        pilot: Pilot,
        journal: Journal,
        current: Current,
        *,
        link_timeout: float,
    ) -> None:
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
        """Fly back to OFFBOARD any vehicle that is heard again but not in OFFBOARD."""
        plan = bring_up_plan(s.mission)
        r = self.roster
        while True:
            await self.clock.sleep(SUPERVISE_PERIOD)
            if s.paused:  # held: every vehicle stays in HOLD until `resume`
                continue
            now = self.clock.now()
            linked = r.linked(now, self.link_timeout)
            lost = s.flying & linked & ~r.terminated & (r.custom_mode != protocol.OFFBOARD)
            lost &= s.takeovers.free  # an operator's vehicle is not flown back
            for i in np.flatnonzero(lost).tolist():
                if i in s.recovering or s.retry_at.get(i, -math.inf) > now:
                    continue
                s.recovering.add(i)
                self.spawn(self.recover(i, plan))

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
