"""A serving swarmd killed with SIGKILL while a queued mission flies, then started again on the
same folder, fleet and broker: the queue comes back from DIR/queue.json, the mission that was
flying is `aborted` ("swarmd restarted") on the retained `mission/status` rather than left
`flying` or forgotten, and the one that waited flies and is `done`. Real processes (sim-autopilot,
swarmd, mosquitto) on 127.0.0.1."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from swarmd.daemon.demo import free_ports
from swarmd.mqtt.settings import DEFAULT_SWARM_ID
from tests.integration.mosquitto import (
    Broker,
    Seen,
    Watcher,
    mosquitto_fixture,  # noqa: F401 (fixtures)
)

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
FLEET_MISSION = ROOT / "missions" / "fig12-close.json"
SCALE = "5"
FLIGHT_S = 240.0  # wall seconds, at most, for a mission to be flying or to end


def _mission(tmp: Path, name: str, **changes: Any) -> Path:
    data = json.loads(FLEET_MISSION.read_text())
    data.update(name=name, **changes)
    path = tmp / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


def _status(mission_id: str, state: str) -> Callable[[Seen], bool]:
    def match(seen: Seen) -> bool:
        if not seen.topic.endswith("/mission/status"):
            return False
        status = seen.json()
        return bool(status["id"] == mission_id and status["state"] == state)

    return match


async def _until(w: Watcher, match: Callable[[Seen], bool], what: str, since: int = 0) -> Seen:
    end = time.monotonic() + FLIGHT_S
    while time.monotonic() < end:
        for seen in w.seen[since:]:
            if match(seen):
                return seen
        await asyncio.sleep(0.1)
    raise AssertionError(f"never seen: {what}; seen {w.seen[since:]}")


def test_a_served_queue_survives_a_killed_swarmd(tmp_path: Path, mosquitto: Broker) -> None:
    port = free_ports(1, 21540)
    out = tmp_path / "out"
    first = _mission(tmp_path, "first", duration=3.0)
    one = _mission(tmp_path, "one", duration=600.0, target={"position": [900.0, 900.0]})
    two = _mission(tmp_path, "two", duration=4.0)
    swarmd = [sys.executable, "-m", "swarmd.cli", "run", "--serve", "--mqtt", mosquitto.url,
              "--mission", str(first), "--listen", f"udp:127.0.0.1:{port}", "--out", str(out),
              "--time-scale", SCALE, "--no-gcs", "--no-figures", "--discovery-timeout", "300",
              "--quiet"]  # fmt: skip

    def upload(path: Path, upload_id: str) -> None:
        done = subprocess.run(
            [sys.executable, "-m", "swarmd.cli", "upload", str(path), "--mqtt", mosquitto.url,
             "--id", upload_id],
            capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
        assert done.returncode == 0, done.stdout + done.stderr

    async def script() -> dict[str, Any]:
        seen: dict[str, Any] = {}
        async with Watcher(mosquitto, f"swarmd/{DEFAULT_SWARM_ID}/#") as w:
            with (tmp_path / "swarmd-1.log").open("w") as log:
                run = subprocess.Popen(swarmd, stdout=log, stderr=subprocess.STDOUT)
            try:
                await _until(w, lambda s: s.topic.endswith("/status") and s.payload == b'"online"',
                             "swarmd online")  # fmt: skip
                await asyncio.to_thread(upload, one, "q-1")
                await asyncio.to_thread(upload, two, "q-2")
                await _until(w, _status("q-1", "flying"), "q-1 flying")
                await asyncio.sleep(1.0)
            finally:
                run.kill()  # SIGKILL mid-flight
                run.wait(timeout=30)
            seen["killed"] = run.returncode
            seen["left"] = json.loads((out / "queue.json").read_text())
            mark = len(w.seen)
            with (tmp_path / "swarmd-2.log").open("w") as log:
                again = subprocess.Popen(swarmd, stdout=log, stderr=subprocess.STDOUT)
            try:
                seen["aborted"] = await _until(w, _status("q-1", "aborted"), "q-1 aborted", mark)
                await _until(w, _status("q-2", "flying"), "q-2 flying", mark)
                await _until(w, _status("q-2", "done"), "q-2 done", mark)
                seen["restarted"] = [s.json() for s in w.seen[mark:]
                                     if s.topic.endswith("/mission/status")]  # fmt: skip
            finally:
                again.send_signal(signal.SIGTERM)
                again.wait(timeout=60)
            seen["code"] = again.returncode
        return seen

    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(FLEET_MISSION),
         "--connect", f"udp:127.0.0.1:{port}", "--time-scale", SCALE],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        seen = asyncio.run(script())
    finally:
        sim.terminate()
        sim.wait(timeout=30)

    logs = "".join(p.read_text() for p in sorted(tmp_path.glob("swarmd-*.log")))
    assert seen["killed"] == -signal.SIGKILL
    left = seen["left"]  # what the kill left on disk: q-1 flying, q-2 waiting
    assert left["flying"] == "q-1"
    assert [u["id"] for u in left["waiting"]] == ["q-2"]
    assert seen["aborted"].json()["errors"] == ["swarmd restarted"]
    states = [(s["id"], s["state"]) for s in seen["restarted"]]
    assert ("q-1", "flying") not in states  # not flown again
    # Published before the bridge connects, only the newest retained status goes out: the one
    # that corrects the broker's stale `flying`, first of all this swarmd says.
    assert states[0] == ("q-1", "aborted")
    assert states.index(("q-2", "flying")) < states.index(("q-2", "done"))
    assert seen["code"] == 0, logs
    final = json.loads((out / "queue.json").read_text())
    assert final["waiting"] == []
    assert final["flying"] is None
    assert final["verdicts"] == {"q-1": "aborted", "q-2": "done"}
    assert (out / "q-1" / "ticks.jsonl").stat().st_size > 0  # the killed mission, reportable
    flown = json.loads((out / "run-2" / "q-2" / "metrics.json").read_text())
    assert flown["ended"] in ("duration", "gathered on the target")
    assert flown["vehicles_flown"] == 4
