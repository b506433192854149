"""swarmd compiles every law a live mission calls before it arms a vehicle (`prepare`, run
while the fleet is discovered): one that compiles, or only loads from the disk cache, inside
the mission stalls a tick, and at 4x a quarter of a wall second without setpoints is PX4's
offboard loss for the whole fleet (the first `make demo`: all 25 out of OFFBOARD at 2.1 s).

A law compiled once stays compiled in the process, so this file checks it in a process of its
own (a subprocess): the laws the mission compiles after `prepare` are the ones it missed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json
from swarmd import cache
cache.enable()
from swarmd.core import jit
from swarmd.daemon.tick import prepare
from tests.fakes import Harness
from tests.integration.small import small_mission

def compiled():
    return {f"{d.py_func.__module__}.{d.py_func.__qualname__}": len(d.signatures)
            for d in jit._LAWS}

prepare()
before = compiled()

async def script(h):
    await h.sleep(3.0)

Harness(small_mission("prepared", 60.0)).fly(script)
after = compiled()
print(json.dumps({"compiled": jit.COMPILED,
                  "late": sorted(k for k, n in after.items() if n > before.get(k, 0))}))
"""


def test_no_law_compiles_in_the_mission_after_prepare() -> None:
    run = subprocess.run(
        [sys.executable, "-c", PROBE],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout.strip().splitlines()[-1])
    if result["compiled"]:
        assert result["late"] == []
