"""`swarmd run` against sim-autopilot, both processes, when the whole fleet dies mid-flight (the
issue's report: swarmd flew on to the duration, said "landed", exited 0): the mission ends
"fleet lost", is never said landed, and the run exits 1."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmd.daemon.demo import free_ports
from tests.integration.live import wait_for_line
from tests.integration.small import small_mission_data

pytestmark = pytest.mark.integration

SCALE = "5"


def test_a_fleet_killed_mid_flight_is_lost_not_landed_and_the_run_fails(tmp_path: Path) -> None:
    port = free_ports(1, 19540)
    mission = tmp_path / "killed.json"
    mission.write_text(json.dumps(small_mission_data("killed", 120.0)))
    out = tmp_path / "out"
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(mission),
         "--connect", f"udp:127.0.0.1:{port}", "--time-scale", SCALE],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        run = subprocess.Popen(
            [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(mission),
             "--listen", f"udp:127.0.0.1:{port}", "--out", str(out), "--time-scale", SCALE,
             "--no-figures", "--no-gcs"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        wait_for_line(run, "mission starts", 60.0)
        time.sleep(1.0)
        sim.kill()  # every vehicle at once, as a process killed
        stdout, stderr = run.communicate(timeout=90)
    finally:
        sim.kill()
        sim.wait(timeout=30)
        if run.poll() is None:
            run.kill()
    assert run.returncode == 1, stdout + stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ended"].startswith("fleet lost at "), metrics["ended"]
    assert metrics["verdict"] == "aborted"
    assert metrics["reasons"] == [metrics["ended"]]
    assert metrics["landed"] == 0
    events = "\n".join(metrics["events"])
    assert "none of the 4 vehicles reported landing" in events
    assert "  landed" not in events
    assert metrics["steps"] < 600  # not flown on to the duration (1200 ticks)
