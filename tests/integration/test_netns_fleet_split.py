"""The fleet split over two hosts: the world's process (serving MAVLink network 0) in one
network namespace, a link process (network 1) in another, swarmd in a third, each host
joined to swarmd's by its own veth pair (world 10.201.1.1, links 10.201.2.1; swarmd
10.201.1.2 and 10.201.2.2, forwarding between them). swarmd reaches each fleet host at its
own address; the link process reaches the world across swarmd's host, as it would across a
router. Needs root and `ip` (the same check as test_netns_faults.py: skip loudly without, fail
under CI)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.integration.live import wait_for_line
from tests.integration.small import small_mission_data
from tests.integration.test_netns_faults import _require_netns, _sh

pytestmark = pytest.mark.integration

WORLD_IP, LINKS_IP = "10.201.1.1", "10.201.2.1"
SWARMD_WORLD_SIDE, SWARMD_LINKS_SIDE = "10.201.1.2", "10.201.2.2"
PORT = 14540
WORLD_PORT = 14600
SCALE = "4"
TIMEOUT = 180.0


@pytest.fixture
def hosts() -> Iterator[tuple[str, str, str]]:
    """Three namespaces: world, links, swarmd (the latter joined to each, forwarding)."""
    _require_netns()
    tag = f"{os.getpid() % 100000}"
    world, links, swarmd = f"sws-world-{tag}", f"sws-links-{tag}", f"sws-swarmd-{tag}"
    try:
        for ns in (world, links, swarmd):
            _sh("ip", "netns", "add", ns)
            _sh("ip", "-n", ns, "link", "set", "lo", "up")
        pairs = (
            (world, f"vw{tag}", WORLD_IP, f"sw{tag}", SWARMD_WORLD_SIDE),
            (links, f"vl{tag}", LINKS_IP, f"sl{tag}", SWARMD_LINKS_SIDE),
        )
        for ns, dev, ip, peer, peer_ip in pairs:
            _sh("ip", "link", "add", dev, "type", "veth", "peer", "name", peer)
            for n, d, a in ((ns, dev, ip), (swarmd, peer, peer_ip)):
                _sh("ip", "link", "set", d, "netns", n)
                _sh("ip", "-n", n, "addr", "add", f"{a}/24", "dev", d)
                _sh("ip", "-n", n, "link", "set", d, "up")
            _sh("ip", "-n", ns, "route", "add", "default", "via", peer_ip)
        _sh("ip", "netns", "exec", swarmd, "sysctl", "-q", "-w", "net.ipv4.ip_forward=1")
        yield world, links, swarmd
    finally:
        for ns in (world, links, swarmd):
            subprocess.run(["ip", "netns", "del", ns], check=False, capture_output=True)


def test_swarmd_flies_a_fleet_whose_links_are_on_two_hosts(
    hosts: tuple[str, str, str], tmp_path: Path
) -> None:
    world, links, swarmd = hosts
    data = small_mission_data("netns-split", duration=120.0, count=6)
    data["target"]["position"] = [20.0, 20.0]
    mission = tmp_path / "netns-split.json"
    mission.write_text(json.dumps(data))
    common = ["--mission", str(mission), "--ids-per-network", "3", "--time-scale", SCALE]
    sim = [sys.executable, "-m", "sim_autopilot.cli", *common,
           "--connect", f"udp:{SWARMD_WORLD_SIDE}:{PORT}"]  # fmt: skip
    owner = subprocess.Popen(
        ["ip", "netns", "exec", world, *sim, "--world-serve", f"tcp:{WORLD_IP}:{WORLD_PORT}",
         "--networks", "0:1"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    slice_ = subprocess.Popen(
        ["ip", "netns", "exec", links, *sim, "--world", f"tcp:{WORLD_IP}:{WORLD_PORT}",
         "--networks", "1:2", "--world-wait", "120"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    out = tmp_path / "out"
    seen = ""
    try:
        seen = wait_for_line(owner, "the simulated fleet is served: 6 vehicles", timeout=TIMEOUT)
        run = subprocess.run(
            ["ip", "netns", "exec", swarmd, sys.executable, "-m", "swarmd.cli", "run", *common,
             "--listen", f"udp:{SWARMD_WORLD_SIDE}:{PORT}", "--out", str(out),
             "--no-figures", "--no-gcs"],
            capture_output=True, text=True, timeout=TIMEOUT, check=False,
        )  # fmt: skip
    finally:
        for proc in (slice_, owner):
            proc.terminate()
        _, slice_err = slice_.communicate(timeout=30)
        _, owner_err = owner.communicate(timeout=30)
    assert run.returncode == 0, run.stderr[-2000:] + owner_err[-2000:] + slice_err[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ended"] == "gathered on the target", metrics["events"]
    assert metrics["survivors"] == metrics["vehicles_flown"] == 6
    # The world took the link host's slice from its own address, across swarmd's host.
    assert f"fleet slice 3:6 joined from ('{LINKS_IP}'" in seen + owner_err
    assert "fleet slice 3:6 served: 3 vehicles" in slice_err
