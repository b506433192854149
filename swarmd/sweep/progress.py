"""A sweep's progress on stderr: a tqdm bar of runs done / total with the failures, runs per
second and time left (tqdm leaves it out when stderr is not a terminal), and the Dask dashboard's
address printed when there is one."""

from __future__ import annotations

import sys
from types import TracebackType

from tqdm import tqdm


class Progress:
    """The bar of one sweep; `done` runs were already in DIR (resumed)."""

    def __init__(self, total: int, done: int, *, enabled: bool) -> None:
        self.failures = 0
        self.enabled = enabled
        self._bar = tqdm(
            total=total,
            initial=done,
            desc="sweep",
            unit="run",
            file=sys.stderr,
            disable=None if enabled else True,
            dynamic_ncols=True,
        )
        self._bar.set_postfix(failed=0)

    def started(self, dashboard: str | None) -> None:
        """The engine is up: say where its dashboard is."""
        if dashboard and self.enabled:
            self._bar.write(f"dask dashboard: {dashboard}", file=sys.stderr)

    def finished(self, failed: bool) -> None:
        """One more run done (failed or not)."""
        self.failures += failed
        if failed:
            self._bar.set_postfix(failed=self.failures, refresh=False)
        self._bar.update(1)

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._bar.close()
