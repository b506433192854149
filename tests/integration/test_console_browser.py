"""The swarm console in a real browser (Chromium, headless) against real processes: a live
flight (sim-autopilot and `swarmd run --web`, over UDP on 127.0.0.1) and a replay (`swarmd
replay` of what `swarmd simulate` recorded). What the operator sees and does is checked through
the page: the vehicles it draws, the buttons it clicks, the answers it shows; what the vehicles
do is checked in their own heartbeats, as a ground station hears them."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmd.daemon.demo import free_ports
from swarmd.daemon.protocol import HOLD, OFFBOARD
from swarmd.web.replay import Replay, load
from tests.integration.browser import (
    CREDENTIALS,
    OPERATOR,
    VIEWER,
    Station,
    browser,
    console_url,
    page_of,
    require_chromium,
    sign_in,
)
from tests.integration.live import wait_for_line
from tests.integration.small import FLEET, small_mission_data

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
SCALE = "2"


def frame(page: Any) -> dict[str, Any]:
    return dict(page.evaluate("window.swarmdConsole.frame()") or {})


def wait_frame(page: Any, predicate: str, timeout: float = 30.0) -> dict[str, Any]:
    page.wait_for_function(
        f"(() => {{ const f = window.swarmdConsole && window.swarmdConsole.frame(); "
        f"return !!f && ({predicate}); }})()",
        timeout=timeout * 1000,
    )
    return frame(page)


def answered(page: Any, start: str, timeout: float = 30.0) -> str:
    """The daemon's answer in #cmd-answer, once it starts with `start`."""
    page.wait_for_function(
        f"document.querySelector('#cmd-answer').textContent.startsWith({json.dumps(start)})",
        timeout=timeout * 1000,
    )
    return str(page.text_content("#cmd-answer"))


