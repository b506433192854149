"""`swarmd sweep` end to end on real engines: a LocalCluster of two workers whose rows equal
`swarmd simulate` of the same mission and seed (and the serial and process-pool engines'
rows), a real cluster by address (a `dask scheduler` and two `dask worker` processes), and
`--resume` after the sweep process is killed with SIGKILL mid-way. Loopback only, bounded."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from swarmd.cli.main import main
from swarmd.sweep.grid import expand
from swarmd.sweep.metrics import ROW_METRICS
from swarmd.sweep.study import load_study
from tests.sweep_studies import FIG10, write_study

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
DASK = Path(sys.executable).parent / "dask"
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
VARIABLE = ("wall_time_s", "worker")  # the only cells that may differ between engines


def rows_of(out: Path) -> list[dict[str, Any]]:
    """runs.parquet's rows (run order)."""
    return pq.read_table(out / "runs.parquet").to_pylist()


def csv_ids(out: Path) -> list[str]:
    """The run ids in runs.csv, in the order written."""
    with (out / "runs.csv").open(newline="") as f:
        return [row["run_id"] for row in csv.DictReader(f)]


def fixed(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in row.items() if k not in VARIABLE} for row in rows]


def simulated(tmp_path: Path, count: int, seed: int, duration: float) -> dict[str, Any]:
    """metrics.json of `swarmd simulate` on fig10 with this fleet size, seed and duration (the
    mission written here by hand, not by the sweep's field paths)."""
    data = json.loads(FIG10.read_text())
    data["fleet"]["count"] = count
    data["duration"] = duration
    mission = tmp_path / f"fig10-{count}.json"
    mission.write_text(json.dumps(data))
    out = tmp_path / f"sim-{count}-{seed}"
    argv = ["simulate", str(mission), "--out", str(out), "--seed", str(seed)]
    assert main([*argv, "--no-figures", "--quiet"]) == 0
    metrics: dict[str, Any] = json.loads((out / "metrics.json").read_text())
    return metrics


def test_a_local_cluster_of_two_gives_swarmd_simulates_rows_as_every_engine(
    tmp_path: Path,
) -> None:
    study = write_study(tmp_path, axes={"fleet.count": [9, 16]}, seeds=2, duration=12.0)
    out = tmp_path / "dask"
    argv = ["sweep", str(study), "--out", str(out), "--quiet"]
    assert main([*argv, "--engine", "dask", "--workers", "2"]) == 0
    rows = rows_of(out)
    assert [(r["fleet.count"], r["seed"]) for r in rows] == [(9, 10), (9, 11), (16, 10), (16, 11)]
    assert all(r["error"] is None for r in rows)
    assert all(r["worker"].split(":")[1] != str(os.getpid()) for r in rows)  # on the workers
    for r in rows:
        want = simulated(tmp_path, r["fleet.count"], r["seed"], 12.0)
        assert {m: r[m] for m in ROW_METRICS} == {m: want[m] for m in ROW_METRICS}
    assert (out / "report.png").read_bytes()[:4] == b"\x89PNG"
    for engine in ("serial", "processes"):
        other = tmp_path / engine
        assert main(["sweep", str(study), "--out", str(other), "--quiet", "--engine", engine]) == 0
        assert fixed(rows_of(other)) == fixed(rows)


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


@contextlib.contextmanager
def dask_cluster(log: Path) -> Iterator[tuple[str, list[int]]]:
    """A `dask scheduler` and two `dask worker` processes (no nanny: a worker's pid is its
    process's) on loopback; yields the scheduler's address and the workers' pids once both
    workers have joined."""
    from distributed import Client  # noqa: PLC0415

    address = f"tcp://127.0.0.1:{_free_tcp_port()}"
    port = address.rsplit(":", 1)[1]
    procs: list[subprocess.Popen[bytes]] = []
    logs = [(log / f"dask-{i}.log").open("wb") for i in range(3)]
    try:
        procs.append(subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"],
            stdout=logs[0], stderr=subprocess.STDOUT, env=ENV,
        ))  # fmt: skip
        worker = [str(DASK), "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                  "--no-nanny", "--no-dashboard", "--death-timeout", "60"]  # fmt: skip
        procs += [
            subprocess.Popen(worker, stdout=logs[i], stderr=subprocess.STDOUT, env=ENV)
            for i in (1, 2)
        ]
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address, [p.pid for p in procs[1:]]
    finally:
        _stop(procs[::-1])
        for f in logs:
            f.close()


def test_a_running_cluster_by_address_flies_the_study(tmp_path: Path) -> None:
    study = write_study(tmp_path, axes={"fleet.count": [9, 16]}, seeds=2, duration=12.0)
    out = tmp_path / "cluster"
    with dask_cluster(tmp_path) as (address, pids):
        argv = ["sweep", str(study), "--out", str(out), "--quiet", "--scheduler", address]
        assert main(argv) == 0
    rows = rows_of(out)
    assert len(rows) == 4
    assert all(r["error"] is None for r in rows)
    assert {int(r["worker"].split(":")[1]) for r in rows} <= set(pids)
    serial = tmp_path / "serial"
    assert main(["sweep", str(study), "--out", str(serial), "--quiet", "--engine", "serial"]) == 0
    assert fixed(rows_of(serial)) == fixed(rows)


def test_resume_after_a_kill_repeats_no_run_and_loses_none(tmp_path: Path) -> None:
    study = write_study(tmp_path, axes={"fleet.count": [16, 25]}, seeds=10, duration=100.0)
    ids = [run.run_id for run in expand(load_study(study))]
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "swarmd.cli", "sweep", str(study), "--out", str(out), "--quiet"]
    proc = subprocess.Popen([*argv, "--engine", "serial"], env=ENV, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "runs.csv").exists() and len(csv_ids(out)) >= 3:
                break
            time.sleep(0.01)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        if proc.stderr is not None:
            proc.stderr.close()
    before = csv_ids(out)
    assert 3 <= len(before) < len(ids)  # killed mid-way
    refused = subprocess.run(
        [*argv, "--engine", "serial"], check=False, env=ENV, capture_output=True, timeout=120
    )
    assert refused.returncode == 2
    assert b"--resume" in refused.stderr
    resumed = subprocess.run(
        [*argv, "--engine", "dask", "--workers", "2", "--resume"],
        check=False, env=ENV, capture_output=True, timeout=300,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr.decode()
    after = csv_ids(out)
    assert after[: len(before)] == before
    assert sorted(after) == sorted(ids)  # none lost, none repeated
    assert [r["run_id"] for r in rows_of(out)] == ids  # parquet in run order
    assert f"{len(before)} already done, {len(ids) - len(before)} flown" in resumed.stdout.decode()
