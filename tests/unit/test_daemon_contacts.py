"""The daemon's Contacts: which ADSB_VEHICLE traffic is a predator or the target, which report
wins, and the picture brought to a tick's time. Positions are put on the wire through
sim_autopilot's frames (an independent geodetic conversion), velocities as ADS-B carries them:
cm/s and centidegrees clockwise from north."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sim_autopilot import perception
from sim_autopilot.frames import Origin, geodetic
from swarmd import mavlink as mav
from swarmd.daemon.contacts import (
    ICAO_PREDATOR,
    ICAO_TARGET,
    JITTER_S,
    REPORT_ERROR_M,
    Contacts,
    speed_bound,
)
from swarmd.daemon.roster import Roster
from swarmd.geodesy import Geodesy, heading_of

ORIGIN = Origin(47.397742, 8.545594, 488.0)
GEO = Geodesy(ORIGIN.lat, ORIGIN.lon, ORIGIN.alt)
N_PRED = 3
PRIOR = np.array([50.0, -20.0])
TIMEOUT = 2.0
ALL_FLAGS = perception.FLAGS  # coords, altitude, heading, velocity, callsign valid
COORDS_ONLY = 1


def contacts() -> Contacts:
    return Contacts(N_PRED, PRIOR, GEO, timeout=TIMEOUT)


def report(
    c: Contacts,
    icao: int,
    x: float,
    y: float,
    now: float,
    alt: float = 30.0,
    heading_cdeg: int = 0,
    speed_cms: int = 0,
    flags: int = ALL_FLAGS,
    vehicle: int = -1,
) -> bool:
    """An ADSB_VEHICLE at world (x, y), its lat/lon from sim_autopilot's frames."""
    lat, lon, _ = geodetic(ORIGIN, x, y, alt)
    return c.report(
        icao,
        flags,
        round(lat * 1e7),
        round(lon * 1e7),
        heading_cdeg,
        speed_cms,
        now,
        vehicle,
    )


def velocity(heading_cdeg: int, speed_cms: int) -> tuple[float, float]:
    """World (east, north) velocity of an ADS-B track: the track is a NED yaw."""
    h = heading_of(math.radians(heading_cdeg / 100.0))
    speed = speed_cms / 100.0
    return speed * math.cos(h), speed * math.sin(h)


@pytest.mark.parametrize(
    ("icao", "row"),
    [(ICAO_PREDATOR, 0), (ICAO_PREDATOR + 1, 1), (ICAO_PREDATOR + N_PRED - 1, N_PRED - 1),
     (ICAO_TARGET, N_PRED), (ICAO_PREDATOR + N_PRED, None), (ICAO_PREDATOR - 1, None),
     (ICAO_TARGET + 1, None), (0x4840D6, None), (0, None)],
)  # fmt: skip
def test_icao_addresses_name_predators_and_the_target(icao: int, row: int | None) -> None:
    assert contacts().row(icao) == row


def test_predator_and_target_reports_land_in_their_rows() -> None:
    c = contacts()
    assert report(c, ICAO_PREDATOR + 2, 100.0, 200.0, 10.0)
    assert report(c, ICAO_TARGET, -300.0, 40.0, 10.0)
    pic = c.picture(10.0)
    assert list(pic.pred_seen) == [False, False, True]
    assert pic.pred_pos[2] == pytest.approx([100.0, 200.0], abs=0.02)
    assert pic.target == pytest.approx([-300.0, 40.0], abs=0.02)
    assert pic.target_seen
    assert c.reports == 2
    assert (c.unknown, c.invalid) == (0, 0)


