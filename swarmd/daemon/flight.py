"""Flight procedures for one vehicle, as a ground station flies them: bring-up (telemetry
rates, arm, take off, setpoint stream, OFFBOARD), each step checked by its ack and then by the
vehicle's own telemetry (heartbeat mode and armed flag, altitude), retried when the vehicle
says "not now", failed with a reason naming the vehicle and the step otherwise."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from dataclasses import dataclass

from swarmd import mavlink as mav
from swarmd.clock import Timekeeper
from swarmd.daemon import protocol
from swarmd.daemon.commander import Commander, result_name
from swarmd.daemon.protocol import Command
from swarmd.daemon.roster import Roster

log = logging.getLogger(__name__)

GLOBAL_POSITION_INT = mav.msg_id("GLOBAL_POSITION_INT")
ATTITUDE = mav.msg_id("ATTITUDE")
EXTENDED_SYS_STATE = mav.msg_id("EXTENDED_SYS_STATE")
EXTENDED_SYS_STATE_HZ = 2.0
REJECTED_RETRIES = 5  # TEMPORARILY_REJECTED answers tolerated before giving up
RETRY_PAUSE = 0.5  # mission seconds between them
ALTITUDE_TOLERANCE = 0.5  # m below the mission altitude that counts as reached
CLIMB_RATE_FLOOR = 0.5  # m/s: the slowest climb the takeoff timeout allows for
POLL = 0.02  # wall seconds between checks of the vehicle's telemetry


class FlightError(Exception):
    """A procedure step that failed, with the reason as its message."""


class Watch:
    """Every pending wait on the vehicles' telemetry, checked by one loop every POLL wall
    seconds: a bring-up of 1,000 vehicles, each polling on its own, woke the event loop 50,000
    times a second and starved the very telemetry it waited for (the mission never started).
    A wait is answered True once its check holds, False once its mission-time budget is spent;
    a check that raises hands its exception to its waiter."""

    def __init__(self, clock: Timekeeper) -> None:
        self.clock = clock
        self._pending: list[tuple[Callable[[], bool], float, asyncio.Future[bool]]] = []
        self._task: asyncio.Task[None] | None = None

    async def until(self, check: Callable[[], bool], timeout: float) -> bool:
        """Wait up to `timeout` mission seconds for `check()`."""
        if check():
            return True
        answer: asyncio.Future[bool] = asyncio.get_running_loop().create_future()
        self._pending.append((check, self.clock.now() + timeout, answer))
        if self._task is None or self._task.done():
            self._task = asyncio.create_task(self._run())
        return await answer

    async def _run(self) -> None:
        while self._pending:
            await asyncio.sleep(POLL)
            now, kept = self.clock.now(), []
            for check, end, answer in self._pending:
                if answer.done():  # its waiter was cancelled
                    continue
                try:
                    held = check()
                except Exception as exc:  # the waiter's to handle, not the loop's
                    answer.set_exception(exc)
                    continue
                if held or now >= end:
                    answer.set_result(held)
                else:
                    kept.append((check, end, answer))
            self._pending = kept


@dataclass(frozen=True, slots=True)
class BringUp:
    """What bring-up needs to know: the telemetry rate, the altitude, the setpoint period."""

    telemetry_hz: float
    altitude: float  # m above home
    setpoint_period: float  # mission seconds between setpoints


class Pilot:
    """Flies procedures on fleet vehicles through a Commander, watching the Roster."""

    def __init__(
        self,
        roster: Roster,
        commander: Commander,
        clock: Timekeeper,
        start_stream: Callable[[int], None],
    ) -> None:
        self.roster = roster
        self.commander = commander
        self.clock = clock
        self.start_stream = start_stream
        self.watch = Watch(clock)

    async def until(self, check: Callable[[], bool], timeout: float) -> bool:
        """Wait up to `timeout` mission seconds for `check()` (one Watch for every vehicle)."""
        return await self.watch.until(check, timeout)

    async def command(self, index: int, cmd: Command) -> None:
        """Run `cmd` until ACCEPTED, retrying a TEMPORARILY_REJECTED a few times."""
        for _ in range(REJECTED_RETRIES):
            result = await self.commander.run(index, cmd)
            if result == protocol.RESULT_ACCEPTED:
                return
            if result != protocol.RESULT_TEMPORARILY_REJECTED:
                break
            await self.clock.sleep(RETRY_PAUSE)
        raise FlightError(f"{cmd.label}: {result_name(result)}")

    async def bring_up(self, index: int, how: BringUp) -> None:
        """From wherever the vehicle is (on the ground, hovering in a failsafe mode, already
        in OFFBOARD) to OFFBOARD at the mission altitude with setpoints streaming."""
        r = self.roster
        for msgid, hz in (
            (GLOBAL_POSITION_INT, how.telemetry_hz),
            (ATTITUDE, how.telemetry_hz),
            (EXTENDED_SYS_STATE, EXTENDED_SYS_STATE_HZ),
        ):
            try:
                await self.command(index, protocol.message_interval(msgid, hz))
            except FlightError as exc:  # the default rates may still do
                log.warning("%s: %s; keeping its default rate", r.label(index), exc)
        if not await self.until(lambda: bool(r.has_pose()[index]), 5.0):
            raise FlightError("no GLOBAL_POSITION_INT and ATTITUDE telemetry")
        if r.terminated[index]:
            raise FlightError("flight terminated")
        if not r.armed[index]:
            await self.command(index, protocol.arm())
            if not await self.until(lambda: bool(r.armed[index]), 2.0):
                raise FlightError("ARM acknowledged but the heartbeat never showed armed")
        target = how.altitude - ALTITUDE_TOLERANCE
        if r.rel_alt[index] < target:
            home_amsl = float(r.amsl[index] - r.rel_alt[index])
            await self.command(index, protocol.takeoff(home_amsl + how.altitude))
            climb = how.altitude / CLIMB_RATE_FLOOR + 10.0
            up = await self.until(
                lambda: bool(r.rel_alt[index] >= target or r.terminated[index]), climb
            )
            if r.terminated[index]:
                raise FlightError("flight terminated")
            if not up:
                raise FlightError(f"did not reach {how.altitude:g} m within {climb:.0f} s")
        self.start_stream(index)
        await self.clock.sleep(3.0 * how.setpoint_period)  # PX4 wants the stream first
        if r.custom_mode[index] != protocol.OFFBOARD:
            await self.command(index, protocol.set_mode(protocol.OFFBOARD))
            if not await self.until(lambda: r.custom_mode[index] == protocol.OFFBOARD, 2.0):
                raise FlightError("OFFBOARD acknowledged but the heartbeat never showed it")

    async def return_home(self, index: int, timeout: float = 300.0) -> None:
        """Return to launch (the vehicle flies home and lands) and wait for the touchdown."""
        r = self.roster
        await self.command(index, protocol.return_to_launch())
        if not await self.until(lambda: bool(r.landed[index] == protocol.ON_GROUND), timeout):
            raise FlightError(f"not home and landed {timeout:.0f} s after RETURN_TO_LAUNCH")

    async def hold(self, index: int) -> None:
        """HOLD where it is, until the heartbeat shows it (what comes next reads the mode)."""
        r = self.roster
        await self.command(index, protocol.set_mode(protocol.HOLD))
        if not await self.until(lambda: r.custom_mode[index] == protocol.HOLD, 2.0):
            raise FlightError("HOLD acknowledged but the heartbeat never showed it")

    async def land(self, index: int, timeout: float) -> None:
        """Land and wait for the touchdown (landed state ON_GROUND, or no height left)."""
        r = self.roster
        await self.command(index, protocol.land())

        def down() -> bool:
            return bool(r.landed[index] == protocol.ON_GROUND or r.rel_alt[index] <= 0.1)

        if not await self.until(down, timeout):
            raise FlightError(f"still {r.rel_alt[index]:.1f} m up {timeout:.0f} s after LAND")
