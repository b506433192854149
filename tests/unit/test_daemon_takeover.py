"""Takeovers: a commanded vehicle is held off while an operator has it, and handed back once
in OFFBOARD again with no foreign setpoint stream for QUIET; one that stayed in OFFBOARD
refused the command and is swarmd's again; a foreign stream takes a vehicle over; one taken
over MQTT is held until released there."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from swarmd.daemon.takeover import (
    HELD_AWAY,
    HELD_COMMANDED,
    HELD_NONE,
    HELD_PINNED,
    HOLD_GRACE,
    QUIET,
    Takeovers,
)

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


def test_an_operators_offboard_stream_is_no_hand_back_until_it_has_been_quiet() -> None:
    # Taken over (out of OFFBOARD), then the operator's own offboard control: setpoints, then
    # OFFBOARD. Back in OFFBOARD under a foreign stream is the operator flying it, not swarmd.
    t = Takeovers(2)
    t.take(0, 10.0)
    t.update(OFF, 10.1)
    for k in range(40):
        t.stream(0, 11.0 + 0.05 * k)
        assert t.update(ON, 11.0 + 0.05 * k) == []
    last = 11.0 + 0.05 * 39
    assert t.streamed(last + QUIET).tolist() == [True, False]
    assert t.update(ON, last + QUIET) == []
    assert t.free.tolist() == [False, True]
    assert t.streamed(last + QUIET + 0.01).tolist() == [False, False]
    assert t.update(ON, last + QUIET + 0.01) == [0]  # OFFBOARD, and the stream quiet: released
    assert t.free.all()


def test_a_foreign_stream_takes_a_free_vehicle_over_at_once() -> None:
    t = Takeovers(2)
    assert t.stream(1, 5.0)
    assert not t.stream(1, 5.05)  # the same stream: not news
    assert t.update(ON, 5.1) == []  # in OFFBOARD, but flown by the operator's setpoints
    assert t.free.tolist() == [True, False]
    assert t.update(ON, 5.05 + HOLD_GRACE + QUIET + 1.0) == [1]


def test_a_command_refused_under_a_foreign_stream_is_still_the_operators() -> None:
    t = Takeovers(1)
    t.take(0, 0.0)
    for k in range(100):  # never left OFFBOARD, but streamed to all along
        t.stream(0, 0.1 * k)
        t.update(ON[:1], 0.1 * k)
    assert not t.free[0]


def test_a_vehicle_pinned_over_mqtt_is_held_until_released() -> None:
    t = Takeovers(2)
    assert t.pin(0)
    assert not t.pin(0)
    for now in (1.0, 100.0):
        assert t.update(ON, now) == []  # OFFBOARD and quiet: still held, as it was pinned
    assert t.state[0] == HELD_PINNED
    t.take(0, 101.0)  # a ground station's command leaves it pinned
    t.stream(0, 102.0)
    assert t.update(OFF, 103.0) == []
    assert t.state[0] == HELD_PINNED
    assert t.release(0)
    assert t.free.all()
    assert not t.release(0)
