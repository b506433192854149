"""What reaches the ground stations (swarmd/daemon/forwarding.py), alone over simulated time:
the vehicle list parsed with one-line errors naming the bad item, the rate cap per vehicle and
message type, what always passes (heartbeats, acks, parameters, missions, replies), the
default by fleet size, and the flags' usage errors."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmd import mavlink as mav
from swarmd.cli.main import main
from swarmd.daemon.forwarding import (
    ALL,
    DEFAULT_RATE_HZ,
    DUE_LIMIT,
    NO_CAP,
    NONE,
    REPLY_WINDOW_S,
    SHOWN_BY_DEFAULT,
    Forwarding,
    Vehicles,
    defaults,
    parse_rate,
)

GPI, ATTITUDE = mav.msg_id("GLOBAL_POSITION_INT"), mav.msg_id("ATTITUDE")
ALWAYS_PASS = [
    "HEARTBEAT", "STATUSTEXT", "COMMAND_ACK", "PARAM_VALUE", "MISSION_COUNT",
    "MISSION_ITEM_INT", "MISSION_ACK", "AUTOPILOT_VERSION",
]  # fmt: skip


# The vehicle list --------------------------------------------------------------------------


def test_a_list_names_system_ids_on_every_network_and_on_one() -> None:
    shown = Vehicles.parse("1-10,0:17,1:3-5")
    assert all((k, i) in shown for k in range(4) for i in range(1, 11))
    assert (0, 17) in shown
    assert (1, 17) not in shown
    assert {i for i in range(1, 255) if (1, i) in shown} == set(range(1, 11))
    assert (2, 3) in shown
    assert (2, 11) not in shown
    assert shown.describe() == "1-10,0:17,1:3-5"


def test_all_and_none() -> None:
    assert Vehicles.parse(" ALL ") is ALL
    assert Vehicles.parse("none") is NONE
    assert (3, 254) in ALL
    assert not any((k, i) in NONE for k in range(2) for i in range(1, 255))


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("0:300", "'0:300': system id '300' is not an integer in 1..254"),
        ("0", "'0': system id '0' is not an integer in 1..254"),
        ("1-10,x", "'x': system id 'x' is not an integer in 1..254"),
        ("5-3", "'5-3': the range 5-3 is empty (write 3-5)"),
        ("-1:3", "'-1:3': network '-1' is not an integer in 0..254"),
        ("a:3", "'a:3': network 'a' is not an integer in 0..254"),
        ("1:2:3", "'1:2:3': network '1:2' is not an integer in 0..254"),
        ("1,,2", "'1,,2': an empty item"),
        ("", "'': an empty item"),
        ("3-", "'3-': system id '' is not an integer in 1..254"),
    ],
)
def test_a_bad_list_is_one_line_naming_the_bad_item(text: str, needle: str) -> None:
    with pytest.raises(ValueError, match=r"^[^\n]*$") as caught:
        Vehicles.parse(text)
    assert needle in str(caught.value)


@given(
    st.sets(st.integers(1, 254), max_size=30),
    st.sets(st.tuples(st.integers(0, 5), st.integers(1, 254)), max_size=30),
)
def test_a_list_described_parses_back_to_itself(
    sysids: set[int], pairs: set[tuple[int, int]]
) -> None:
    shown = Vehicles(False, frozenset(sysids), frozenset(pairs))
    assert Vehicles.parse(shown.describe()) == shown


def test_the_first_vehicles_of_a_fleet_follow_the_networks() -> None:
    """Fleet index i flies on network i // ids with system id i % ids + 1 (sim_autopilot)."""
    assert Vehicles.first(3, 254).describe() == "0:1-3"
    assert Vehicles.first(5, 2).describe() == "0:1-2,1:1-2,2:1"


def test_a_small_fleet_is_forwarded_whole_and_a_large_one_cut_and_thinned() -> None:
    assert defaults(SHOWN_BY_DEFAULT, 254) == (ALL, NO_CAP)
    vehicles, rate = defaults(1000, 254)
    assert vehicles.describe() == f"0:1-{SHOWN_BY_DEFAULT}"
    assert rate == DEFAULT_RATE_HZ
    assert Forwarding(vehicles, rate).describe() == "vehicles 0:1-7, at most 5 Hz per type"


