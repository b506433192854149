"""The one compiler switch of the model: every law is a numba function, written once.

`njit` compiles a law in nopython mode and registers it, so that `cache_in` can point all of
them at a disk cache by one explicit call at a program's start (swarmd.cache.enable, never at
import). Without that call each law compiles once per process (tens of seconds) and runs the
same.

Debugging: run with NUMBA_DISABLE_JIT=1 (`swarmd simulate --uncompiled` sets it) and every law is
the plain Python function it was written as, to step through with a debugger (slowly).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

COMPILED: bool = not numba.config.DISABLE_JIT  # type: ignore[attr-defined]  # no stubs
"""False when NUMBA_DISABLE_JIT=1: the laws run as plain Python."""

_OPTIONS: dict[str, Any] = {"nogil": True, "fastmath": False, "error_model": "numpy"}
_LAWS: list[Any] = []
_cache_dir: str | None = None


def njit(fn: F) -> F:
    """Compile `fn` (nopython, no fast-math: results are bit-reproducible) and register it."""
    if not COMPILED:
        return fn
    dispatcher = numba.njit(**_OPTIONS)(fn)
    _LAWS.append(dispatcher)
    if _cache_dir is not None:
        dispatcher.enable_caching()
    return dispatcher  # type: ignore[no-any-return]


def cache_in(folder: str) -> None:
    """Point numba's disk cache at `folder` (which must be writable) and cache every law in it
    from now on, those already registered included (a law compiled before is not cached)."""
    global _cache_dir  # noqa: PLW0603  # one cache per process, set by the program's edge
    numba.config.CACHE_DIR = folder  # type: ignore[attr-defined]
    _cache_dir = folder
    for dispatcher in _LAWS:
        dispatcher.enable_caching()
