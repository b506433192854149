"""Ground-station endpoints: names resolved once, networks on consecutive ports, and which
operator messages take a vehicle over."""

from __future__ import annotations

import pytest

from swarmd import mavlink as mav
from swarmd.daemon import protocol
from swarmd.daemon.router import Router, takeover, target_of
from swarmd.errors import ConfigError


def test_endpoints_are_resolved_once_and_spread_over_the_networks() -> None:
    router = Router((("localhost", 14550), ("127.0.0.1", 15550)), networks=2)
    assert router.endpoints(0) == [("127.0.0.1", 14550), ("127.0.0.1", 15550)]
    assert router.endpoints(1) == [("127.0.0.1", 14551), ("127.0.0.1", 15551)]
    assert router.is_gcs(1, ("127.0.0.1", 14551))
    assert not router.is_gcs(0, ("127.0.0.1", 14551))


def test_a_learned_station_gets_the_traffic_of_its_network_only() -> None:
    router = Router((), networks=2, learn=True)
    assert router.learn(1, ("10.0.0.5", 40000))
    assert router.endpoints(0) == []
    assert router.endpoints(1) == [("10.0.0.5", 40000)]


class Wall:
    """A wall clock the test moves."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_no_station_is_learned_unless_learning_is_allowed() -> None:
    """Issue 11: by default one ground-station heartbeat no longer makes a host a trusted
    ground station; the configured ones are stations all the same."""
    router = Router((("127.0.0.1", 14550),), networks=1)
    assert not router.learn(0, ("10.6.6.6", 14550))
    assert not router.is_gcs(0, ("10.6.6.6", 14550))
    assert router.endpoints(0) == [("127.0.0.1", 14550)]
    assert router.refused == 1


def test_learned_stations_are_bounded_per_network() -> None:
    """3,000 fake stations made swarmd forward 103,000 datagrams a second: at most `limit`
    are learned per network, the rest refused and counted."""
    router = Router((("127.0.0.1", 14550),), networks=2, learn=True, limit=4)
    for k in range(3000):
        router.learn(0, ("10.6.6.6", 20000 + k))
    assert len(router.endpoints(0)) == 1 + 4
    assert router.refused == 3000 - 4
    assert router.learn(1, ("10.6.6.7", 20000))  # another network, its own bound


def test_a_silent_learned_station_expires_and_frees_its_place() -> None:
    wall = Wall()
    router = Router((("127.0.0.1", 14550),), networks=1, learn=True, limit=2, timeout=10.0,
                    wall=wall)  # fmt: skip
    a, b, c = ("10.0.0.5", 1), ("10.0.0.5", 2), ("10.0.0.5", 3)
    assert router.learn(0, a)
    assert router.learn(0, b)
    wall.t += 6.0
    router.heard(0, a)  # a is still there
    wall.t += 6.0
    assert router.expire() == [(0, b)]
    assert router.endpoints(0) == [a, ("127.0.0.1", 14550)]
    assert router.learn(0, c)  # b's place
    wall.t += 60.0
    assert sorted(router.expire()) == [(0, a), (0, c)]
    assert router.endpoints(0) == [("127.0.0.1", 14550)]  # configured ones never expire


@pytest.mark.parametrize(("limit", "timeout"), [(-1, 10.0), (4, 0.0), (4, float("nan"))])
def test_bad_limits_are_refused_by_name(limit: int, timeout: float) -> None:
    with pytest.raises(ValueError, match="Router"):
        Router((), networks=1, learn=True, limit=limit, timeout=timeout)


def test_an_unknown_host_is_a_named_config_error() -> None:
    with pytest.raises(ConfigError, match=r"--gcs: cannot resolve host 'no-such-host\.invalid'"):
        Router((("no-such-host.invalid", 14550),), networks=1)


def command(cmd: int, *params: float) -> mav.Message:
    p = [*params, *[0.0] * (7 - len(params))]
    return mav.build(
        "COMMAND_LONG", target_system=3, target_component=1, command=cmd, confirmation=0,
        **{f"param{k + 1}": p[k] for k in range(7)},
    )  # fmt: skip


@pytest.mark.parametrize(
    ("msg", "what"),
    [
        (command(20), "NAV_RETURN_TO_LAUNCH"),
        (command(21), "NAV_LAND"),
        (command(400, 0.0), "COMPONENT_ARM_DISARM"),
        (command(176, 1.0, 4.0, 3.0), "set mode HOLD"),
        (command(176, 1.0, float("nan"), 0.0), "DO_SET_MODE"),
        (command(176, 1.0, 6.0, 0.0), None),  # OFFBOARD hands the vehicle back
        (command(511, 33.0, 1e5), None),  # a message interval takes nothing over
        (mav.build("SET_MODE", target_system=3, base_mode=1, custom_mode=protocol.POSCTL),
         "set mode POSCTL"),
        (mav.build("SET_MODE", target_system=3, base_mode=1, custom_mode=protocol.OFFBOARD), None),
    ],
)  # fmt: skip
def test_what_takes_a_vehicle_over(msg: mav.Message, what: str | None) -> None:
    assert takeover(msg) == what
    assert target_of(msg) == 3


def test_a_message_without_a_target_is_a_broadcast() -> None:
    beat = mav.build(
        "HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=4,
        mavlink_version=3,
    )  # fmt: skip
    assert target_of(beat) == 0
    assert takeover(beat) is None
