"""Compiled (numba) twins of the core's hottest laws, tested equal to the numpy reference in
swarmd.core. The core never imports this package; the simulator and the daemon choose it.

Compiled code is cached on disk, in a folder named by a hash of this package's sources: numba's
own cache only notices a change to the file of the function it compiled, not to the kernels
that function calls from other files, and would run a stale kernel. NUMBA_CACHE_DIR, if set,
is used as it is."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

_HERE = Path(__file__).resolve().parent


def _cache_dir() -> str:
    digest = hashlib.sha256()
    for source in sorted(_HERE.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "swarmd" / f"numba-{digest.hexdigest()[:16]}")


if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = _cache_dir()  # type: ignore[attr-defined]  # numba has no stubs
