"""`swarmd demo` waits for sim-autopilot to say its fleet is served (its laws compiled) before
the daemon looks for it; a fleet process that dies first is a clear error naming its log."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from swarmd.daemon.demo import FLEET_READY, wait_fleet
from swarmd.errors import LinkError


def child(code: str, log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as sink:
        return subprocess.Popen([sys.executable, "-c", code], stdout=sink, stderr=sink)


def test_the_demo_waits_for_the_fleet_to_be_served(tmp_path: Path) -> None:
    log = tmp_path / "sim.log"
    code = (
        "import sys, time; print('compiling', file=sys.stderr, flush=True); time.sleep(0.5); "
        f"print('INFO sim_autopilot.fleet: {FLEET_READY}: 4 vehicles', file=sys.stderr); "
        "time.sleep(30)"
    )
    proc = child(code, log)
    try:
        wait_fleet(proc, log, timeout=20.0)
        assert FLEET_READY in log.read_text()
        assert proc.poll() is None
    finally:
        proc.kill()
        proc.wait()


def test_a_fleet_that_exits_before_serving_names_its_log(tmp_path: Path) -> None:
    log = tmp_path / "sim.log"
    proc = child("import sys; sys.exit(3)", log)
    with pytest.raises(LinkError, match=r"exited with code 3 before serving its fleet: .*sim\.log"):
        wait_fleet(proc, log, timeout=20.0)