def test_rates() -> None:
    assert parse_rate("off") == NO_CAP
    assert parse_rate("2.5") == 2.5
    for bad in ("0", "-1", "nan", "inf", "fast", ""):
        with pytest.raises(ValueError, match="is not a rate in Hz > 0"):
            parse_rate(bad)
    with pytest.raises(ValueError, match="'rate' of a Forwarding must be > 0"):
        Forwarding(ALL, 0.0)


# The decision over simulated time ----------------------------------------------------------


def passed(f: Forwarding, sysid: int, msgid: int, times: list[float], network: int = 0) -> int:
    return sum(f.admit(network, sysid, msgid, False, t) for t in times)


def test_a_stream_faster_than_the_cap_is_thinned_to_it() -> None:
    f = Forwarding(ALL, 5.0)
    times = [k / 15 for k in range(15 * 60)]  # ATTITUDE at 15 Hz for 60 s
    assert passed(f, 1, ATTITUDE, times) == 5 * 60
    assert f.thinned == 15 * 60 - 5 * 60


def test_a_stream_slower_than_the_cap_passes_whole() -> None:
    f = Forwarding(ALL, 5.0)
    times = [k / 4 for k in range(4 * 60)]
    assert passed(f, 1, GPI, times) == 4 * 60
    assert f.thinned == 0


@given(
    st.lists(st.floats(0.0, 30.0, allow_nan=False), min_size=1, max_size=400),
    st.floats(0.5, 20.0),
    st.floats(0.1, 10.0),
)
def test_no_window_gets_more_than_the_cap_and_one_frame_of_credit(
    arrivals: list[float], hz: float, window: float
) -> None:
    f = Forwarding(ALL, hz)
    times = sorted(arrivals)
    kept = [t for t in times if f.admit(0, 1, GPI, False, t)]
    for start in kept:
        inside = sum(start <= t < start + window for t in kept)
        assert inside <= math.ceil(window * hz) + 1


def test_the_cap_is_per_vehicle_per_type_and_per_network() -> None:
    f = Forwarding(ALL, 1.0)
    t = 10.0
    first = [f.admit(k, s, m, False, t) for k in (0, 1) for s in (1, 2) for m in (GPI, ATTITUDE)]
    assert all(first)  # eight streams, each its own first frame
    again = [f.admit(k, s, m, False, t + 0.5) for k in (0, 1) for s in (1, 2) for m in (GPI,)]
    assert not any(again)
    assert all(f.admit(k, s, GPI, False, t + 1.0) for k in (0, 1) for s in (1, 2))


def test_each_aircraft_a_vehicle_reports_is_its_own_stream() -> None:
    """Three predators and the target each tick, in that order: each gets the cap, not the
    first one every time."""
    f = Forwarding(ALL, 5.0)
    adsb = mav.msg_id("ADSB_VEHICLE")
    reported = [
        icao for k in range(100) for icao in (1, 2, 3, 99)
        if f.admit(0, 1, adsb, False, k / 10, instance=icao)
    ]  # fmt: skip
    assert {icao: reported.count(icao) for icao in (1, 2, 3, 99)} == dict.fromkeys(
        (1, 2, 3, 99), 50
    )


def test_streams_kept_are_bounded() -> None:
    f = Forwarding(ALL, 5.0)
    adsb = mav.msg_id("ADSB_VEHICLE")
    for k in range(200_000):  # a vehicle naming a new aircraft in every frame
        assert f.admit(0, 1, adsb, False, 0.0, instance=k)
    assert len(f._due) <= DUE_LIMIT


@pytest.mark.parametrize("name", ALWAYS_PASS)
def test_what_a_station_needs_always_passes(name: str) -> None:
    f = Forwarding(ALL, 0.1)  # one frame in ten seconds
    times = [k / 50 for k in range(500)]  # 50 Hz for 10 s
    assert passed(f, 1, mav.msg_id(name), times) == 500


def test_a_frame_addressed_to_a_system_passes_the_cap() -> None:
    f = Forwarding(ALL, 0.1)
    assert all(f.admit(0, 1, GPI, True, k / 50) for k in range(100))