@pytest.mark.parametrize("icao", [0x4840D6, ICAO_PREDATOR + N_PRED, ICAO_TARGET + 1])
def test_other_traffic_is_counted_unknown_and_left_out(icao: int) -> None:
    c = contacts()
    before = c.picture(10.0)
    assert not report(c, icao, 10.0, 10.0, 10.0)
    after = c.picture(10.0)
    assert (c.unknown, c.invalid, c.reports) == (1, 0, 0)
    assert not after.pred_seen.any()
    assert not after.target_seen
    assert np.array_equal(after.pred_pos, before.pred_pos, equal_nan=True)
    assert np.array_equal(after.target, PRIOR)


@pytest.mark.parametrize(
    ("flags", "lat_e7", "lon_e7"),
    [(ALL_FLAGS & ~1, 473977420, 85455940), (0, 473977420, 85455940),
     (ALL_FLAGS, 900_000_001, 85455940), (ALL_FLAGS, -900_000_001, 85455940),
     (ALL_FLAGS, 473977420, 1_800_000_001), (ALL_FLAGS, 473977420, -1_800_000_001)],
    ids=["coords-flag-off", "no-flags", "lat-high", "lat-low", "lon-high", "lon-low"],
)  # fmt: skip
def test_reports_without_valid_coordinates_are_counted_invalid(
    flags: int, lat_e7: int, lon_e7: int
) -> None:
    c = contacts()
    assert report(c, ICAO_PREDATOR, 10.0, 20.0, 5.0)
    before = c.picture(5.0)
    assert not c.report(ICAO_PREDATOR, flags, lat_e7, lon_e7, 500_000, 0, 0, 6.0)
    assert not c.report(ICAO_TARGET, flags, lat_e7, lon_e7, 500_000, 0, 0, 6.0)
    assert (c.invalid, c.unknown, c.reports) == (2, 0, 1)
    after = c.picture(5.0)
    assert np.array_equal(after.pred_pos, before.pred_pos, equal_nan=True)
    assert np.array_equal(after.target, PRIOR)
    assert not after.target_seen


def test_each_vehicle_measures_what_it_reported_itself() -> None:
    """Section V-B live: a vehicle's own ADSB_VEHICLE reports are its measurements, brought
    to the tick's time; what other vehicles reported is not (the estimator diffuses it)."""
    c = contacts()
    report(c, ICAO_PREDATOR + 1, 100.0, 100.0, 10.0, vehicle=2)
    report(c, ICAO_PREDATOR + 1, 101.0, 100.0, 10.0, vehicle=0, heading_cdeg=9000, speed_cms=200)
    report(c, ICAO_TARGET, 50.0, -20.0, 10.0, vehicle=0)
    report(c, ICAO_PREDATOR, 0.0, 0.0, 10.0)  # not from the fleet: the picture only
    pic = c.picture(10.5, vehicles=4)
    assert pic.meas_seen.shape == (4, N_PRED + 1)
    assert pic.meas_seen[:, 1].tolist() == [True, False, True, False]
    assert pic.meas_seen[:, N_PRED].tolist() == [True, False, False, False]
    assert not pic.meas_seen[:, 0].any()
    assert pic.pred_seen[0]
    ex, ey = velocity(9000, 200)
    assert pic.meas_pos[0, 1] == pytest.approx([101.0 + 0.5 * ex, 100.0 + 0.5 * ey], abs=0.02)
    assert pic.meas_pos[2, 1] == pytest.approx([100.0, 100.0], abs=0.02)
    assert not c.picture(10.0 + TIMEOUT + 0.1, vehicles=4).meas_seen.any()


