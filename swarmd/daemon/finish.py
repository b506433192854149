"""The end of a mission, its verdict and its result. Every vehicle still streaming is held in
the air, then landed where it is after hold_s; a signal, a `start` superseding the mission or an
MQTT hold leaves them holding; an MQTT abort flies each back to its launch point to land. The
result is the flight log's trajectory and the metrics, timing and telemetry counts of the
mission.

The verdict (`verdict`), decided as the mission ends, is `aborted` with its reasons (published
on mission/status, and the first of them is the result's `ended`) when:
- it ended for a reason that is not a success: a signal, an internal error, a `start`
  superseding it, an MQTT abort, not flown (no vehicle could be brought up), or its fleet lost
  (every vehicle flown terminated: the tick; none heard for link_timeout + LOST_GRACE: the
  supervisor);
- it reached its end (its duration, or gathered) with no vehicle flown heard within the link
  timeout: nothing flew to that end;
- it lost its clock: more than half of its guidance periods were skipped (the loop
  resynchronises after a stall rather than fly a burst of ticks: the ticks' mission times have
  gaps), or one stall, the longest gap between two ticks less one dt, was longer than the link
  timeout (the vehicles flew on their last setpoint, and may have left OFFBOARD, that long).
Otherwise it is `done` (`held` when it ended holding on an operator's word). "landed" is said
only of the vehicles whose landing (or return) was acknowledged and that then report the landed
state ON_GROUND in their own telemetry: "landed: 7 of 9; 2 did not report landing: ...", and
"none of the N vehicles reported landing: ..." when none did."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable
from typing import Any

import numpy as np

from swarmd.clock import Timekeeper
from swarmd.core.geometry import FloatArray
from swarmd.daemon import protocol
from swarmd.daemon.flight import FlightError, Pilot
from swarmd.daemon.flightlog import Recorder, ground_stations, survivors, telemetry
from swarmd.daemon.journal import Journal
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.roster import Roster
from swarmd.daemon.settings import LiveResult
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.tick import BODY_HORIZON
from swarmd.mqtt.payloads import MissionPhase

# Why a mission may end that makes it aborted rather than done.
ABORTED = ("signal", "internal error", "superseded", "not flown", "fleet lost", "command abort")
LANDED_WAIT = 3.0  # mission seconds for the landed state of a vehicle whose landing succeeded
ALL_TERMINATED = "fleet lost"  # what the tick says when every vehicle flown is terminated

Verdict = tuple[MissionPhase, tuple[str, ...]]
"""(final phase, why: empty unless aborted)."""


def verdict(
    *,
    ended: str,
    return_home: bool,
    heard: bool,
    t: float,
    times: FloatArray,
    dt: float,
    link_timeout: float,
) -> Verdict:
    """Whether the mission is done or aborted and why (the module's rule): `heard`, whether any
    vehicle flown was heard within the link timeout at the end; `t`, the mission time then;
    `times`, the mission time of every tick flown."""
    reasons: list[str] = []
    if ended == ALL_TERMINATED:
        reasons.append(f"fleet lost at {t:.1f} s: every vehicle flown is terminated")
    elif return_home or ended.startswith(ABORTED):
        reasons.append(ended)
    elif not heard:
        end = "the duration" if ended == "duration" else f"the end ({ended})"
        reasons.append(f"fleet lost at {end}: no vehicle heard")
    # The ticks' own times say what was skipped while the mission flew (a hold stops its
    # clock: no gap), not what the loop skipped before it, bringing the fleet up.
    periods = round(float(times[-1] - times[0]) / dt) + 1 if times.size else 0
    skipped = periods - times.size
    if 2 * skipped > periods:
        reasons.append(f"lost its clock: {skipped} of {periods} periods skipped")
    stall = float(np.max(np.diff(times))) - dt if times.size > 1 else 0.0
    if stall > link_timeout:
        reasons.append(
            f"lost its clock: a stall of {stall:.1f} s (link timeout {link_timeout:g} s)"
        )
    return ("aborted" if reasons else "done"), tuple(reasons)


async def _outcome(step: Awaitable[None]) -> str | None:
    """A procedure's failure, or None if it succeeded."""
    try:
        await step
    except FlightError as exc:
        return str(exc)
    return None


class Finish:
    """Ends the Sortie it is handed and makes its result."""

    def __init__(
        self,
        clock: Timekeeper,
        roster: Roster,
        pilot: Pilot,
        link: MavlinkLink,
        journal: Journal,
        *,
        hold_s: float,
        link_timeout: float,
    ) -> None:
        self.clock = clock
        self.roster = roster
        self.pilot = pilot
        self.link = link
        self.journal = journal
        self.hold_s = hold_s  # mission seconds of hold before landing
        self.link_timeout = link_timeout  # mission seconds unheard: a vehicle out of the network

    async def end(self, s: Sortie) -> None:
        """Hold everyone in the air, then land them where they are; a signal or an MQTT
        hold leaves them holding; an MQTT abort flies each back to its launch point to land.
        The verdict is decided first (who is heard now), told last."""
        s.end.set()
        r, j, pilot = self.roster, self.journal, self.pilot
        final, reasons = s.verdict = self.judge(s)
        s.gone = self.clock.now() - r.position_t > BODY_HORIZON
        if reasons:
            s.ended = reasons[0]
        up = np.flatnonzero(s.streaming & ~r.terminated).tolist()
        s.streaming[:] = False
        if r.size == 0:
            j.phase(final, reasons)
            return
        if s.return_home:  # abort: straight back to where each took off, and land there
            j.event(f"mission aborted ({s.ended}): {len(up)} vehicles return and land")
            j.phase("landing")
            failed = await asyncio.gather(*(_outcome(pilot.return_home(i)) for i in up))
            await self.landed(s, up, failed)
            j.phase(final, reasons)
            return
        j.event(f"mission ended ({s.ended}): holding {len(up)} vehicles")
        await asyncio.gather(*(j.attempt(i, pilot.hold(i)) for i in up))
        if not s.land:  # left holding, on an operator's word: neither done nor aborted
            final = "held" if final == "done" else final
            s.verdict = final, reasons
            j.phase(final, reasons)
            return
        j.phase("landing")
        await self.clock.sleep(self.hold_s)
        timeout = s.mission.fleet.altitude / 0.5 + 10.0
        failed = await asyncio.gather(*(_outcome(pilot.land(i, timeout)) for i in up))
        await self.landed(s, up, failed)
        j.phase(final, reasons)

    def judge(self, s: Sortie) -> Verdict:
        """The mission's verdict, on what is heard now and the ticks it flew."""
        r = self.roster
        heard = s.flying & ~r.terminated & r.linked(self.clock.now(), self.link_timeout)
        times = np.asarray(s.recorder.t if s.recorder is not None else [], dtype=float)
        return verdict(
            ended=s.ended,
            return_home=s.return_home,
            heard=bool(heard.any()),
            t=s.t,
            times=times,
            dt=s.mission.dt,
            link_timeout=self.link_timeout,
        )

    async def landed(self, s: Sortie, up: list[int], failed: list[str | None]) -> None:
        """Who landed, as the vehicles report it: the procedure succeeded and the vehicle's
        own landed state is ON_GROUND (waited for up to LANDED_WAIT: a landing may be seen by
        its height before its landed state comes)."""
        if not up:
            self.journal.event("no vehicle to land")
            return
        r, down, why = self.roster, 0, []
        ok = [i for i, error in zip(up, failed, strict=True) if error is None]
        await self.pilot.until(
            lambda: bool((r.landed[ok] == protocol.ON_GROUND).all()), LANDED_WAIT
        )
        for i, error in zip(up, failed, strict=True):
            if error is None and r.landed[i] == protocol.ON_GROUND:
                down += 1
            else:
                why.append(f"{r.label(i)}: {error or 'no ON_GROUND landed state reported'}")
        s.landed = down
        if not why:
            self.journal.event(f"landed: {down} of {len(up)}")
        elif down == 0:
            self.journal.event(f"none of the {len(up)} vehicles reported landing: {'; '.join(why)}")
        else:
            self.journal.event(
                f"landed: {down} of {len(up)}; {len(why)} did not report landing: {'; '.join(why)}"
            )

    def result(self, s: Sortie) -> LiveResult:
        """The mission's trajectory, metrics and events."""
        r = self.roster
        recorder = s.recorder or Recorder(r.size, s.n_pred)
        metrics: dict[str, Any] = {"mission": s.mission.name, "seed": s.mission.seed}
        if s.acc is not None:
            metrics.update(s.acc.result())
            gone = s.gone if s.gone.size == r.size else np.zeros(r.size, dtype=bool)
            metrics.update(survivors(metrics, r.terminated, gone))
        if s.est is not None:
            metrics.update(s.est.result())
        metrics["shared_prey_ticks"] = None  # not observable over MAVLink
        metrics["prey_steals"] = None
        metrics.update(
            {
                "wall_time_s": s.wall_time(),
                "ended": s.ended or "not started",
                "verdict": s.verdict[0] if s.verdict is not None else "aborted",
                "reasons": list(s.verdict[1]) if s.verdict is not None else ["not started"],
                "landed": s.landed,
                "vehicles_discovered": r.size,
                "vehicles_flown": int(s.flying.sum()),
                "terminated": int(r.terminated.sum()),
                "bring_up_failures": dict(s.failures),
                **s.timing.result(),
                "telemetry": telemetry(self.link.counts, r.counts, s.contacts),
                "ground_stations": ground_stations(self.link.router),
                "events": list(s.events),
            }
        )
        errors = s.est.series_array() if s.est is not None else None
        return LiveResult(metrics, recorder.trajectory(errors), s.events)
