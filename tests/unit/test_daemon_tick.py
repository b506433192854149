"""The live tick alone (no I/O): a vehicle out of the network is still a body in the air, kept
in the separation of those flying while its telemetry says where it is."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from swarmd.daemon import tick as tick_module
from swarmd.daemon.contacts import Picture
from swarmd.daemon.tick import BODY_HORIZON, ON_GROUND, RECKON_CAP, Carry, Snapshot, Tick
from swarmd.mission import Mission, mission_from_data, world_params
from tests.fakes import Harness
from tests.integration.small import small_mission, small_mission_data

MISSION = small_mission("tick", 60.0)
PARAMS = world_params(MISSION)
R = PARAMS.spacing.r  # 4 m
TARGET = np.array([200.0, 0.0])


def tick() -> Tick:
    return Tick(PARAMS, MISSION.fleet.altitude, MISSION.duration, MISSION.dt)


def picture(n: int) -> Picture:
    return Picture(
        np.zeros((0, 2)), np.zeros(0, dtype=bool), np.zeros(0), TARGET.copy(), False,
        np.zeros((n, 1, 2)), np.zeros((n, 1), dtype=bool),
    )  # fmt: skip


def snapshot(
    t: float,
    pose: np.ndarray,
    fresh: np.ndarray,
    velocity: np.ndarray | None = None,
    pose_age: np.ndarray | None = None,
) -> Snapshot:
    n = pose.shape[0]
    yes = np.ones(n, dtype=bool)
    return Snapshot(
        t=t,
        elapsed=MISSION.dt,
        pose=pose,
        rel_alt=np.full(n, MISSION.fleet.altitude),
        fresh=fresh,
        offboard=yes,
        terminated=~yes,
        free=yes,
        flying=yes,
        picture=picture(n),
        velocity=np.zeros((n, 2)) if velocity is None else velocity,
        pose_age=np.zeros(n) if pose_age is None else pose_age,
    )


def fly_toward(stale_at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vehicle 0 at the origin heading east to the target; vehicle 1 flew with it, then its
    telemetry went stale with its last pose at `stale_at`. Vehicle 0's combined velocity (eq.
    18) and forward setpoint at the tick after."""
    pose = np.array([[0.0, 0.0, 0.0], [R, 3.0, 0.0]])
    both = np.ones(2, dtype=bool)
    t = tick()
    _, carry = t(snapshot(0.0, pose, both), Carry.initial(pose, 0, TARGET))
    pose2 = pose.copy()
    pose2[1, :2] = stale_at
    stale = snapshot(0.1, pose2, np.array([True, False]), pose_age=np.array([0.0, 0.5]))
    out, carry = t(stale, carry)
    assert out.active.tolist() == [True, False]
    return carry.memory.v_prev[0], out.setpoints.forward


def test_a_stale_vehicle_ahead_pushes_its_neighbour_away() -> None:
    """Out of the network with its telemetry stale, a vehicle within r/2 ahead still repels the
    one flying at it (before, the neighbour's command was as if it were not there)."""
    ahead = np.array([0.5 * R, 0.0])  # within r/2, straight ahead of vehicle 0
    v_near, fwd_near = fly_toward(ahead)
    v_gone, fwd_gone = fly_toward(np.array([100.0, 100.0]))  # far: nobody to avoid
    to_body = ahead / np.linalg.norm(ahead)
    assert v_gone @ to_body > 0.0  # without the body, vehicle 0 flies at it
    assert v_near @ to_body < 0.0  # with it, away
    assert fwd_near[0] < fwd_gone[0]


