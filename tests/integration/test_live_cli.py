"""`swarmd run` and `swarmd demo` as an operator runs them: processes, signals, exit codes."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmd.daemon.demo import free_ports
from swarmd.mavlink import mavutil
from tests.integration.live import wait_for_line

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "fig12-close.json"
SCALE = "5"
HOLD = (4.0, 3.0)  # DO_SET_MODE params 2, 3 of PX4's AUTO.LOITER ("Hold")


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 0), (signal.SIGINT, 130)])
def test_a_signal_holds_every_vehicle_and_exits_cleanly(
    tmp_path: Path, sig: signal.Signals, code: int
) -> None:
    port = free_ports(1, 18540)
    out = tmp_path / "out"
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(MISSION),
         "--connect", f"udp:127.0.0.1:{port}", "--time-scale", SCALE],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        run = subprocess.Popen(
            [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(MISSION),
             "--listen", f"udp:127.0.0.1:{port}", "--out", str(out), "--time-scale", SCALE,
             "--no-figures"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        wait_for_line(run, "mission starts", 60.0)
        time.sleep(1.0)
        run.send_signal(sig)
        stdout, stderr = run.communicate(timeout=60)
    finally:
        sim.terminate()
        sim.wait(timeout=30)
    assert run.returncode == code, stdout + stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ended"] == f"signal {sig.name}"
    assert metrics["steps"] > 0
    # Every vehicle was told to hold, and said yes; nobody was told to land.
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    held, accepted, landing = set(), set(), set()
    while (msg := log.recv_match(type=["COMMAND_LONG", "COMMAND_ACK"])) is not None:
        if msg.get_type() == "COMMAND_LONG" and msg.command == 176:
            if (msg.param2, msg.param3) == HOLD:
                held.add(msg.target_system)
        elif msg.get_type() == "COMMAND_LONG" and msg.command == 21:
            landing.add(msg.target_system)
        elif msg.command == 176 and msg.result == 0:
            accepted.add(msg.get_srcSystem())
    log.close()
    assert held == {1, 2, 3, 4}
    assert accepted >= held
    assert not landing


def test_demo_flies_a_mission_in_one_command(tmp_path: Path) -> None:
    gcs = free_ports(1, 19550)
    out = tmp_path / "demo"
    run = subprocess.run(
        [sys.executable, "-m", "swarmd.cli", "demo", str(MISSION), "--time-scale", "10",
         "--out", str(out), "--gcs", f"udp:127.0.0.1:{gcs}", "--quiet"],
        capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    assert "QGroundControl" in run.stderr
    assert re.search(
        r"console    http://127\.0\.0\.1:\d+/  \(user operator, password \S+", run.stderr
    )
    assert "ended: gathered on the target" in run.stdout
    for name in ("metrics.json", "trajectory.npz", "trajectories.png", "timeseries.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "flight.tlog").stat().st_size > 0
    assert "sim-autopilot" in (out / "sim-autopilot.log").read_text()


def test_a_console_without_credentials_is_refused_before_anything_flies() -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SWARMD_WEB_")}
    run = subprocess.run(
        [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(MISSION), "--web", "0"],
        capture_output=True, text=True, timeout=60, check=False, env=env,
    )  # fmt: skip
    assert run.returncode == 2
    assert "the console needs credentials: set SWARMD_WEB_VIEWER and/or SWARMD_WEB_OPERATOR" in (
        run.stderr
    )


def test_run_without_vehicles_says_where_it_listened(tmp_path: Path) -> None:
    port = free_ports(1, 20540)
    run = subprocess.run(
        [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(MISSION),
         "--listen", f"udp:127.0.0.1:{port}", "--discovery-timeout", "0.5", "--quiet"],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert run.returncode == 1
    assert f"no vehicle heartbeat on udp:127.0.0.1:{port}" in run.stderr


@pytest.mark.parametrize(
    ("flag", "value", "says"),
    [
        ("--time-scale", "0", "--time-scale: must be in (0, 50]"),
        ("--time-scale", "fast", "--time-scale: must be a number"),
        ("--listen", "localhost", "--listen: expected udp:HOST:PORT"),
        ("--listen", "tcp:127.0.0.1:5760", "--listen: expected udp:HOST:PORT, udpin:HOST:PORT"),
        ("--ids-per-network", "255", "--ids-per-network: must be an integer in 1..254"),
        ("--discovery-timeout", "-1", "--discovery-timeout: must be in (0, 3600]"),
        ("--web", "127.0.0.1:99999", "--web: expected PORT or HOST:PORT with a port in 0..65535"),
    ],
)
def test_bad_flags_are_named(flag: str, value: str, says: str) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(MISSION), flag, value],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert run.returncode == 2
    assert says in run.stderr
