"""`swarmd demo` waits for sim-autopilot to say its fleet is served (its laws compiled) before
the daemon looks for it; a fleet process that dies first is a clear error naming its log. Its
clock is one a 2-core laptop keeps, and it says when the machine did not."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from swarmd.cli.demo import TIME_SCALE, late_hint
from swarmd.cli.main import build_parser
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


def test_the_demo_defaults_to_a_clock_a_two_core_laptop_keeps() -> None:
    parser = build_parser()
    args = parser.parse_args(["demo"])
    assert args.time_scale == TIME_SCALE == 2.0


@pytest.mark.parametrize(
    ("late", "hint"),
    [
        (0.0, None),
        (0.1, None),
        (0.43, "43% of the ticks were late: this machine (with what else it runs) did not keep 2x"),
        (None, None),
    ],
)
def test_the_demo_says_when_the_machine_did_not_keep_its_clock(
    tmp_path: Path, late: float | None, hint: str | None
) -> None:
    metrics = tmp_path / "metrics.json"
    metrics.write_text(json.dumps({"late_tick_fraction": late}))
    said = late_hint(metrics, 2.0)
    if hint is None:
        assert said is None
    else:
        assert said is not None
        assert hint in said
        assert said.endswith("try --time-scale 1")
    assert late_hint(tmp_path / "missing.json", 2.0) is None