def test_the_message_a_station_asked_for_passes_once_within_the_window() -> None:
    f = Forwarding(ALL, 0.1)
    for s in (3, 4):
        assert f.admit(0, s, GPI, False, 0.0)  # the stream's first frame: the cap then holds
        assert not f.admit(0, s, GPI, False, 1.0)
    f.asked(0, 3, GPI, 2.0)
    assert not f.admit(0, 4, GPI, False, 2.1)  # another vehicle's was not asked for
    assert f.admit(0, 3, GPI, False, 2.2)  # the answer
    assert not f.admit(0, 3, GPI, False, 2.3)  # once
    f.asked(0, 3, GPI, 3.0)
    assert not f.admit(0, 3, GPI, False, 3.0 + REPLY_WINDOW_S + 0.1)  # too late: thinned


def test_a_broadcast_request_is_answered_by_each_vehicle() -> None:
    f = Forwarding(ALL, 0.1)
    for k, s in ((0, 1), (0, 2), (1, 1)):
        assert f.admit(k, s, GPI, False, 0.0)
    f.asked(0, 0, GPI, 1.0)
    assert f.admit(0, 1, GPI, False, 1.1)
    assert f.admit(0, 2, GPI, False, 1.1)
    assert not f.admit(1, 1, GPI, False, 1.1)  # network 1 was not asked


def test_requests_are_bounded() -> None:
    f = Forwarding(ALL, 0.1)
    for k in range(100_000):
        f.asked(0, k % 254 + 1, k, 0.0)
    assert len(f._asked) <= 4 * 254


def test_hidden_vehicles_are_not_forwarded_even_what_always_passes() -> None:
    f = Forwarding(Vehicles.parse("0:1-2"), NO_CAP)
    heartbeat = mav.msg_id("HEARTBEAT")
    assert f.admit(0, 1, heartbeat, False, 0.0)
    assert f.admit(0, 2, GPI, True, 0.0)
    assert not f.admit(0, 3, heartbeat, False, 0.0)
    assert not f.admit(1, 1, heartbeat, True, 0.0)
    assert f.hidden == 2
    assert f.shown(0, 255)
    assert f.shown(3, 255)
    assert not f.everything
    assert Forwarding().everything


def test_none_shows_only_swarmds_own_component() -> None:
    f = Forwarding(NONE)
    assert not any(f.shown(0, i) for i in range(1, 255))
    assert f.shown(0, 255)


# The flags ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("flag", "value", "needle"),
    [
        ("--gcs-vehicles", "0:300", "system id '300' is not an integer in 1..254"),
        ("--gcs-vehicles", "7-2", "the range 7-2 is empty"),
        ("--gcs-vehicles", "1,,2", "an empty item"),
        ("--gcs-rate", "0", "'0' is not a rate in Hz > 0 (or 'off')"),
        ("--gcs-rate", "fast", "'fast' is not a rate in Hz > 0 (or 'off')"),
    ],
)
def test_bad_forwarding_flags_are_usage_errors(
    flag: str, value: str, needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "--mission", "unused.json", flag, value]) == 2
    err = capsys.readouterr().err
    assert f"argument {flag}: " in err
    assert needle in err


def test_metrics_say_what_the_ground_stations_were_not_shown() -> None:
    """What the forwarding held back is in metrics.json, so that an operator who saw 2 of 4
    vehicles (or thinned streams) finds out from the run's outputs, not only from its log."""
    from tests.fakes import GCS_ADDR, Harness  # noqa: PLC0415 (the daemon's harness)
    from tests.integration.small import small_mission  # noqa: PLC0415

    async def script(h: Harness) -> None:
        await h.until(lambda: len(h.done) == 1, "the mission ends")

    h = Harness(
        small_mission("forwarded", 3.0), gcs=(GCS_ADDR,), gcs_vehicles=Vehicles.parse("1-2"),
        gcs_rate=1.0,
    ).fly(script)  # fmt: skip
    ((_, result),) = h.done
    shown = result.metrics["ground_stations"]
    assert shown["vehicles_shown"] == "1-2"
    assert shown["frames_forwarded"] > 0
    assert shown["frames_hidden"] > 0  # vehicles 3 and 4
    assert shown["frames_thinned"] > 0  # 1 Hz against 20 Hz positions
    assert shown["commands_to_hidden"] == 0
