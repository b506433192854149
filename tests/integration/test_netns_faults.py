"""The fleet and swarmd as two hosts on a lossy network: each in its own network namespace
(`ip netns`), joined by a veth pair (fleet 10.200.0.1, swarmd 10.200.0.2), swarmd reaching the
fleet over its own address. The loss is the kernel's, not the program's: nftables in the
fleet's namespace drops datagrams at random both ways (`numgen random`), counting them.

This kernel has no sch_netem (tc: "Specified qdisc kind is unknown") and no tc classifiers, so
latency cannot be the network's here: it is injected by sim-autopilot (`--latency-ms`), tested
in test_fleet_udp.py. Needs root, `ip` (iproute2) and `nft` (nftables): without them the test
skips loudly, and under CI (CI=true, whose script installs both) it fails instead.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.integration.live import wait_for_line
from tests.integration.small import small_mission_data

pytestmark = pytest.mark.integration

FLEET_IP, SWARMD_IP = "10.200.0.1", "10.200.0.2"
PORT = 14540
LOSS_PCT = 10  # each way: well inside what the mission flies through (benchmarks/faults.py)
SCALE = "4"
TIMEOUT = 180.0  # wall s for the whole flight, bring-up included


def _require_netns() -> None:
    """Root, ip and nft; skip loudly without them, but fail under CI."""
    missing = [tool for tool in ("ip", "nft") if shutil.which(tool) is None]
    why = None
    if os.geteuid() != 0:
        why = "NETWORK NAMESPACES UNAVAILABLE: not root (ip netns needs CAP_SYS_ADMIN)"
    elif missing:
        why = (
            f"NETWORK NAMESPACES UNAVAILABLE: {', '.join(missing)} not found; install "
            "iproute2 and nftables (apt-get install iproute2 nftables)"
        )
    if why is None:
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"{why} (CI=true: a missing tool is a failure, not a skip)")
    pytest.skip(why)


def _sh(*args: str) -> str:
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


@pytest.fixture
def hosts() -> Iterator[tuple[str, str]]:
    """Two namespaces joined by a veth pair; removed afterwards."""
    _require_netns()
    tag = f"{os.getpid() % 100000}"
    fleet, swarmd = f"swf-fleet-{tag}", f"swf-swarmd-{tag}"
    veth_f, veth_s = f"vf{tag}", f"vs{tag}"
    try:
        _sh("ip", "netns", "add", fleet)
        _sh("ip", "netns", "add", swarmd)
        _sh("ip", "link", "add", veth_f, "type", "veth", "peer", "name", veth_s)
        for ns, dev, ip in ((fleet, veth_f, FLEET_IP), (swarmd, veth_s, SWARMD_IP)):
            _sh("ip", "link", "set", dev, "netns", ns)
            _sh("ip", "-n", ns, "addr", "add", f"{ip}/24", "dev", dev)
            _sh("ip", "-n", ns, "link", "set", dev, "up")
            _sh("ip", "-n", ns, "link", "set", "lo", "up")
        yield fleet, swarmd
    finally:
        for ns in (fleet, swarmd):  # deleting a namespace deletes its end of the veth pair
            subprocess.run(["ip", "netns", "del", ns], check=False, capture_output=True)


def _impair(fleet: str) -> None:
    """Drop LOSS_PCT % of the datagrams each way between the fleet and swarmd, counted."""
    rules = f"""
table inet loss {{
    chain out {{
        type filter hook output priority 0; policy accept;
        ip daddr {SWARMD_IP} udp dport {PORT} numgen random mod 100 < {LOSS_PCT} counter drop
    }}
    chain in {{
        type filter hook input priority 0; policy accept;
        ip saddr {SWARMD_IP} udp sport {PORT} numgen random mod 100 < {LOSS_PCT} counter drop
    }}
}}
"""
    subprocess.run(
        ["ip", "netns", "exec", fleet, "nft", "-f", "-"],
        input=rules,
        check=True,
        capture_output=True,
        text=True,
    )


def _dropped(fleet: str) -> dict[str, int]:
    """Packets the kernel dropped, per chain, from the rules' counters."""
    out = _sh("ip", "netns", "exec", fleet, "nft", "list", "table", "inet", "loss")
    counts, chain = {}, ""
    for line in out.splitlines():
        if m := re.match(r"\s*chain (\w+)", line):
            chain = m.group(1)
        elif m := re.search(r"counter packets (\d+)", line):
            counts[chain] = int(m.group(1))
    return counts


def test_the_mission_gathers_across_a_lossy_network_between_two_hosts(
    hosts: tuple[str, str], tmp_path: Path
) -> None:
    """Four UAVs forage to a near target with 10 % of the datagrams dropped by the kernel each
    way from the moment the mission starts (bring-up over a clean link: a command unacknowledged
    three times is not retried, which is another item of issue 12); the fleet and swarmd share
    no address but the link's."""
    fleet, swarmd = hosts
    data = small_mission_data("netns-loss", duration=120.0)
    data["target"]["position"] = [20.0, 20.0]
    mission = tmp_path / "netns-loss.json"
    mission.write_text(json.dumps(data))
    out = tmp_path / "out"
    sim = subprocess.Popen(
        ["ip", "netns", "exec", fleet, sys.executable, "-m", "sim_autopilot.cli",
         "--mission", str(mission), "--connect", f"udp:{SWARMD_IP}:{PORT}", "--time-scale", SCALE],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        run = subprocess.Popen(
            ["ip", "netns", "exec", swarmd, sys.executable, "-m", "swarmd.cli", "run",
             "--mission", str(mission), "--listen", f"udp:{SWARMD_IP}:{PORT}", "--out", str(out),
             "--time-scale", SCALE, "--no-figures"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            wait_for_line(run, "mission starts", timeout=TIMEOUT)
            _impair(fleet)
            _, run_err = run.communicate(timeout=TIMEOUT)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait()
        dropped = _dropped(fleet)
    finally:
        sim.terminate()
        _, sim_err = sim.communicate(timeout=30)
    assert run.returncode == 0, run_err[-2000:] + sim_err[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ended"] == "gathered on the target", metrics["events"]
    assert metrics["survivors"] == metrics["vehicles_flown"] == 4
    # The kernel dropped datagrams both ways; sim-autopilot itself impaired nothing.
    assert dropped["out"] > 0
    assert dropped["in"] > 0
    assert "fault_dropped=0" in sim_err.splitlines()[-1]


@pytest.mark.parametrize("ci", ["true", None])
def test_missing_tools_skip_loudly_but_fail_under_ci(
    monkeypatch: pytest.MonkeyPatch, ci: str | None
) -> None:
    monkeypatch.setattr(shutil, "which", lambda _: None)
    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    outcome = pytest.fail.Exception if ci == "true" else pytest.skip.Exception
    with pytest.raises(outcome, match="NETWORK NAMESPACES UNAVAILABLE") as info:
        _require_netns()
    assert ("a failure, not a skip" in str(info.value)) == (ci == "true")
