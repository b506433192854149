"""Operators' takeovers of fleet vehicles: which ones swarmd holds off, and when it has them
back. A vehicle an operator commands through swarmd (router.takeover says which commands do) is
COMMANDED; once its heartbeat shows it out of OFFBOARD it is AWAY. A ground station's setpoint
stream to a vehicle (router.is_setpoint) makes it AWAY at once: the operator flies it. It is
swarmd's again only once the operator has released it: back in OFFBOARD with no foreign
setpoint for QUIET. A commanded vehicle still in OFFBOARD after HOLD_GRACE, and quiet, refused
the command and was never taken. A vehicle taken over MQTT is PINNED: only an MQTT release
frees it.

QUIET is 2 s: MAVSDK streams at 20 Hz and PX4 needs at least 2 Hz to stay in OFFBOARD, so a
live stream is never quiet that long (four 2 Hz setpoints lost in a row); and PX4's offboard
loss timeout (COM_OF_LOSS_T, 1 s by default) is shorter, so a vehicle whose operator's stream
died in OFFBOARD fails out of OFFBOARD before it could be counted as released. While a foreign
stream is on (`streamed`), swarmd sends that vehicle no setpoint at all (loop.py): PX4 flies
the newest setpoint of any sender, so two streams fight."""

from __future__ import annotations

import numpy as np

from swarmd.core.geometry import BoolArray

HELD_NONE, HELD_COMMANDED, HELD_AWAY, HELD_PINNED = 0, 1, 2, 3
HOLD_GRACE = 3.0  # mission seconds a commanded vehicle may stay in OFFBOARD (command refused)
QUIET = 2.0  # mission seconds with no foreign setpoint before a stream counts as ended


class Takeovers:
    """Per fleet index: HELD_*, when the operator's command came and their newest setpoint."""

    def __init__(self, n: int) -> None:
        self.state = np.zeros(n, dtype=np.int64)
        self.at = np.zeros(n)
        self.streamed_at = np.full(n, -np.inf)

    def take(self, i: int, now: float) -> bool:
        """An operator commanded vehicle i; whether it was swarmd's until now."""
        was_free = bool(self.state[i] == HELD_NONE)
        if self.state[i] in (HELD_NONE, HELD_COMMANDED):  # one away or pinned stays so
            self.state[i] = HELD_COMMANDED
            self.at[i] = now
        return was_free

    def stream(self, i: int, now: float, *, hold: bool = True) -> bool:
        """A ground station sent vehicle i a setpoint; whether it was swarmd's until now and
        is taken now (`hold`: once the mission flies; before, it is only not streamed to)."""
        self.streamed_at[i] = now
        if not hold or self.state[i] not in (HELD_NONE, HELD_COMMANDED):
            return False
        was_free = bool(self.state[i] == HELD_NONE)
        self.state[i] = HELD_AWAY
        return was_free

    def pin(self, i: int) -> bool:
        """Held over MQTT until `release`; whether it was not pinned before."""
        was = bool(self.state[i] == HELD_PINNED)
        self.state[i] = HELD_PINNED
        return not was

    def release(self, i: int) -> bool:
        """Released over MQTT: swarmd's again; whether it was held."""
        was_held = bool(self.state[i] != HELD_NONE)
        self.state[i] = HELD_NONE
        return was_held

    def streamed(self, now: float) -> BoolArray:
        """The vehicles a ground station streams setpoints to (one within QUIET)."""
        out: BoolArray = now - self.streamed_at <= QUIET
        return out

    def update(self, offboard: BoolArray, now: float) -> list[int]:
        """Follow the vehicles' modes and the foreign streams; the indices handed back."""
        s = self.state
        quiet = ~self.streamed(now)
        s[(s == HELD_COMMANDED) & ~offboard] = HELD_AWAY
        refused = (s == HELD_COMMANDED) & offboard & quiet & (now - self.at > HOLD_GRACE)
        back = (s == HELD_AWAY) & offboard & quiet
        s[refused | back] = HELD_NONE
        return [int(i) for i in np.flatnonzero(back)]

    @property
    def free(self) -> BoolArray:
        """The vehicles no operator holds."""
        out: BoolArray = self.state == HELD_NONE
        return out
