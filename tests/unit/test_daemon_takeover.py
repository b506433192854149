"""Takeovers: a commanded vehicle is held off while an operator has it, and handed back once
in OFFBOARD again; one that stayed in OFFBOARD refused the command and is swarmd's again."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from swarmd.daemon.takeover import HELD_AWAY, HELD_COMMANDED, HELD_NONE, HOLD_GRACE, Takeovers

ON, OFF = np.array([True, True]), np.array([False, True])  # vehicle 0 out of OFFBOARD in OFF


def test_a_vehicle_taken_away_is_held_until_it_is_back_in_offboard() -> None:
    t = Takeovers(2)
    assert t.take(0, 10.0)
    assert not t.take(0, 10.5)  # commanded again: still the operator's, not news
    assert t.update(OFF, 11.0) == []
    assert t.state.tolist() == [HELD_AWAY, HELD_NONE]
    assert t.update(OFF, 100.0) == []  # away as long as it is out of OFFBOARD
    assert t.free.tolist() == [False, True]
    assert t.update(ON, 101.0) == [0]
    assert t.free.tolist() == [True, True]


def test_a_command_the_vehicle_refused_is_no_takeover_after_the_grace() -> None:
    t = Takeovers(2)
    t.take(1, 5.0)
    assert t.update(ON, 5.0 + HOLD_GRACE / 2) == []
    assert t.state[1] == HELD_COMMANDED
    assert t.update(ON, 5.0 + HOLD_GRACE + 0.1) == []  # refused: never taken, nothing handed back
    assert t.state[1] == HELD_NONE


@given(st.lists(st.tuples(st.booleans(), st.booleans()), max_size=30))
def test_only_a_vehicle_an_operator_commanded_is_ever_held(steps: list[tuple[bool, bool]]) -> None:
    t = Takeovers(3)
    commanded = False
    for k, (command, offboard) in enumerate(steps):
        if command:
            t.take(0, float(k))
            commanded = True
        t.update(np.array([offboard, False, True]), float(k))
        assert t.state[1] == HELD_NONE  # out of OFFBOARD on its own (a failsafe): not held
        assert t.state[2] == HELD_NONE
        if not commanded:
            assert t.state[0] == HELD_NONE
