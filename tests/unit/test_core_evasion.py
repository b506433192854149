"""The straight-line escape of Section V-A, eqs. (19)-(21), with Table 2 reconstructed: for every
predator course and every UAV position, in all four quadrants, the UAV turns away from the
predator's line of approach and never crosses it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmd.core.evasion import approach_angle, escape_heading, escape_reference

finite = {"allow_nan": False, "allow_infinity": False}
EPS_ANGLE = 1e-3


def polar(d: float, a: float) -> np.ndarray:
    return np.array([d * math.cos(a), d * math.sin(a)])


# Quadrants of the UAV's bearing from the predator relative to the predator's course, phi - th_p.
QUADRANTS = {
    "ahead-left": (EPS_ANGLE, math.pi / 2),
    "behind-left": (math.pi / 2, math.pi - EPS_ANGLE),
    "behind-right": (-math.pi + EPS_ANGLE, -math.pi / 2),
    "ahead-right": (-math.pi / 2, -EPS_ANGLE),
}


@pytest.mark.parametrize("quadrant", list(QUADRANTS))
@settings(max_examples=80, deadline=None)
@given(
    th_p=st.floats(-math.pi, math.pi, **finite),
    frac=st.floats(0.0, 1.0, **finite),
    d=st.floats(0.1, 10.0, **finite),
    speed=st.floats(0.05, 5.0, **finite),
    th_c=st.floats(0.05, math.pi / 2, **finite),
)
def test_escape_turns_away_from_the_course_in_every_quadrant(
    quadrant: str, th_p: float, frac: float, d: float, speed: float, th_c: float
) -> None:
    lo, hi = QUADRANTS[quadrant]
    rel = lo + frac * (hi - lo)
    offset = polar(d, th_p + rel)  # UAV - predator
    pred_vel = polar(speed, th_p)
    th_d = float(escape_heading(offset[None, :], pred_vel[None, :], th_c)[0])
    assert -math.pi <= th_d <= math.pi
    # th_d = th_p +/- th_c (eq. 21), modulo 2 pi.
    turn = math.remainder(th_d - th_p, 2.0 * math.pi)
    assert abs(abs(turn) - th_c) < 1e-9
    # The UAV's lateral offset from the predator's course, and the heading's lateral component.
    course = polar(1.0, th_p)
    lateral = course[0] * offset[1] - course[1] * offset[0]
    heading = polar(1.0, th_d)
    heading_lat = course[0] * heading[1] - course[1] * heading[0]
    assert math.copysign(1.0, heading_lat) == math.copysign(1.0, lateral)
    assert quadrant.endswith("left") == (lateral > 0)
    # Along the escape line the lateral offset keeps its sign and grows: the course is never
    # crossed.
    n = np.arange(1.0, 201.0)
    ref, _vel = escape_reference(
        np.repeat(offset[None, :], n.size, 0), np.full(n.size, th_d), n, 0.1, 2.0
    )
    lat_line = course[0] * ref[:, 1] - course[1] * ref[:, 0]
    assert np.all(np.sign(lat_line) == math.copysign(1.0, lateral))
    assert np.all(np.diff(np.abs(lat_line)) >= -1e-12)


def test_table_2_hand_cases() -> None:
    th_c = math.pi / 4
    east = np.array([[1.0, 0.0]])
    cases = {
        (5.0, 1.0): th_c,  # ahead-left: th_p + th_c
        (-5.0, 1.0): th_c,  # behind-left
        (-5.0, -1.0): -th_c,  # behind-right: th_p - th_c
        (5.0, -1.0): -th_c,  # ahead-right
        (5.0, 0.0): th_c,  # on the course: the fixed side
    }
    for (x, y), expected in cases.items():
        got = escape_heading(np.array([[x, y]]), east, th_c)[0]
        assert got == pytest.approx(expected), (x, y)
    # A predator coming from the north-east (heading south-west, th_p = -135 deg).
    sw = np.array([[-1.0, -1.0]])
    # UAV to the south-east of the predator is left of its course.
    got = escape_heading(np.array([[3.0, -3.0]]), sw, th_c)[0]
    assert got == pytest.approx(-3 * math.pi / 4 + th_c)


@settings(max_examples=100, deadline=None)
@given(st.floats(-math.pi, math.pi, **finite), st.floats(0.1, 10.0, **finite))
def test_a_predator_not_yet_seen_moving_is_taken_to_come_straight_at_the_uav(
    phi: float, d: float
) -> None:
    offset = polar(d, phi)
    assert float(approach_angle(np.zeros((1, 2)), offset[None, :])[0]) == pytest.approx(phi)
    th_d = float(escape_heading(offset[None, :], np.zeros((1, 2)), math.pi / 4)[0])
    # Straight at the UAV: the escape is at th_c off the line and moves away from the predator.
    assert math.remainder(th_d - phi, 2 * math.pi) == pytest.approx(math.pi / 4)
    assert float(polar(1.0, th_d) @ offset) > 0.0


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(st.floats(-50, 50, **finite), st.floats(-50, 50, **finite)),
    st.floats(-math.pi, math.pi, **finite),
    st.floats(0.01, 5.0, **finite),
    st.floats(0.01, 1.0, **finite),
)
def test_escape_reference_moves_along_the_line_at_the_speed(
    origin: tuple[float, float], heading: float, speed: float, dt: float
) -> None:
    n = np.arange(0.0, 50.0)
    o = np.repeat(np.array([origin]), n.size, 0)
    ref, vel = escape_reference(o, np.full(n.size, heading), n, dt, speed)
    direction = polar(1.0, heading)
    np.testing.assert_allclose(vel, np.tile(speed * direction, (n.size, 1)), atol=1e-12)
    rel = ref - o
    # On the ray from the origin at the heading ...
    np.testing.assert_allclose(direction[0] * rel[:, 1] - direction[1] * rel[:, 0], 0.0, atol=1e-9)
    assert np.all(rel @ direction >= -1e-12)
    # ... at distance speed * n * dt, i.e. advancing speed * dt per iteration.
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), speed * dt * n, atol=1e-9)
    np.testing.assert_allclose(
        np.diff(ref, axis=0), np.tile(speed * dt * direction, (n.size - 1, 1)), atol=1e-9
    )
    # Integrating the velocity reproduces the reference (eq. 19 and its derivative agree).
    np.testing.assert_allclose(ref[1:], ref[:-1] + dt * vel[:-1], atol=1e-9)


def test_the_printed_case_of_section_v_a_as_printed() -> None:
    """Section V-A, quadrant 1: "theta_p >= theta_np - 180 => theta_d = theta_p + theta_c".
    A predator up-right of the UAV (theta_np in quadrant 1) heading down-left past it."""
    th_c = math.pi / 4
    uav_minus_pred = polar(5.0, math.radians(-135.0))  # theta_np = 45 deg, phi = -135 deg
    for th_p_deg, side in ((-120.0, 1.0), (-135.0, 1.0), (-150.0, -1.0)):
        vel = polar(2.0, math.radians(th_p_deg))[None, :]
        got = float(escape_heading(uav_minus_pred[None, :], vel, th_c, True)[0])
        assert got == pytest.approx(math.remainder(math.radians(th_p_deg) + side * th_c, math.tau))


@settings(max_examples=300, deadline=None)
@given(
    th_p=st.floats(-math.pi, math.pi, **finite),
    phi=st.floats(-math.pi, math.pi, **finite),
    d=st.floats(0.1, 10.0, **finite),
    th_c=st.floats(0.05, math.pi / 2, **finite),
)
def test_the_two_readings_differ_exactly_where_the_raw_angles_do_not_wrap(
    th_p: float, phi: float, d: float, th_c: float
) -> None:
    """The printed reading compares th_p with phi as atan2 gives them; the reconstruction asks
    which side of the course the UAV is on. They pick opposite sides when |th_p - phi| < 180 deg
    (the predator heading roughly at the UAV) and the same side when the difference wraps."""
    raw = th_p - phi
    assume(EPS_ANGLE < abs(raw) < math.pi - EPS_ANGLE or math.pi + EPS_ANGLE < abs(raw))
    offset = polar(d, phi)[None, :]
    vel = polar(1.5, th_p)[None, :]
    away = float(escape_heading(offset, vel, th_c, False)[0])
    printed = float(escape_heading(offset, vel, th_c, True)[0])
    side_away = math.copysign(1.0, math.remainder(away - th_p, math.tau))
    side_printed = math.copysign(1.0, math.remainder(printed - th_p, math.tau))
    if abs(raw) < math.pi:
        assert side_printed == -side_away
    else:
        assert side_printed == side_away
