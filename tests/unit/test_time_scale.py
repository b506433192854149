"""The simulated clock (swarmd.clock) and the ``--time-scale`` flag."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_autopilot.cli import build_parser, main
from sim_autopilot.fleet import FleetHost
from swarmd.clock import MAX_SCALE, Clock
from swarmd.mission import load_mission

MISSION = Path(__file__).resolve().parents[2] / "missions" / "fig11-spread.json"


class Wall:
    """A wall clock the test moves by hand."""

    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


scales = st.floats(1e-3, MAX_SCALE)


@given(scales, st.floats(-1e6, 1e6), st.lists(st.floats(0, 1e3), max_size=10))
def test_simulated_time_is_scale_times_the_wall_time_since_the_start(
    scale: float, t0: float, steps: list[float]
) -> None:
    wall = Wall(t0)
    clock = Clock(scale, wall=wall)
    assert clock.now() == 0.0
    before = 0.0
    for step in steps:
        wall.t += step
        assert clock.now() == pytest.approx((wall.t - t0) * scale, rel=1e-9, abs=1e-9)
        assert clock.now() >= before
        before = clock.now()


@pytest.mark.parametrize("scale", [0.0, -1.0, MAX_SCALE * 1.0001, math.nan, math.inf])
def test_a_scale_outside_the_range_is_refused(scale: float) -> None:
    with pytest.raises(ValueError, match=r"'scale' of a Clock must be in \(0, 50\]"):
        Clock(scale)
    with pytest.raises(ValueError, match="scale"):
        FleetHost(load_mission(MISSION), ("127.0.0.1", 14540), time_scale=scale)


@pytest.mark.parametrize("scale", [0.5, 1.0, 20.0])
def test_sleep_until_returns_no_earlier_than_its_simulated_time(scale: float) -> None:
    clock = Clock(scale)

    async def sleeps() -> list[tuple[float, float]]:
        out = []
        for t in (0.01 * scale, 0.05 * scale, 0.0, -1.0):  # the last two have already come
            await clock.sleep_until(t)
            out.append((t, clock.now()))
        await clock.sleep(0.02 * scale)
        out.append((out[-1][1] + 0.02 * scale, clock.now()))
        return out

    for target, woke in asyncio.run(sleeps()):
        assert woke >= target


def test_the_host_takes_its_time_from_its_clock() -> None:
    host = FleetHost(load_mission(MISSION), ("127.0.0.1", 14540), time_scale=5.0)
    assert host.clock.scale == 5.0
    assert host.dt == pytest.approx(0.02)  # the physics step is simulated time, not wall time
    assert FleetHost(load_mission(MISSION), ("127.0.0.1", 14540)).clock.scale == 1.0


def test_the_flag_takes_a_scale_and_defaults_to_real_time() -> None:
    parser = build_parser()
    assert parser.parse_args(["--mission", "m.json"]).time_scale == 1.0
    assert parser.parse_args(["--mission", "m.json", "--time-scale", "4"]).time_scale == 4.0
    assert parser.parse_args(["--mission", "m.json", "--time-scale", "50"]).time_scale == 50.0
    assert parser.parse_args(["--mission", "m.json", "--time-scale", "0.25"]).time_scale == 0.25


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        ("0", "must be in (0, 50], got 0"),
        ("-2", "must be in (0, 50], got -2"),
        ("50.5", "must be in (0, 50], got 50.5"),
        ("nan", "must be in (0, 50], got nan"),
        ("inf", "must be in (0, 50], got inf"),
        ("fast", "must be a number > 0, got 'fast'"),
    ],
)
def test_a_bad_time_scale_is_a_usage_error(
    value: str, needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--mission", str(MISSION), "--time-scale", value]) == 2
    err = capsys.readouterr().err
    assert "--time-scale" in err
    assert needle in err
