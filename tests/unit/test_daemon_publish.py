"""The publisher spreads the vehicles' states over the ticks: each vehicle once a period, no
tick publishing more than its share (all 1,000 at once were a late tick every second)."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from swarmd.daemon.publish import due


@given(st.integers(0, 3000), st.integers(1, 50), st.integers(0, 10_000))
def test_each_vehicle_once_a_period_and_no_tick_more_than_its_share(
    n: int, slots: int, start: int
) -> None:
    published = [i for k in range(start, start + slots) for i in due(n, k, slots)]
    assert sorted(published) == list(range(n))
    assert all(len(due(n, k, slots)) <= math.ceil(n / slots) for k in range(start, start + slots))
