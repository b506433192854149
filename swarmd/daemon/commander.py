"""The MAVLink command protocol: COMMAND_LONG, then wait for its COMMAND_ACK; resend with the
confirmation field counted up when no ack comes (MAVSDK's defaults: 0.5 s, 3 tries); keep
waiting while the vehicle answers IN_PROGRESS. Ack timeouts are wall-clock (a link's round trip
is not simulated time)."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from swarmd import mavlink as mav
from swarmd.daemon import protocol
from swarmd.daemon.protocol import Command

ACK_TIMEOUT = 0.5  # wall seconds per try
TRIES = 3
IN_FLIGHT = 32  # commands awaiting their ack at once, fleet-wide: a fleet's bring-up is a
# burst of hundreds of commands, and acks lost in a burst cost a whole timeout each
NO_ACK = -1  # the result of a command that was never acknowledged


def result_name(result: int) -> str:
    """'ACCEPTED', 'DENIED', ... or 'no ack'."""
    if result == NO_ACK:
        return "no ack"
    return mav.enum_name("MAV_RESULT", result).removeprefix("MAV_RESULT_")


class Commander:
    """Sends commands to fleet vehicles and matches their acks (one outstanding per vehicle
    and command id, as the protocol allows)."""

    def __init__(self, send: Callable[[int, mav.Message], None], sysid_of: Callable[[int], int]):
        self._send = send
        self._sysid_of = sysid_of
        self._waiting: dict[tuple[int, int], asyncio.Queue[int]] = {}
        self._slots = asyncio.Semaphore(IN_FLIGHT)

    def on_ack(self, index: int, command: int, result: int) -> None:
        """Roster hook: an ack from fleet vehicle `index`."""
        queue = self._waiting.get((index, command))
        if queue is not None:
            queue.put_nowait(result)

    async def run(self, index: int, cmd: Command) -> int:
        """Send `cmd` to vehicle `index` until acknowledged; the MAV_RESULT, or NO_ACK."""
        async with self._slots:
            return await self._run(index, cmd)

    async def _run(self, index: int, cmd: Command) -> int:
        key = (index, cmd.command)
        queue: asyncio.Queue[int] = asyncio.Queue()
        self._waiting[key] = queue
        try:
            for attempt in range(TRIES):
                self._send(index, protocol.command_long(cmd, self._sysid_of(index), attempt))
                while True:
                    try:
                        result = await asyncio.wait_for(queue.get(), ACK_TIMEOUT)
                    except TimeoutError:
                        break
                    if result != protocol.RESULT_IN_PROGRESS:
                        return result
            return NO_ACK
        finally:
            if self._waiting.get(key) is queue:
                del self._waiting[key]
