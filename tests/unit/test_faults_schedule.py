"""The link-fault schedule (sim_autopilot.faults): which links are silent at a mission time."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from sim_autopilot.faults import Silence, schedule, silent
from swarmd.mission import mission_from_data

times = st.floats(0, 1000, allow_nan=False)


@st.composite
def windows(draw: st.DrawFn) -> Silence:
    start = draw(times)
    length = draw(st.one_of(st.just(math.inf), st.floats(1e-3, 500)))
    return Silence(draw(st.integers(0, 9)), start, start + length)


plans = st.lists(windows(), max_size=8)


@given(plans)
def test_nothing_is_silent_before_the_mission_starts(faults: list[Silence]) -> None:
    assert silent(faults, None) == frozenset()


@given(plans, times)
def test_only_a_scheduled_vehicle_falls_silent(faults: list[Silence], t: float) -> None:
    assert silent(faults, t) <= {f.vehicle for f in faults}
    assert silent([], t) == frozenset()


@given(plans, plans, times)
def test_the_silence_of_two_plans_is_the_union_of_their_silences(
    a: list[Silence], b: list[Silence], t: float
) -> None:
    assert silent(a + b, t) == silent(a, t) | silent(b, t)
    assert silent(b + a, t) == silent(a + b, t)


@given(windows(), times)
def test_a_window_is_half_open(fault: Silence, t: float) -> None:
    assert silent([fault], fault.start) == {fault.vehicle}
    assert silent([fault], fault.end) == frozenset()
    expected = {fault.vehicle} if fault.start <= t < fault.end else set()
    assert silent([fault], t) == expected


@given(windows(), times)
def test_a_link_that_never_comes_back_stays_silent(fault: Silence, later: float) -> None:
    forever = Silence(fault.vehicle, fault.start, math.inf)
    assert silent([forever], fault.start + later) == {fault.vehicle}


def test_the_schedule_of_a_mission_keeps_its_order_and_makes_null_infinite() -> None:
    m = mission_from_data(
        {
            "name": "faults",
            "fleet": {"count": 4, "layout": {"kind": "grid", "center": [0, 0], "spacing": 4}},
            "faults": [
                {"kind": "link_silence", "vehicle": 3, "start_s": 5, "end_s": 8.5},
                {"kind": "link_silence", "vehicle": 1, "start_s": 0, "end_s": None},
            ],
        }
    )
    assert schedule(m) == (Silence(3, 5.0, 8.5), Silence(1, 0.0, math.inf))
    assert silent(schedule(m), 0.0) == {1}
    assert silent(schedule(m), 6.0) == {1, 3}
    assert silent(schedule(m), 8.5) == {1}
