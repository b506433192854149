"""The world link's frames (sim_autopilot.worldlink) and how sim-autopilot's flags split a
fleet: round trips, and hostile or mistaken frames refused with what is wrong."""

from __future__ import annotations

import argparse
import itertools
import json
import socket
from dataclasses import replace

import numpy as np
import pytest

from sim_autopilot import cli, worldlink
from sim_autopilot.worldlink import Commands, Result
from swarmd.errors import LinkError


def commands(n: int = 3, tick: int = 7) -> Commands:
    rng = np.random.default_rng(n)
    return Commands(
        tick,
        rng.normal(size=n),
        rng.normal(size=n),
        rng.random(n) > 0.5,
        np.array([worldlink.NO_EDIT, worldlink.KILL, worldlink.BOOT][:n] * (n // 3 + 1))[:n],
        True,
    )


def test_commands_and_results_round_trip_exactly() -> None:
    c = commands(6)
    back = worldlink.decode_commands(worldlink.encode_commands(c), 7, 6)
    assert back.tick == 7
    assert back.offboard
    assert np.array_equal(back.u1, c.u1)
    assert np.array_equal(back.u2, c.u2)
    assert np.array_equal(back.airborne, c.airborne)
    assert np.array_equal(back.edits, c.edits)
    pose = np.random.default_rng(1).normal(size=(6, 3))
    caught = np.array([-1, 0, -1, 1, -1, -1], dtype=np.int32)
    for contacts in (None, np.zeros((0, 5)), np.arange(15.0).reshape(3, 5)):
        r = worldlink.decode_result(worldlink.encode_result(Result(9, pose, caught, contacts)),
                                    9, 6, 2)  # fmt: skip
        assert np.array_equal(r.pose, pose)
        assert np.array_equal(r.caught, caught)
        assert (r.contacts is None) == (contacts is None)
        if contacts is not None:
            assert r.contacts is not None
            assert np.array_equal(r.contacts, contacts)
    assert worldlink.decode_request(worldlink.encode_request(3, None)) == (3, None)
    assert worldlink.decode_request(worldlink.encode_request(4, 1.5)) == (4, 1.5)


def test_a_bad_commands_frame_is_refused_with_what_is_wrong() -> None:
    good = worldlink.encode_commands(commands(3))
    with pytest.raises(LinkError, match="expected a COMMANDS frame of"):
        worldlink.decode_commands(good[:-1], 7, 3)
    with pytest.raises(LinkError, match="for tick 7 of 3, expected 8 of 3"):
        worldlink.decode_commands(good, 8, 3)
    nan = commands(3)
    nan.u1[1] = np.nan
    with pytest.raises(LinkError, match="non-finite command"):
        worldlink.decode_commands(worldlink.encode_commands(nan), 7, 3)
    flags = bytearray(good)
    flags[-1] = 9  # an edit that is not one
    with pytest.raises(LinkError, match="flag out of range"):
        worldlink.decode_commands(bytes(flags), 7, 3)


def test_a_bad_result_frame_is_refused() -> None:
    pose = np.zeros((2, 3))
    caught = np.array([-1, 5], dtype=np.int32)  # predator 5 of a world of 2
    frame = worldlink.encode_result(Result(1, pose, caught, None))
    with pytest.raises(LinkError, match="no predator of this world"):
        worldlink.decode_result(frame, 1, 2, 2)
    pose[0, 0] = np.inf
    frame = worldlink.encode_result(Result(1, pose, np.array([-1, -1], np.int32), None))
    with pytest.raises(LinkError, match="non-finite"):
        worldlink.decode_result(frame, 1, 2, 2)


def test_hello_and_welcome() -> None:
    assert worldlink.decode_hello(worldlink.encode_hello("ab", 3, 6)) == ("ab", 3, 6, False)
    assert worldlink.decode_hello(worldlink.encode_hello("ab", 3, 6, True)) == ("ab", 3, 6, True)
    with pytest.raises(LinkError, match="malformed HELLO"):
        worldlink.decode_hello(bytes([worldlink.HELLO]) + b"{not json")
    with pytest.raises(LinkError, match="the world refused this slice: taken"):
        worldlink.decode_welcome(worldlink.encode_welcome("taken"))
    worldlink.decode_welcome(worldlink.encode_welcome())


def test_slices_are_taken_from_the_free_ranges() -> None:
    free = [range(3, 10)]
    assert worldlink.check_slice(4, 6, free) is None
    assert worldlink.taken(free, 4, 6) == [range(3, 4), range(6, 10)]
    assert worldlink.check_slice(2, 5, free) == "slice 2:5 is not free (free: 3:10)"
    assert worldlink.check_slice(5, 5, free) == "slice 5:5 is empty"


@pytest.mark.parametrize(
    ("count", "ids", "k", "expected"),
    [
        (1000, 254, 2, [(0, 508), (508, 1000)]),  # 4 networks: two each
        (1000, 254, 3, [(0, 254), (254, 508), (508, 1000)]),
        (6, 3, 2, [(0, 3), (3, 6)]),
        (10, 254, 3, [(0, 3), (3, 6), (6, 10)]),  # one network: split by vehicles
    ],
)
def test_the_processes_split_the_fleet_at_network_boundaries(
    count: int, ids: int, k: int, expected: list[tuple[int, int]]
) -> None:
    got = cli.split(count, ids, k)
    assert [(r.start, r.stop) for r in got] == expected
    assert sum(len(r) for r in got) == count


def _args(*flags: str) -> argparse.Namespace:
    return cli.build_parser().parse_args(["--mission", "m.json", *flags])


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--world", "tcp:127.0.0.1:1"], "--world needs a non-empty --slice"),
        (["--world", "tcp:h:1", "--slice", "3:9"], "the fleet is 0:6"),
        (["--world", "tcp:h:1", "--processes", "2"], "--world and --processes exclude"),
        (["--processes", "1"], "--processes must be in 2..64"),
        (["--processes", "2", "--slice", "0:3"], "chooses the slices itself"),
        (["--world-serve", "tcp:h:1", "--slice", "3:6"], "serves the first slice"),
        (["--slice", "0:3"], "leaves the rest of the fleet unserved"),
    ],
)
def test_flags_that_do_not_make_a_split_are_refused(flags: list[str], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        cli._plan(_args(*flags), 6)


def test_lockstep_takes_the_fleet_over_several_processes() -> None:
    link = cli._plan(_args("--lockstep", "--world", "tcp:h:1", "--slice", "3:6"), 6)
    assert link == (range(3, 6), None, [])
    hosted, listener, children = cli._plan(_args("--lockstep", "--processes", "2"), 6)
    assert isinstance(listener, socket.socket)
    listener.close()
    assert (hosted, children) == (range(0, 3), [range(3, 6)])


def test_networks_name_a_slice_of_vehicles() -> None:
    assert cli.hosted_range(_args("--networks", "1:3", "--ids-per-network", "3"), 7) == range(3, 7)
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["--mission", "m", "--world", "udp:h:1"])


