"""Where the compiled laws are cached on disk: set up by one explicit call at a program's start.

The folder is named by a hash of every compiled source (the core, the record's sums, the
simulator's loop): numba's own cache only notices a change to the file of the function it
compiled, not to the laws that function calls from other files, and would run a stale law. It
lives under $XDG_CACHE_HOME (or ~/.cache), else the temporary directory; NUMBA_CACHE_DIR, if
set, is used as it is. Where nothing is writable the laws compile at every start and run the
same.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from swarmd.core import jit

_PACKAGE = Path(__file__).resolve().parent
_COMPILED = ("core", "record", "sim")  # the packages that hold compiled code


def _digest() -> str:
    digest = hashlib.sha256()
    for part in _COMPILED:
        for source in sorted((_PACKAGE / part).rglob("*.py")):
            digest.update(str(source.relative_to(_PACKAGE)).encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()[:16]


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            return True
    except OSError:
        return False


_in_use: list[Path] = []  # the folder `enable` chose, for `cold`

COMPILING = "compiling the laws (once for this version of swarmd, about 40 s on 2 cores) ..."


def cold() -> bool:
    """Whether the laws will be compiled at their first use rather than loaded: they run
    compiled and the folder in use holds no compiled law yet (or there is none)."""
    if not jit.COMPILED:
        return False
    return not _in_use or not any(_in_use[-1].rglob("*.nbi"))


def enable(folder: Path | None = None) -> Path | None:
    """Cache the compiled laws on disk from now on; the folder used, or None if none is
    writable (or the laws run uncompiled)."""
    if not jit.COMPILED:
        return None
    if folder is not None:
        candidates = [folder]
    elif os.environ.get("NUMBA_CACHE_DIR"):
        candidates = [Path(os.environ["NUMBA_CACHE_DIR"])]
    else:
        name = f"numba-{_digest()}"
        home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        candidates = [home / "swarmd" / name, Path(tempfile.gettempdir()) / "swarmd" / name]
    for path in candidates:
        if _writable(path):
            jit.cache_in(str(path))
            _in_use.append(path)
            return path
    return None