def test_a_report_is_measured_for_one_period_of_its_stream_not_the_timeout() -> None:
    """A vehicle's own report is its measurement for one report period of its stream (the
    interval between its last two reports, plus JITTER_S), not for the whole timeout, moved on
    by its velocity as if it were new (for up to 2 s the demo's estimates were 5.7 m off); the
    fleet's picture still shows the contact for the timeout. A slower stream counts longer."""
    c = contacts()
    east = {"heading_cdeg": 9000, "speed_cms": 200}
    report(c, ICAO_PREDATOR, 0.0, 0.0, 10.0, vehicle=0, **east)
    report(c, ICAO_PREDATOR, 0.2, 0.0, 10.1, vehicle=0, **east)  # 10 Hz, then it stops
    report(c, ICAO_PREDATOR, 5.0, 0.0, 10.0, vehicle=1)
    report(c, ICAO_PREDATOR, 5.0, 0.0, 11.0, vehicle=1)  # 1 Hz, then it stops
    window = 0.1 + JITTER_S
    held = c.picture(10.1 + window - 0.01, vehicles=2)
    assert held.meas_seen[:, 0].tolist() == [True, True]
    assert held.meas_pos[0, 0] == pytest.approx([0.2 + 2.0 * (window - 0.01), 0.0], abs=0.02)
    gone = c.picture(10.1 + window + 0.01, vehicles=2)
    assert gone.meas_seen[:, 0].tolist() == [False, True]
    assert gone.pred_seen[0]  # the fleet's picture: within the timeout
    assert c.picture(11.0 + 1.0 + JITTER_S - 0.01, vehicles=2).meas_seen[:, 0].tolist() == [
        False,
        True,
    ]
    assert not c.picture(11.0 + 1.0 + JITTER_S + 0.01, vehicles=2).meas_seen.any()
    report(c, ICAO_PREDATOR, 3.0, 0.0, 11.5, vehicle=0)  # back after 1.4 s: counted again
    assert c.picture(11.6, vehicles=2).meas_seen[0, 0]


def test_a_first_report_is_measured_for_the_jitter_allowance() -> None:
    c = contacts()
    report(c, ICAO_TARGET, 50.0, -20.0, 10.0, vehicle=0)
    assert c.picture(10.0 + JITTER_S - 0.01, vehicles=1).meas_seen[0, N_PRED]
    assert not c.picture(10.0 + JITTER_S + 0.01, vehicles=1).meas_seen[0, N_PRED]


def test_under_lockstep_a_report_is_a_measurement_at_its_own_step_only() -> None:
    """On a stepped clock no report is late: a vehicle measures a contact at a tick when it
    reported it at that step, as the model's sensors measure what is in range at the tick, and
    not one step later (the real-time window would keep a predator just lost for 0.6 s)."""
    c = Contacts(N_PRED, PRIOR, GEO, timeout=TIMEOUT, stepped=True)
    east = {"heading_cdeg": 9000, "speed_cms": 200}
    for k in range(3):  # every step, then vehicle 0 loses it
        report(c, ICAO_PREDATOR, 0.2 * k, 0.0, 10.0 + 0.1 * k, vehicle=0, **east)
    report(c, ICAO_PREDATOR, 0.4, 0.0, 10.2, vehicle=1, **east)  # a first report
    at = c.picture(10.2, vehicles=2)
    assert at.meas_seen[:, 0].tolist() == [True, True]
    assert at.meas_pos[0, 0] == pytest.approx([0.4, 0.0], abs=0.01)  # not moved on: age 0
    after = c.picture(10.3, vehicles=2)
    assert not after.meas_seen.any()
    assert after.pred_seen[0]  # the fleet's picture keeps it for the timeout, as in real time


def test_the_newest_report_wins_and_an_older_one_does_not_overwrite() -> None:
    c = contacts()
    report(c, ICAO_PREDATOR + 1, 100.0, 100.0, 10.0)
    report(c, ICAO_PREDATOR + 1, 200.0, 200.0, 12.0)  # newer, from another vehicle
    report(c, ICAO_PREDATOR + 1, 300.0, 300.0, 11.0)  # older: arrived late
    assert c.picture(12.0).pred_pos[1] == pytest.approx([200.0, 200.0], abs=0.02)
    report(c, ICAO_PREDATOR + 1, 400.0, -50.0, 12.5)
    assert c.picture(12.5).pred_pos[1] == pytest.approx([400.0, -50.0], abs=0.02)
    # The late report's age does not make the contact look seen longer either.
    report(c, ICAO_PREDATOR + 1, 0.0, 0.0, 14.0)
    report(c, ICAO_PREDATOR + 1, 9.0, 9.0, 13.0)
    assert c.picture(14.0).pred_pos[1] == pytest.approx([0.0, 0.0], abs=0.02)
    assert not c.picture(16.5).pred_seen[1]


