"""A host name looked up once at start, and, for compose's fleet (started before swarmd, whose
name resolves only once its container runs), looked up again until it resolves."""

from __future__ import annotations

import socket
from typing import Any

import pytest

from sim_autopilot.cli import build_parser
from swarmd.cli import types
from swarmd.errors import ConfigError


class Dns:
    """getaddrinfo that fails `misses` times, then answers; and a clock that sleeps by hand."""

    def __init__(self, misses: int) -> None:
        self.misses = misses
        self.calls = 0
        self.now = 0.0

    def getaddrinfo(self, host: str, *_: Any) -> list[Any]:
        self.calls += 1
        if self.calls <= self.misses:
            raise socket.gaierror(-2, "Name or service not known")
        return [(socket.AF_INET, socket.SOCK_DGRAM, 0, "", ("172.18.0.3", 0))]

    def sleep(self, seconds: float) -> None:
        self.now += seconds

    def monotonic(self) -> float:
        return self.now


@pytest.fixture
def dns(monkeypatch: pytest.MonkeyPatch) -> Dns:
    fake = Dns(misses=3)
    monkeypatch.setattr(types.socket, "getaddrinfo", fake.getaddrinfo)
    monkeypatch.setattr(types.time, "sleep", fake.sleep)
    monkeypatch.setattr(types.time, "monotonic", fake.monotonic)
    return fake


def test_without_a_wait_a_name_that_does_not_resolve_fails_at_once(dns: Dns) -> None:
    with pytest.raises(ConfigError, match=r"--connect: cannot resolve host 'swarmd'"):
        types.resolve("swarmd", "--connect")
    assert dns.calls == 1


def test_with_a_wait_the_name_is_looked_up_again_until_it_resolves(dns: Dns) -> None:
    assert types.resolve("swarmd", "--connect", wait=120.0) == "172.18.0.3"
    assert dns.calls == 4
    assert dns.now == pytest.approx(3.0)  # once a second


def test_a_wait_ends_with_the_error(dns: Dns) -> None:
    dns.misses = 1000
    with pytest.raises(ConfigError, match=r"--connect: cannot resolve host 'swarmd'"):
        types.resolve("swarmd", "--connect", wait=5.0)
    assert dns.now == pytest.approx(5.0)


def test_the_fleet_takes_the_wait_from_its_command_line() -> None:
    parser = build_parser()
    assert parser.parse_args(["--mission", "m.json"]).connect_wait == 0.0
    assert parser.parse_args(["--mission", "m.json", "--connect-wait", "120"]).connect_wait == 120
