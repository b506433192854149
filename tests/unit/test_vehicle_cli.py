"""``sim-autopilot`` command line, in-process: bad flags are usage errors naming the flag."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from sim_autopilot.cli import main, udp_address
from sim_autopilot.fleet import network_address, slots
from sim_autopilot.transport import local_address

MISSION = str(Path(__file__).resolve().parents[2] / "missions" / "fig11-spread.json")


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        (["--connect", "udp:127.0.0.1"], "--connect"),
        (["--connect", "udp:127.0.0.1:70000"], "--connect"),
        (["--gcs", "nonsense"], "--gcs"),
        (["--rate", "0"], "--rate"),
        (["--ids-per-network", "255"], "--ids-per-network"),
        (["--loss", "1.5"], "--loss: must be in [0, 1], got 1.5"),
        (["--loss", "nan"], "--loss: must be in [0, 1], got nan"),
        (["--duplicate", "often"], "--duplicate: must be a number, got 'often'"),
        (["--latency-ms", "-5"], "--latency-ms: must be in [0, 10000] ms, got -5"),
        (["--latency-ms", "20000"], "--latency-ms: must be in [0, 10000] ms, got 20000"),
        (["--jitter-ms", "10"], "--jitter-ms needs --latency-ms"),
    ],
)
def test_bad_flags_are_usage_errors(
    flags: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--mission", MISSION, *flags]) == 2
    assert needle in capsys.readouterr().err


def test_a_bad_mission_is_reported_line_by_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x", "fleet": {"count": 0, "layout": {"kind": "grid"}}}')
    assert main(["--mission", str(bad)]) == 2
    assert "fleet.count: must be >= 1, got 0" in capsys.readouterr().err


def test_udp_addresses() -> None:
    assert udp_address("udp:127.0.0.1:14540") == ("127.0.0.1", 14540)
    assert udp_address("localhost:14550") == ("localhost", 14550)
    assert udp_address("udpin:0.0.0.0:14540") == ("0.0.0.0", 14540)


@pytest.mark.parametrize(
    "text", ["tcp:127.0.0.1:5760", "udpout:10.0.0.2:14550", "serial:/dev/ttyACM0:57600"]
)
def test_other_link_kinds_are_a_usage_error_naming_the_accepted_forms(text: str) -> None:
    """Issue 12: `--listen tcp:...` reported 'cannot bind udp:tcp:...' and exited 1 at bind."""
    with pytest.raises(
        argparse.ArgumentTypeError, match=r"expected udp:HOST:PORT, udpin:HOST:PORT or HOST:PORT"
    ):
        udp_address(text)


def test_system_ids_fill_networks_in_order_and_each_network_has_its_port() -> None:
    placed = slots(600)
    assert [(s.network, s.sysid) for s in placed[:2]] == [(0, 1), (0, 2)]
    assert (placed[253].network, placed[253].sysid) == (0, 254)
    assert (placed[254].network, placed[254].sysid) == (1, 1)
    assert (placed[599].network, placed[599].sysid) == (2, 92)
    assert len({(s.network, s.sysid) for s in placed}) == 600
    assert all(1 <= s.sysid <= 254 for s in placed)
    assert network_address(("127.0.0.1", 14540), 2) == ("127.0.0.1", 14542)
    with pytest.raises(ValueError, match="ids_per_network"):
        slots(3, 255)


def test_an_empty_signing_passphrase_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--mission", MISSION, "--signing-passphrase", ""]) == 2
    assert "--signing-passphrase: must not be empty" in capsys.readouterr().err


@pytest.mark.parametrize("flag", ["--connect", "--gcs"])
def test_a_host_that_does_not_resolve_is_named(
    flag: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--mission", MISSION, flag, "udp:no-such-host.invalid:14540"]) == 2
    assert f"{flag}: cannot resolve host 'no-such-host.invalid'" in capsys.readouterr().err


def test_the_vehicles_bind_where_the_route_to_swarmd_leaves_this_host() -> None:
    """Issue 12: with swarmd on another host (--connect udp:10.200.0.2:...), the vehicles bound
    to swarmd's own address and sim-autopilot died with EADDRNOTAVAIL; on loopback they stay on
    loopback (tests/integration/test_netns_faults.py flies the other case)."""
    assert local_address(("127.0.0.1", 14540)) == "127.0.0.1"
    assert local_address(("127.0.0.2", 14540)) in {"127.0.0.1", "127.0.0.2"}