@pytest.mark.parametrize(("offboard", "active"), list(itertools.product([False, True], repeat=2)))
def test_the_commands_flags_round_trip(offboard: bool, active: bool) -> None:
    c = replace(commands(3), offboard=offboard, active=active)
    back = worldlink.decode_commands(worldlink.encode_commands(c), 7, 3)
    assert (back.offboard, back.active) == (offboard, active)


@pytest.mark.parametrize("flags", [0x04, 0x80, 0xFF])
def test_a_commands_flag_nobody_defined_is_refused(flags: int) -> None:
    frame = bytearray(worldlink.encode_commands(commands(3)))
    frame[worldlink._COMMANDS.size - 1] = flags  # the header's last byte
    with pytest.raises(LinkError, match=f"COMMANDS flags {flags:#04x}, only 0x03 are defined"):
        worldlink.decode_commands(bytes(frame), 7, 3)


def test_a_results_mission_time_round_trips_and_an_infinite_one_is_refused() -> None:
    pose, caught = np.zeros((2, 3)), np.array([-1, -1], dtype=np.int32)
    for t in (None, 0.0, 0.1, 123.45):
        frame = worldlink.encode_result(Result(1, pose, caught, None, t))
        assert worldlink.decode_result(frame, 1, 2, 2).mission_time == t
    frame = worldlink.encode_result(Result(1, pose, caught, None, np.inf))
    with pytest.raises(LinkError, match="RESULT with an infinite mission time"):
        worldlink.decode_result(frame, 1, 2, 2)


def test_a_hello_of_another_protocol_or_without_a_lockstep_flag_is_refused() -> None:
    def hello(**body: object) -> bytes:
        return bytes([worldlink.HELLO]) + json.dumps(body).encode()

    old = hello(protocol=1, mission="ab", slice=[3, 6])  # version 1 had no lockstep flag
    with pytest.raises(LinkError, match=f"protocol 1, this process speaks {worldlink.PROTOCOL}"):
        worldlink.decode_hello(old)
    good = {"protocol": worldlink.PROTOCOL, "mission": "ab", "slice": [3, 6]}
    with pytest.raises(LinkError, match="malformed HELLO"):
        worldlink.decode_hello(hello(**good))
    with pytest.raises(LinkError, match="lockstep is 1, not true or false"):
        worldlink.decode_hello(hello(**good, lockstep=1))