@pytest.fixture
def live(tmp_path: Path) -> Iterator[tuple[str, Station, subprocess.Popen[str]]]:
    """A small fleet flying under `swarmd run --web`, its console's URL, a ground station."""
    require_chromium()
    port = free_ports(1, 21540)
    gcs = Station(free_ports(1, 22550))
    mission = tmp_path / "console.json"
    mission.write_text(json.dumps(small_mission_data("console", 400.0)))
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(mission),
         "--connect", f"udp:127.0.0.1:{port}", "--time-scale", SCALE],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    run = subprocess.Popen(
        [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(mission),
         "--listen", f"udp:127.0.0.1:{port}", "--out", str(tmp_path / "out"),
         "--time-scale", SCALE, "--no-figures", "--gcs", f"udp:127.0.0.1:{gcs.port}",
         "--web", "127.0.0.1:0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, **CREDENTIALS},
    )  # fmt: skip
    try:
        url = console_url(run)
        wait_for_line(run, "mission starts", 60.0)
        yield url, gcs, run
    finally:
        for proc in (run, sim):
            if proc.poll() is None:
                proc.terminate()
        for proc in (run, sim):
            try:
                proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
        gcs.close()


def test_an_operator_watches_holds_resumes_and_cannot_upload_a_bad_mission(
    live: tuple[str, Station, subprocess.Popen[str]], tmp_path: Path
) -> None:
    url, gcs, run = live
    errors: list[str] = []
    with browser() as b:
        page = page_of(b, errors)
        sign_in(page, url, OPERATOR)
        first = wait_frame(page, f"f.n === {FLEET}")
        assert page.text_content("#role") == "operator"
        moved = wait_frame(page, f"f.t > {first['t'] + 2} && f.n === {FLEET}")
        shift = np.hypot(np.subtract(moved["x"], first["x"]), np.subtract(moved["y"], first["y"]))
        assert (shift > 0.2).all(), shift  # every UAV drawn where it flew
        gcs.wait(OFFBOARD, FLEET)

        page.click("#cmd-hold")
        page.wait_for_function(
            "document.querySelector('#cmd-answer').textContent.includes('accepted')"
        )
        assert page.text_content("#cmd-answer") == "hold: accepted"
        gcs.wait(HOLD, FLEET)  # the vehicles' own heartbeats: PX4's Hold
        page.wait_for_function("document.querySelector('#state').textContent === 'held'")

        page.click("#cmd-resume")
        page.wait_for_function(
            "document.querySelector('#cmd-answer').textContent.startsWith('resume: accepted')"
        )
        gcs.wait(OFFBOARD, FLEET)
        page.wait_for_function("document.querySelector('#state').textContent === 'flying'")

        bad = json.loads((ROOT / "missions" / "attack.json").read_text())
        bad["fleet"]["count"] = 0
        bad["predators"]["r_down"] = -1
        path = tmp_path / "bad-mission.json"
        path.write_text(json.dumps(bad))
        page.set_input_files("#upload-file", str(path))
        page.wait_for_function("document.querySelectorAll('#upload-problems li').length >= 2")
        problems = page.locator("#upload-problems li").all_text_contents()
        assert any(p.startswith("fleet.count") for p in problems), problems
        assert any(p.startswith("predators.r_down") for p in problems), problems
        assert page.is_disabled("#upload-send")
        time.sleep(1.0)
        gcs.wait(OFFBOARD, FLEET, timeout=2)  # nothing that flies changed
        assert page.text_content("#state") == "flying"

        page.click("#cmd-abort")
        page.click("#confirm-no")
        assert page.text_content("#cmd-answer") == "abort: not sent (cancelled)"
        assert page.text_content("#state") == "flying"
        page.click("#cmd-abort")
        page.click("#confirm-yes")
        page.wait_for_function(
            "document.querySelector('#cmd-answer').textContent.startsWith('abort: accepted')"
        )
        run.communicate(timeout=90)
    assert errors == []
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["ended"] == "command abort", metrics["ended"]
    events = "\n".join(metrics["events"])
    assert "the console (ada) command: hold" in events
    assert "the console (ada) command: resume" in events
    # The flight replays from its journal, and from its tlog alone (with the mission).
    journalled = Replay(load(tmp_path / "out"))
    only = tmp_path / "tlog-only"
    only.mkdir()
    shutil.copy(tmp_path / "out" / "flight.tlog", only)
    tlogged = Replay(load(only, str(tmp_path / "console.json")))
    for replay in (journalled, tlogged):
        assert replay.frame_at(0).mode.size == FLEET
        flown = replay.frame_at(replay.t.size - 1).pose[:, :2] - replay.frame_at(0).pose[:, :2]
        assert (np.hypot(*flown.T) > 1.0).all()  # every vehicle seen flying


def test_a_viewer_watches_but_cannot_command_and_a_stranger_gets_nothing(
    live: tuple[str, Station, subprocess.Popen[str]],
) -> None:
    url, gcs, _run = live
    errors: list[str] = []
    with browser() as b:
        viewer = page_of(b, errors)
        sign_in(viewer, url, VIEWER)
        wait_frame(viewer, f"f.n === {FLEET}")
        assert viewer.text_content("#role") == "viewer"
        assert not viewer.is_visible("#cmd-hold")
        assert not viewer.is_visible("#upload-file")
        answer = viewer.evaluate(
            """async () => {
                const s = await (await fetch('/api/session')).json();
                const r = await fetch('/api/command', {method: 'POST',
                    headers: {'content-type': 'application/json', 'x-swarmd-csrf': s.csrf},
                    body: JSON.stringify({command: 'hold'})});
                return [r.status, (await r.json()).error];
            }"""
        )
        assert answer == [403, "viewer: read-only; commands need the operator role"]
        time.sleep(1.0)
        gcs.wait(OFFBOARD, FLEET, timeout=2)  # still flown by the swarm

        stranger = page_of(b, errors)
        stranger.goto(url)
        assert stranger.url.endswith("/login")
        assert stranger.request.get(url + "api/session").status == 401
        closed = stranger.evaluate(
            """() => new Promise(done => {
                const ws = new WebSocket(location.origin.replace('http', 'ws') + '/ws');
                ws.onmessage = () => done('message');
                ws.onclose = e => done(e.code);
            })"""
        )
        assert closed in (4401, 1006), closed  # refused before a word is sent
        wrong = page_of(b, errors)
        sign_in_failed = wrong.goto(url)
        assert sign_in_failed is not None
        wrong.fill("input[name=user]", OPERATOR[0])
        wrong.fill("input[name=password]", "not-the-password")
        wrong.click("button[type=submit]")
        assert "wrong user or password" in wrong.text_content("#login-error")
    assert [e for e in errors if "401" not in e and "403" not in e] == []


def test_a_replay_shows_the_recorded_positions_at_the_time_asked(tmp_path: Path) -> None:
    require_chromium()
    data = json.loads((ROOT / "missions" / "attack.json").read_text())
    data["duration"] = 60.0
    mission = tmp_path / "attack-60.json"
    mission.write_text(json.dumps(data))
    out = tmp_path / "flown"
    subprocess.run(
        [sys.executable, "-m", "swarmd.cli", "simulate", str(mission), "--out", str(out),
         "--no-figures", "--quiet"],
        check=True, capture_output=True,
    )  # fmt: skip
    z = np.load(out / "trajectory.npz")
    replay = subprocess.Popen(
        [sys.executable, "-m", "swarmd.cli", "replay", str(out), "--web", "127.0.0.1:0"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, **CREDENTIALS},
    )  # fmt: skip
    errors: list[str] = []
    try:
        url = console_url(replay)
        with browser() as b:
            page = page_of(b, errors)
            sign_in(page, url, VIEWER)
            wait_frame(page, "f.n === 25")
            for t in (12.3, 41.0, 0.0):
                page.evaluate(
                    f"""() => {{ const s = document.querySelector('#replay-slider');
                        s.value = {t}; s.dispatchEvent(new Event('change')); }}"""
                )
                f = wait_frame(page, f"Math.abs(f.t - {t}) < 0.06")
                k = int(np.argmin(np.abs(z["t"] - f["t"])))
                np.testing.assert_allclose(f["x"], z["fleet_pose"][k, :, 0], atol=1e-4)
                np.testing.assert_allclose(f["y"], z["fleet_pose"][k, :, 1], atol=1e-4)
                np.testing.assert_array_equal(f["mode"], z["fleet_mode"][k])
                np.testing.assert_allclose(f["px"], z["predator_pose"][k, :, 0], atol=1e-4)
            page.select_option("#replay-speed", "10")
            page.click("#replay-play")
            moved = wait_frame(page, "f.t > 5")
            assert moved["t"] > 5
            assert page.text_content("#replay-play") == "pause"
    finally:
        replay.terminate()
        replay.communicate(timeout=30)
    assert errors == []