def stale_tick(
    last: np.ndarray, velocity: np.ndarray, age: float, **overrides: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Vehicle 0 at the origin flying east; vehicle 1 out of the network, its newest position
    `last`, `age` seconds old, reported with `velocity`. Vehicle 0's combined velocity and
    which vehicles the tick kept as bodies."""
    pose = np.array([[0.0, 0.0, 0.0], [last[0], last[1], 0.0]])
    vel = np.array([[2.0, 0.0], velocity])
    s = snapshot(0.0, pose, np.array([True, False]), vel, np.array([0.0, age]))
    for name, value in overrides.items():
        s = dataclasses.replace(s, **{name: value})
    out, carry = tick()(s, Carry.initial(pose, 0, TARGET))
    return carry.memory.v_prev[0], out.bodies


def test_a_body_is_where_its_last_velocity_took_it() -> None:
    """Last heard 0.8 s ago beyond r, closing at 3 m/s: 2.4 m on, it is now at r/2 ahead of
    vehicle 0, which is pushed back; where it was last heard it would not be."""
    last, closing = np.array([0.5 * R + 2.4, 0.0]), np.array([-3.0, 0.0])
    assert last[0] > R
    v, body = stale_tick(last, closing, 0.8)
    assert body.tolist() == [False, True]
    assert v[0] < 0.0
    v_still, _ = stale_tick(last, np.zeros(2), 0.8)  # not moving: beyond r, nothing to avoid
    assert v_still[0] > 0.0


def test_dead_reckoning_is_capped() -> None:
    """Moved on for at most RECKON_CAP: a body last heard 4 s ago 2 m beyond r, closing at
    1.25 m/s, is taken 1.25 m on (still beyond r), not 5 m (1 m from vehicle 0)."""
    assert RECKON_CAP == 1.0
    assert BODY_HORIZON >= 4.0
    v, body = stale_tick(np.array([R + 2.0, 0.0]), np.array([-1.25, 0.0]), 4.0)
    assert body.tolist() == [False, True]
    assert v[0] > 0.0


def test_who_is_no_longer_a_body() -> None:
    """Heard too long ago (presumed gone), terminated, on the ground: not avoided. Fresh but
    out of the network (an operator's, a lost heartbeat), or in the air and never brought up
    (a bring-up still being tried, hovering where it took off): avoided. Under 20 % loss a
    vehicle whose bring-up was retried hovered unseen while the fleet flew through its spot
    (0.25 m apart once it joined)."""
    ahead, still = np.array([0.5 * R, 0.0]), np.zeros(2)
    gone, body = stale_tick(ahead, still, BODY_HORIZON + 0.1)
    assert body.tolist() == [False, False]
    assert gone[0] > 0.0
    two = np.ones(2, dtype=bool)
    for override in (
        {"terminated": np.array([False, True])},
        {"rel_alt": np.array([MISSION.fleet.altitude, ON_GROUND / 2])},
    ):
        v, body = stale_tick(ahead, still, 0.2, **override)
        assert body.tolist() == [False, False], override
        assert v[0] > 0.0
    v, body = stale_tick(ahead, still, 0.2, flying=np.array([True, False]))
    assert body.tolist() == [False, True]
    assert v[0] < 0.0
    v, body = stale_tick(ahead, still, 0.0, free=np.array([True, False]), fresh=two)
    assert body.tolist() == [False, True]
    assert v[0] < 0.0


def column_mission() -> Mission:
    """Two vehicles 6 m apart in a column heading east, the target far ahead of both."""
    data = small_mission_data("column", 60.0, count=2)
    data["fleet"]["layout"] = {"kind": "grid", "center": [0, 0], "spacing": 6, "heading_deg": 0}
    data["target"] = {"position": [200, 0]}
    return mission_from_data(data)


def closest_after_silence(harness: type[Harness], monkeypatch: pytest.MonkeyPatch) -> float:
    """The leading vehicle's telemetry stops (its downlink lost: it still flies what it is
    sent, zero velocity once out of the network) while the one behind flies on to the target:
    the closest the two come in the 7 s after."""
    seen: dict[str, float] = {}

    async def script(h: Harness) -> None:
        await h.sleep(1.0)
        talk = h.fleet._telemetry  # the fake's one telemetry burst, silenced
        monkeypatch.setattr(h.fleet, "_telemetry", lambda v: [] if v.sysid == 2 else talk(v))
        closest = math.inf
        for _ in range(140):
            a, b = h.fleet.vehicle(1), h.fleet.vehicle(2)
            closest = min(closest, math.hypot(a.x - b.x, a.y - b.y))
            await h.sleep(0.05)
        seen["closest"] = closest

    harness(column_mission()).fly(script)
    return seen["closest"]


def test_a_vehicle_whose_telemetry_stops_is_not_flown_into(
    daemon_harness: type[Harness], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Live, on the in-memory fleet: kept as a body, the silent vehicle is never within r/2 of
    the one closing in on it; with no bodies (the horizon at -1 s), it is flown into."""
    assert closest_after_silence(daemon_harness, monkeypatch) >= R / 2
    monkeypatch.setattr(tick_module, "BODY_HORIZON", -1.0)
    assert closest_after_silence(daemon_harness, monkeypatch) < R / 2


# When the survivors are on the target ------------------------------------------------------


def at_target(flying1: bool, age1: float) -> str | None:
    """Vehicle 0 in the network on the target; vehicle 1 out of it, brought up or not, last
    heard `age1` s ago. Why the mission ends at the tick (None: it goes on)."""
    pose = np.array([[TARGET[0], TARGET[1], 0.0], [TARGET[0] - R, TARGET[1], 0.0]])
    snap = dataclasses.replace(
        snapshot(1.0, pose, np.array([True, False]), pose_age=np.array([0.0, age1])),
        flying=np.array([True, flying1]),
    )
    out, _ = tick()(snap, Carry.initial(pose, 0, TARGET))
    return out.end


def test_a_vehicle_still_heard_but_not_yet_up_keeps_the_mission_from_gathering() -> None:
    """Under loss, 8 of 9 vehicles sat on the ground retrying their bring-up while the one
    that flew reached the target: 'gathered on the target' said for 1 of 9."""
    assert at_target(flying1=False, age1=0.2) is None
    assert at_target(flying1=True, age1=0.2) is None  # away on a lost link: not yet either


def test_a_vehicle_silent_past_the_body_horizon_no_longer_holds_the_gathering() -> None:
    """A vehicle whose process died is gone once nothing was heard of it for BODY_HORIZON:
    the others gathered; waiting for it ran the mission to its duration."""
    assert at_target(flying1=True, age1=BODY_HORIZON + 0.5) == "gathered on the target"
    assert at_target(flying1=False, age1=math.inf) == "gathered on the target"