def test_the_target_is_the_a_priori_one_until_reported() -> None:
    c = contacts()
    pic = c.picture(0.0)
    assert np.array_equal(pic.target, PRIOR)
    assert not pic.target_seen
    report(c, ICAO_PREDATOR, 5.0, 5.0, 1.0)  # a predator report does not move the target
    assert np.array_equal(c.picture(1.0).target, PRIOR)
    report(c, ICAO_TARGET, -10.0, 70.0, 2.0)
    assert c.picture(2.0).target == pytest.approx([-10.0, 70.0], abs=0.02)
    late = c.picture(2.0 + 10 * TIMEOUT)
    assert not late.target_seen
    assert late.target == pytest.approx([-10.0, 70.0], abs=0.02)  # the last report's, held


def test_a_picture_does_not_alias_the_prior() -> None:
    c = contacts()
    c.picture(0.0).target[:] = 999.0
    assert np.array_equal(c.picture(0.0).target, PRIOR)


def test_velocity_is_used_only_when_flagged_valid() -> None:
    c = contacts()
    report(c, ICAO_PREDATOR, 0.0, 0.0, 1.0, heading_cdeg=9000, speed_cms=500, flags=COORDS_ONLY)
    assert c.picture(2.0).pred_pos[0] == pytest.approx([0.0, 0.0], abs=0.02)
    report(c, ICAO_PREDATOR, 0.0, 0.0, 3.0, heading_cdeg=9000, speed_cms=500)
    assert c.picture(4.0).pred_pos[0] == pytest.approx([5.0, 0.0], abs=0.02)  # due east


@pytest.mark.parametrize(
    ("cdeg", "east", "north"),
    [(0, 0.0, 1.0), (9000, 1.0, 0.0), (18000, 0.0, -1.0), (27000, -1.0, 0.0),
     (4500, math.sqrt(0.5), math.sqrt(0.5))],
)  # fmt: skip
def test_heading_is_clockwise_from_north(cdeg: int, east: float, north: float) -> None:
    c = contacts()
    report(c, ICAO_PREDATOR, 0.0, 0.0, 0.0, heading_cdeg=cdeg, speed_cms=1000)
    pic = c.picture(1.0)
    assert pic.pred_pos[0] == pytest.approx([10.0 * east, 10.0 * north], abs=0.02)
    err = math.remainder(pic.pred_heading[0] - math.atan2(north, east), math.tau)
    assert abs(err) < 1e-9


def test_seen_until_exactly_the_timeout_to_the_millisecond() -> None:
    """Ages count whole milliseconds (time_boot_ms's resolution, swarmd.clock.whole_ms)."""
    c = contacts()
    report(c, ICAO_PREDATOR, 0.0, 0.0, 100.0)
    report(c, ICAO_TARGET, 0.0, 0.0, 100.0)
    for at in (c.picture(100.0 + TIMEOUT), c.picture(100.0 + TIMEOUT + 0.00049)):
        assert at.pred_seen[0]
        assert at.target_seen
    after = c.picture(100.0 + TIMEOUT + 0.001)
    assert not after.pred_seen[0]
    assert not after.target_seen


def test_an_age_is_the_same_whenever_the_clock_started() -> None:
    """The same report ages the same at any clock offset: under lockstep two flights whose
    missions started at different world times must measure their contacts alike to the bit
    (a difference of two large times keeps their rounding)."""
    pictures = []
    for t0 in (0.3, 13.4, 17.3, 1234.5):
        c = contacts()
        report(c, ICAO_PREDATOR, 5.0, 7.0, t0 + 0.1, heading_cdeg=4500, speed_cms=180)
        report(c, ICAO_PREDATOR, 5.1, 7.1, t0 + 0.2, heading_cdeg=4500, speed_cms=180)
        pictures.append(c.picture(t0 + 0.5).pred_pos[0])
    assert all(np.array_equal(p, pictures[0]) for p in pictures)


