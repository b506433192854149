"""Nothing lost when swarmd dies: killed with SIGKILL mid-flight, its outputs are rebuilt by
`swarmd report DIR` from what it left on disk, and agree with the flight's tlog; a swarmd started
again on the fleet in the air takes it back and finishes the mission, in a folder of its own,
the first run's tlog untouched. Real processes over UDP on 127.0.0.1."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from swarmd.daemon.demo import free_ports
from swarmd.daemon.ticklog import read
from swarmd.geodesy import Geodesy
from swarmd.mavlink import mavutil
from swarmd.mission import load_mission
from tests.integration.live import wait_for_line

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "fig12-close.json"
SCALE = "5"


def _swarmd(port: int, out: Path) -> list[str]:
    return [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(MISSION),
            "--listen", f"udp:127.0.0.1:{port}", "--out", str(out), "--time-scale", SCALE,
            "--no-gcs", "--no-figures", "--discovery-timeout", "300"]  # fmt: skip


def _positions(tlog: Path) -> tuple[dict[int, list[tuple[float, float, float, float]]], float]:
    """Per vehicle system id, its GLOBAL_POSITION_INTs as (stamp, lat, lon, amsl); and the
    stamp of the tlog's last frame."""
    log = mavutil.mavlink_connection(str(tlog))
    out: dict[int, list[tuple[float, float, float, float]]] = {}
    last = 0.0
    try:
        while (msg := log.recv_match()) is not None:
            last = msg._timestamp
            if msg.get_type() == "GLOBAL_POSITION_INT" and msg.get_srcSystem() != 255:
                out.setdefault(msg.get_srcSystem(), []).append(
                    (msg._timestamp, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1e3)
                )
    finally:
        log.close()
    return out, last


def test_a_killed_swarmd_is_rebuilt_from_disk_and_a_restart_finishes_in_its_own_folder(
    tmp_path: Path,
) -> None:
    port = free_ports(1, 20540)
    out = tmp_path / "out"
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(MISSION),
         "--connect", f"udp:127.0.0.1:{port}", "--time-scale", SCALE],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        run = subprocess.Popen(
            _swarmd(port, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        try:
            wait_for_line(run, "mission starts")
            time.sleep(2.0)
        finally:
            run.kill()  # SIGKILL: no handler, no flush, no outputs
            run.communicate(timeout=30)
        assert run.returncode == -signal.SIGKILL
        assert not (out / "metrics.json").exists()
        flown = (out / "flight.tlog").read_bytes()

        report = subprocess.run(
            [sys.executable, "-m", "swarmd.cli", "report", str(out)],
            capture_output=True, text=True, timeout=180, check=False,
        )  # fmt: skip
        assert report.returncode == 0, report.stdout + report.stderr

        again = subprocess.run(
            _swarmd(port, out), capture_output=True, text=True, timeout=240, check=False
        )
        assert again.returncode == 0, again.stdout + again.stderr
    finally:
        sim.terminate()
        sim.wait(timeout=30)

    # The rebuilt outputs hold the flight as far as it was flown.
    journal = read(out / "ticks.jsonl")
    assert journal.ended is None  # killed: no end line
    assert len(journal.ticks) >= 20  # 2 s of wall at 5x, 10 Hz: about 100
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ended"] is None
    assert metrics["steps"] == len(journal.ticks)
    assert metrics["fleet_size"] == 4
    assert metrics["vehicles_flown"] == 4
    assert sorted(metrics["system_ids"]) == [1, 2, 3, 4]
    assert metrics["min_separation"] is not None
    assert metrics["telemetry"] is None  # not on disk: said, not invented
    assert "telemetry" in metrics["rebuilt"]["unknown"]
    for name in ("trajectories.png", "timeseries.png"):
        assert (out / name).stat().st_size > 0, name
    with np.load(out / "trajectory.npz") as npz:
        t, pose = npz["t"], npz["fleet_pose"]
    assert t.size == len(journal.ticks)
    assert t[-1] == pytest.approx(journal.ticks[-1].t)
    assert metrics["sim_time_s"] == pytest.approx(t.size * 0.1)

    # ... and agree with the tlog: the journal's last tick within a second of the tlog's last
    # frame (the kill: both lose at most their last buffered moment), and every vehicle's pose
    # at the last ticks the tlog holds its newest GLOBAL_POSITION_INT then.
    positions, last_frame = _positions(out / "flight.tlog")
    assert abs(last_frame - journal.ticks[-1].unix) <= 1.0
    geodesy = Geodesy.of(load_mission(MISSION))
    logged = [k for k, tick in enumerate(journal.ticks) if tick.unix <= last_frame]
    assert len(logged) >= 10
    for k in logged[-10:]:
        stamp = journal.ticks[k].unix
        for i, (_, sysid) in enumerate(journal.keys):
            before = [p for p in positions[sysid] if p[0] <= stamp + 1e-6]
            _, lat, lon, _ = before[-1]
            xy = geodesy.world(np.array([lat]), np.array([lon]))[0]
            assert np.allclose(pose[k, i, :2], xy, atol=1e-3), (k, sysid)

    # The restart took the fleet back and finished, in DIR/run-2; the first flight is intact.
    assert "ended: gathered on the target" in again.stdout, again.stdout
    assert "4/4 vehicles flown" in again.stdout
    assert "holds an earlier run's" in again.stderr
    assert (out / "flight.tlog").read_bytes() == flown
    second = json.loads((out / "run-2" / "metrics.json").read_text())
    assert second["ended"] == "gathered on the target"
    assert read(out / "run-2" / "ticks.jsonl").ended == "gathered on the target"
