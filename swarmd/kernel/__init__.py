"""Compiled (numba) twins of the core's hottest laws, tested equal to the numpy reference in
swarmd.core. The core never imports this package; the simulator and the daemon choose it.

Compiled code is cached on disk, in a folder named by a hash of this package's sources: numba's
own cache only notices a change to the file of the function it compiled, not to the kernels
that function calls from other files, and would run a stale kernel. The folder is under
$XDG_CACHE_HOME (or ~/.cache), else the temporary directory; NUMBA_CACHE_DIR, if set, is used as
it is. Where nothing is writable the kernels compile at every start (seconds) and run the same.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numba

_HERE = Path(__file__).resolve().parent


def _digest() -> str:
    digest = hashlib.sha256()
    for source in sorted(_HERE.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()[:16]


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            return True
    except OSError:
        return False


def _cache() -> bool:
    """Point numba's cache at a writable folder; whether there is one."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        return _writable(Path(given))
    home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    for base in (home, Path(tempfile.gettempdir())):
        folder = base / "swarmd" / f"numba-{_digest()}"
        if _writable(folder):
            numba.config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]  # no stubs
            return True
    return False


CACHE = _cache()