@settings(max_examples=80, deadline=None)
@given(
    st.integers(0, N_PRED),  # N_PRED: the target
    st.floats(-3000.0, 3000.0),
    st.floats(-3000.0, 3000.0),
    st.floats(0.0, 120.0),
    st.integers(0, 35999),
    st.integers(0, 3000),
    st.floats(0.0, 4.0 * TIMEOUT),
    st.floats(0.0, 1e5),
)
def test_picture_moves_a_report_on_by_its_velocity_for_at_most_the_timeout(
    row: int,
    x: float,
    y: float,
    alt: float,
    cdeg: int,
    speed_cms: int,
    tau: float,
    t0: float,
) -> None:
    """picture(t0 + tau) = reported position + reported velocity * min(tau, timeout); a
    predator is seen iff tau <= timeout."""
    now = t0 + tau
    assume(abs((now - t0) - TIMEOUT) > 1e-6)  # the boundary itself: test_seen_until_...
    c = contacts()
    icao = ICAO_TARGET if row == N_PRED else ICAO_PREDATOR + row
    assert report(c, icao, x, y, t0, alt=alt, heading_cdeg=cdeg, speed_cms=speed_cms)
    pic = c.picture(now)
    ve, vn = velocity(cdeg, speed_cms)
    ahead = min(tau, TIMEOUT)
    expect = np.array([x + ve * ahead, y + vn * ahead])
    seen = tau <= TIMEOUT
    if row == N_PRED:
        got = pic.target
        assert pic.target_seen == seen
        assert not pic.pred_seen.any()
    else:
        got = pic.pred_pos[row]
        assert list(pic.pred_seen) == [r == row and seen for r in range(N_PRED)]
        assert np.array_equal(pic.target, PRIOR)
        if speed_cms > 0:
            assert abs(math.remainder(pic.pred_heading[row] - math.atan2(vn, ve), math.tau)) < 1e-9
    assert float(np.hypot(*(got - expect))) <= 0.02


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-2000.0, 2000.0),
    st.floats(-2000.0, 2000.0),
    st.floats(-15.0, 15.0),
    st.floats(-15.0, 15.0),
    st.floats(0.0, TIMEOUT),
)
def test_adsb_from_sim_autopilot_through_the_roster(
    x: float, y: float, vx: float, vy: float, tau: float
) -> None:
    """An ADSB_VEHICLE as sim_autopilot's perception builds it, arriving from a fleet vehicle,
    is the contact moving on at its velocity."""
    c = contacts()
    r = Roster(GEO, c)
    rx, tx = mav.Codec(255, 190), mav.Codec(4)
    hb = mav.build("HEARTBEAT", type=2, autopilot=12, base_mode=0, custom_mode=0,
                   system_status=4, mavlink_version=3)  # fmt: skip
    r.handle(0, ("127.0.0.1", 1), rx.parse(tx.encode(hb)).messages[0], 0.0)
    r.assign(1)
    contact = perception.Contact(ICAO_PREDATOR + 1, "PRED2", x, y, vx, vy, 40.0)
    (msg,) = rx.parse(tx.encode(perception.adsb_vehicle(ORIGIN, contact))).messages
    r.handle(0, ("127.0.0.1", 1), msg, 50.0)
    pic = c.picture(50.0 + tau)
    assert list(pic.pred_seen) == [False, True, False]
    # cm/s and centidegree quantisation of the track: under a centimetre over the timeout
    assert pic.pred_pos[1] == pytest.approx([x + vx * tau, y + vy * tau], abs=0.03)


