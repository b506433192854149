"""Where a sweep's runs are flown: one after another in this process, on a
`concurrent.futures.ProcessPoolExecutor`, or on Dask distributed (a `LocalCluster` of
single-threaded workers, one per core, or a running cluster by its scheduler's address). Every
engine warms each worker once before its tasks (the compiled laws loaded from numba's disk
cache, which workers on one machine share since its folder is named by the laws' source hash:
swarmd.cache; local workers are forked from this process once it is warm) and yields the rows
as the runs finish; a run that fails is a row with its error."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any, Protocol

from swarmd.mission import Mission
from swarmd.sweep.grid import Run
from swarmd.sweep.run import Row, fly, row_of, warm

ENGINES = ("dask", "processes", "serial")


def cores() -> int:
    """The cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _lost(run: Run, exc: BaseException) -> Row:
    """The row of a run whose worker failed under it (the run's own errors are caught there)."""
    return row_of(run, None, 0.0, f"{type(exc).__name__}: {exc}")


Started = Callable[[str | None], None]
"""Called once the engine's workers are up and warm, with Dask's dashboard address if any."""


def _quiet(_dashboard: str | None) -> None:
    """No one to tell that the engine started."""


class Engine(Protocol):
    """Flies runs; `rows` yields one row per run, in completion order."""

    def rows(self, runs: list[Run], started: Started = _quiet) -> Iterator[Row]: ...


@dataclass
class Serial:
    """Every run in this process, in run order."""

    def rows(self, runs: list[Run], started: Started = _quiet) -> Iterator[Row]:
        if runs:
            warm(runs[0].mission)
        started(None)
        for run in runs:
            yield fly(run)


def _warm_worker(mission: Mission) -> None:
    warm(mission)


@dataclass
class Processes:
    """A ProcessPoolExecutor of `workers` processes, each warmed by its initializer."""

    workers: int

    def rows(self, runs: list[Run], started: Started = _quiet) -> Iterator[Row]:
        if not runs:
            return
        warm(runs[0].mission)  # here first: on Linux the pool forks this process
        with ProcessPoolExecutor(
            self.workers, initializer=_warm_worker, initargs=(runs[0].mission,)
        ) as pool:
            started(None)
            futures: dict[Future[Row], Run] = {pool.submit(fly, run): run for run in runs}
            try:
                for done in as_completed(futures):
                    exc = done.exception()
                    yield _lost(futures[done], exc) if exc is not None else done.result()
            finally:
                for future in futures:
                    future.cancel()


def _local_method() -> str:
    """How a LocalCluster starts its workers: forked from this process where the platform can
    (they begin with distributed, swarmd and the loaded laws in memory, a fraction of a second),
    else spawned (each worker imports distributed and swarmd afresh: about 8 s for two workers
    on a busy 2-core machine, a quarter of a 200-run sweep of fig10)."""
    return "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"


WORKER_CONFIG: dict[str, Any] = {
    "distributed": {
        "worker": {"profile": {"enabled": False}},
        "admin": {"system-monitor": {"interval": "2s", "gil": {"enabled": False}}},
    }
}
"""A LocalCluster's workers, quietened for short CPU-bound tasks: Dask's statistical profiler
takes the GIL from the run every 10 ms to walk its stack, and the system monitor samples twice
a second. On 2 cores, with the scheduler and client sharing them, the profiler alone cost a
sixth of a 200-run fig10 sweep (1.5x serial with it, 1.8-1.9x without). Workers of a cluster
by address are set up by whoever starts them: `DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False
dask worker ...` (README)."""


@dataclass
class Dask:
    """Dask distributed: a LocalCluster of `workers` single-threaded worker processes, or the
    cluster whose scheduler is at `address`. Each run is one task."""

    workers: int
    address: str | None = None
    _stack: ExitStack = field(default_factory=ExitStack, repr=False)

    def _client(self) -> Any:
        import dask  # noqa: PLC0415 (imported by its engine only)
        from distributed import Client, LocalCluster  # noqa: PLC0415

        if self.address is not None:
            return self._stack.enter_context(Client(self.address, timeout="30s"))
        with dask.config.set({"distributed.worker.multiprocessing-method": _local_method()}):
            cluster = self._stack.enter_context(
                LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",
                    # Each worker's whole config (its nanny merges only the top level).
                    config=dask.config.merge(dask.config.config, WORKER_CONFIG),
                )
            )
        return self._stack.enter_context(Client(cluster))

    def rows(self, runs: list[Run], started: Started = _quiet) -> Iterator[Row]:
        from distributed import as_completed as dask_completed  # noqa: PLC0415

        if not runs:
            return
        if self.address is None:
            warm(runs[0].mission)  # here first: forked workers start with the laws loaded
        with self._stack:
            client = self._client()
            client.run(warm, runs[0].mission)  # every worker, once, before the tasks
            started(client.dashboard_link)
            # Keys of their own (pure=False): another study on the same cluster may have runs
            # of the same id (axis values and seed) on another base mission.
            futures = client.map(fly, runs, pure=False)
            by_key = {f.key: run for f, run in zip(futures, runs, strict=True)}
            try:
                # Results come with their futures, gathered in batches by the client's loop: a
                # round trip per result (`done.result()`) cost a fifth of a 200-run fig10 sweep
                # on 2 cores, where the scheduler and the client share the cores with the runs.
                results = dask_completed(futures, with_results=True, raise_errors=False)
                for done, result in results:
                    if done.status == "finished":
                        yield result
                    else:
                        yield _lost(by_key[done.key], done.exception())
                    done.release()
            finally:
                client.cancel(futures)


def make_engine(name: str, workers: int | None, address: str | None) -> Engine:
    """The engine by its name (`ENGINES`); `workers` defaults to the cores."""
    k = workers or cores()
    if name == "serial":
        return Serial()
    if name == "processes":
        return Processes(k)
    return Dask(k, address)
