"""The end of a mission and its result. Every vehicle still streaming is held in the air, then
landed where it is after hold_s; a signal, a `start` superseding the mission or an MQTT hold
leaves them holding; an MQTT abort flies each back to its launch point to land. The result is
the flight log's trajectory and the metrics, timing and telemetry counts of the mission."""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np

from swarmd.clock import Clock
from swarmd.daemon.flight import Pilot
from swarmd.daemon.flightlog import Recorder, telemetry
from swarmd.daemon.journal import Journal
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.roster import Roster
from swarmd.daemon.settings import LiveResult
from swarmd.daemon.sortie import Sortie
from swarmd.mqtt.payloads import MissionPhase

# Why a mission may end that makes it aborted rather than done.
ABORTED = ("signal", "internal error", "superseded", "not flown")


class Finish:
    """Ends the Sortie it is handed and makes its result."""

    def __init__(
        self,
        clock: Clock,
        roster: Roster,
        pilot: Pilot,
        link: MavlinkLink,
        journal: Journal,
        *,
        hold_s: float,
    ) -> None:
        self.clock = clock
        self.roster = roster
        self.pilot = pilot
        self.link = link
        self.journal = journal
        self.hold_s = hold_s  # mission seconds of hold before landing

    async def end(self, s: Sortie) -> None:
        """Hold everyone in the air, then land them where they are; a signal or an MQTT
        hold leaves them holding; an MQTT abort flies each back to its launch point to land."""
        s.end.set()
        if self.roster.size == 0:
            return
        r, j, pilot = self.roster, self.journal, self.pilot
        up = np.flatnonzero(s.streaming & ~r.terminated).tolist()
        s.streaming[:] = False
        aborted = s.return_home or s.ended.startswith(ABORTED)
        final: MissionPhase = "aborted" if aborted else "done"
        if s.return_home:  # abort: straight back to where each took off, and land there
            j.event(f"mission aborted ({s.ended}): {len(up)} vehicles return and land")
            j.phase("landing")
            await asyncio.gather(*(j.attempt(i, pilot.return_home(i)) for i in up))
            j.event("landed")
            j.phase(final)
            return
        j.event(f"mission ended ({s.ended}): holding {len(up)} vehicles")
        await asyncio.gather(*(j.attempt(i, pilot.hold(i)) for i in up))
        if not s.land:
            j.phase("held" if not aborted else final)
            return
        j.phase("landing")
        await self.clock.sleep(self.hold_s)
        timeout = s.mission.fleet.altitude / 0.5 + 10.0
        await asyncio.gather(*(j.attempt(i, pilot.land(i, timeout)) for i in up))
        j.event("landed")
        j.phase(final)

    def result(self, s: Sortie) -> LiveResult:
        """The mission's trajectory, metrics and events."""
        r = self.roster
        recorder = s.recorder or Recorder(r.size, s.n_pred)
        metrics: dict[str, Any] = {"mission": s.mission.name, "seed": s.mission.seed}
        if s.acc is not None:
            metrics.update(s.acc.result())
        if s.est is not None:
            metrics.update(s.est.result())
        metrics["shared_prey_ticks"] = None  # not observable over MAVLink
        metrics["prey_steals"] = None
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
        errors = s.est.series_array() if s.est is not None else None
        return LiveResult(metrics, recorder.trajectory(errors), s.events)