# Plausibility (issue 11: ADSB_VEHICLE comes unsigned) ---------------------------------------

SPEED = 3.3  # m/s: speed_bound of a 2.2 m/s predator


def gated() -> Contacts:
    return Contacts(N_PRED, PRIOR, GEO, timeout=TIMEOUT, speed=SPEED)


def test_the_bound_is_the_fastest_contact_with_slack() -> None:
    assert speed_bound(2.2) == pytest.approx(SPEED)


def test_a_target_does_not_jump_70_m_between_reports() -> None:
    """A report 70 m from the previous one 0.1 s later is implausible: counted, and neither
    the vehicle's measurement nor the fleet's picture moves."""
    c = gated()
    assert report(c, ICAO_TARGET, 80.0, 80.0, 1.0, vehicle=0)
    assert not report(c, ICAO_TARGET, 30.0, 31.0, 1.1, vehicle=0)
    assert c.implausible == 1
    p = c.picture(1.1, 1)
    assert np.allclose(p.target, (80.0, 80.0), atol=0.05)
    assert np.allclose(p.meas_pos[0, N_PRED], (80.0, 80.0), atol=0.05)


@settings(max_examples=50, deadline=None)
@given(
    st.floats(0.05, 30.0),
    st.floats(0.0, 2 * math.pi),
    st.floats(0.0, 0.95),
)
def test_a_contact_moving_within_the_bound_is_always_believed(
    dt: float, bearing: float, fraction: float
) -> None:
    """Anything the bound speed covers in the time between reports counts; 1.2 times as far
    plus the allowances never does."""
    c = gated()
    assert report(c, ICAO_PREDATOR, 10.0, 10.0, 1.0, vehicle=2)
    d = fraction * SPEED * dt
    assert report(c, ICAO_PREDATOR, 10.0 + d * math.cos(bearing), 10.0 + d * math.sin(bearing),
                  1.0 + dt, vehicle=2)  # fmt: skip
    far = 1.2 * (SPEED * (2 * dt + JITTER_S) + REPORT_ERROR_M)
    assert not report(c, ICAO_PREDATOR, 10.0 + far * math.cos(bearing),
                      10.0 + far * math.sin(bearing), 1.0 + 2 * dt, vehicle=2)  # fmt: skip


def test_a_report_faster_than_the_bound_is_implausible() -> None:
    c = gated()
    assert not report(c, ICAO_TARGET, 0.0, 0.0, 1.0, heading_cdeg=9000,
                      speed_cms=round(SPEED * 100) + 50)  # fmt: skip
    assert c.implausible == 1
    assert report(c, ICAO_TARGET, 0.0, 0.0, 1.0, heading_cdeg=9000, speed_cms=300)


def test_a_contact_lost_for_long_enough_is_believed_anywhere_it_could_be() -> None:
    c = gated()
    assert report(c, ICAO_PREDATOR + 1, 0.0, 0.0, 1.0, vehicle=0)
    assert report(c, ICAO_PREDATOR + 1, 66.0, 0.0, 21.0, vehicle=0)  # 20 s at 3.3 m/s


def test_each_vehicle_is_held_to_its_own_previous_report() -> None:
    """A vehicle's first report of a contact counts for its measurement, even far from what
    another reported (its own sensing), while the fleet's picture keeps the plausible one."""
    c = gated()
    assert report(c, ICAO_TARGET, 80.0, 80.0, 1.0, vehicle=0)
    assert report(c, ICAO_TARGET, 20.0, 20.0, 1.1, vehicle=1)
    assert np.allclose(c.picture(1.1, 2).target, (80.0, 80.0), atol=0.05)


def test_a_negative_speed_bound_is_refused() -> None:
    with pytest.raises(ValueError, match=r"'speed' of Contacts must be >= 0\. Got -1"):
        Contacts(N_PRED, PRIOR, GEO, speed=-1.0)
