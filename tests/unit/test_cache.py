"""The compiled laws' disk cache (swarmd.cache.enable): the cache goes where it can be written, and
without any writable place the laws still compile and run (in a fresh process each, so that no
other test has compiled them first)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

CODE = (
    "import numpy as np; from swarmd import cache; "
    "from swarmd.core.clustering import components; "
    "from swarmd.core.neighbours import radius_graph; "
    "path = cache.enable(); cold = cache.cold(); "
    "g = radius_graph(np.array([[0.0, 0.0], [5.0, 0.0], [1.0, 0.0]]), 2.0); "
    "print(path is not None, components(g)[1], cold, cache.cold())"
)


@pytest.mark.parametrize("writable", [True, False])
def test_the_laws_run_with_or_without_a_writable_cache(tmp_path: Path, writable: bool) -> None:
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache") if writable else "/proc/no-such-dir"
    run = subprocess.run(
        [sys.executable, "-c", CODE], capture_output=True, text=True, timeout=300, env=env,
        check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    # Cold before the first law compiles; after it, cold only where nothing could be cached
    # (what `swarmd simulate` and `swarmd run` say "compiling the laws (once ...)" on).
    assert run.stdout.split() == [str(writable), "2", "True", str(not writable)]
    if writable:
        assert any((tmp_path / "cache").rglob("*.nbi"))  # the index of a cached law
