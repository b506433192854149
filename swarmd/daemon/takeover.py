"""Operators' takeovers of fleet vehicles: which ones swarmd holds off, and when it has them
back. A vehicle an operator commands through swarmd (router.takeover says which commands do) is
COMMANDED; once its heartbeat shows it out of OFFBOARD it is AWAY; once back in OFFBOARD (the
operator handing it back) it is swarmd's again. A commanded vehicle still in OFFBOARD after
HOLD_GRACE refused the command and was never taken."""

from __future__ import annotations

import numpy as np

from swarmd.core.geometry import BoolArray

HELD_NONE, HELD_COMMANDED, HELD_AWAY = 0, 1, 2
HOLD_GRACE = 3.0  # mission seconds a commanded vehicle may stay in OFFBOARD (command refused)


class Takeovers:
    """Per fleet index: HELD_* and when the operator's command came."""

    def __init__(self, n: int) -> None:
        self.state = np.zeros(n, dtype=np.int64)
        self.at = np.zeros(n)

    def take(self, i: int, now: float) -> bool:
        """An operator commanded vehicle i; whether it was swarmd's until now."""
        was_free = bool(self.state[i] == HELD_NONE)
        self.state[i] = HELD_COMMANDED
        self.at[i] = now
        return was_free

    def update(self, offboard: BoolArray, now: float) -> list[int]:
        """Follow the vehicles' modes; the indices handed back to the swarm."""
        s = self.state
        s[(s == HELD_COMMANDED) & ~offboard] = HELD_AWAY
        refused = (s == HELD_COMMANDED) & offboard & (now - self.at > HOLD_GRACE)
        back = (s == HELD_AWAY) & offboard
        s[refused | back] = HELD_NONE
        return [int(i) for i in np.flatnonzero(back)]

    @property
    def free(self) -> BoolArray:
        """The vehicles no operator holds."""
        out: BoolArray = self.state == HELD_NONE
        return out
