"""The console's web application through Starlette's test client (real HTTP semantics and
WebSocket frames, in memory): who may do what, what the page is sent, and that a bad order is
answered and changes nothing."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from swarmd.daemon.outlet import Control, FleetView, SwarmFrame
from swarmd.errors import CommandError, MissionError
from swarmd.geodesy import Geodesy
from swarmd.mission import Mission, load_mission
from swarmd.mqtt.payloads import Command, Event, Outbound, Summary
from swarmd.web.app import COOKIE, CSRF_HEADER, WRONG, Console
from swarmd.web.auth import Gate, _user
from swarmd.web.frames import decode
from swarmd.web.hub import Hub

ROOT = Path(__file__).resolve().parents[2]
MISSION = load_mission(ROOT / "missions" / "fig12-close.json")
ORIGIN = "http://testserver"


@dataclass
class FakeDaemon:
    """The Control's far side: what it was asked, and what it answers."""

    commands: list[Command] = field(default_factory=list)
    uploads: list[tuple[str, Mission]] = field(default_factory=list)
    said: list[Outbound] = field(default_factory=list)
    refuse: str | None = None

    def on_command(self, command: Command, via: str) -> None:
        assert via == "the console (ada)"
        if self.refuse:
            raise CommandError(self.refuse)
        self.commands.append(command)

    def on_upload(self, mission_id: str, mission: Mission) -> str:
        if self.refuse:
            raise MissionError([self.refuse])
        self.uploads.append((mission_id, mission))
        return "queued"

    def control(self) -> Control:
        return Control(self.on_upload, self.on_command, self.said.append)


@pytest.fixture
def static(tmp_path: Path) -> Path:
    (tmp_path / "index.html").write_text("<html>console</html>")
    (tmp_path / "login.html").write_text('<p id="login-error"><!--ERROR--></p>')
    return tmp_path


@dataclass
class Setup:
    hub: Hub
    daemon: FakeDaemon
    client: TestClient
    now: list[float]


@pytest.fixture
def setup(static: Path) -> Iterator[Setup]:
    hub, daemon = Hub(), FakeDaemon()
    gate = Gate([
        _user("operator", "ada", "operator-password", "test"),
        _user("viewer", "bob", "viewer-password", "test"),
    ])  # fmt: skip
    now = [1000.0]
    geo = Geodesy.of(MISSION)

    async def no_sleep(_s: float) -> None:
        return None

    console = Console(
        hub, gate, lambda: geo, daemon.control(), static=static,
        clock=lambda: now[0], sleep=no_sleep,
    )  # fmt: skip
    with TestClient(console.app, base_url=ORIGIN) as client:
        yield Setup(hub, daemon, client, now)


def sign_in(client: TestClient, user: str, password: str) -> str:
    """The session's CSRF token, the cookie kept by the client."""
    r = client.post("/login", data={"user": user, "password": password}, follow_redirects=False)
    assert r.status_code == 303, r.text
    return str(client.get("/api/session").json()["csrf"])


def post(client: TestClient, path: str, body: Any, csrf: str | None, **headers: str) -> Any:
    h = {"content-type": "application/json", **headers}
    if csrf is not None:
        h[CSRF_HEADER] = csrf
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    return client.post(path, content=data, headers=h)


def test_no_credentials_no_access(setup: Setup) -> None:
    c = setup.client
    assert c.get("/", follow_redirects=False).headers["location"] == "/login"
    assert c.get("/api/session").status_code == 401
    assert c.get("/api/geodetic?x=1&y=2").status_code == 401
    assert post(c, "/api/command", {"command": "hold"}, "x").status_code == 401
    with pytest.raises(WebSocketDisconnect) as closed, c.websocket_connect("/ws") as ws:
        ws.receive_text()
    assert closed.value.code == 4401
    assert setup.daemon.commands == []


def test_a_wrong_password_is_answered_like_a_wrong_user(setup: Setup) -> None:
    c = setup.client
    bad_password = c.post("/login", data={"user": "ada", "password": "nope-nope"})
    bad_user = c.post("/login", data={"user": "eve", "password": "operator-password"})
    missing = c.post("/login", data={})
    for r in (bad_password, bad_user, missing):
        assert r.status_code == 401
        assert WRONG in r.text
        assert COOKIE not in r.headers.get("set-cookie", "")
    assert bad_password.text == bad_user.text == missing.text


def test_repeated_failures_are_slowed_down(static: Path) -> None:
    waits: list[float] = []

    async def sleep(s: float) -> None:
        waits.append(s)

    gate = Gate([_user("operator", "ada", "operator-password", "test")])
    console = Console(Hub(), gate, lambda: None, static=static, clock=lambda: 0.0, sleep=sleep)
    with TestClient(console.app, base_url=ORIGIN) as c:
        for _ in range(6):
            c.post("/login", data={"user": "ada", "password": "wrong-wrong"})
        assert waits == [1.0, 2.0, 4.0]  # after three free attempts: 1, 2, 4 s ...
        c.post("/login", data={"user": "ada", "password": "operator-password"})
        c.post("/login", data={"user": "ada", "password": "wrong-wrong"})
        assert waits == [1.0, 2.0, 4.0, 8.0]  # the good one waited too; then forgotten


def test_the_session_cookie_cannot_be_read_by_the_page_and_no_secret_is_sent(
    setup: Setup,
) -> None:
    c = setup.client
    r = c.post("/login", data={"user": "ada", "password": "operator-password"},
               follow_redirects=False)  # fmt: skip
    cookie = r.headers["set-cookie"].lower()
    assert "httponly" in cookie
    assert "samesite=strict" in cookie
    info = c.get("/api/session").json()
    assert info["role"] == "operator"
    assert info["user"] == "ada"
    assert info["mode"] == "live"
    assert "operator-password" not in json.dumps(info)
    assert "default-src 'self'" in c.get("/").headers["content-security-policy"]


def test_a_viewer_cannot_command_or_upload(setup: Setup) -> None:
    c = setup.client
    csrf = sign_in(c, "bob", "viewer-password")
    assert c.get("/api/session").json()["role"] == "viewer"
    for path, body in (("/api/command", {"command": "hold"}), ("/api/upload", {"id": "a"})):
        r = post(c, path, body, csrf)
        assert r.status_code == 403
        assert "viewer" in r.json()["error"]
    assert setup.daemon.commands == []
    assert setup.daemon.uploads == []


def test_commands_need_the_csrf_token_and_the_consoles_own_origin(setup: Setup) -> None:
    c = setup.client
    csrf = sign_in(c, "ada", "operator-password")
    assert post(c, "/api/command", {"command": "hold"}, None).status_code == 403
    assert post(c, "/api/command", {"command": "hold"}, "forged").status_code == 403
    evil = post(c, "/api/command", {"command": "hold"}, csrf, origin="http://evil.example")
    assert evil.status_code == 403
    assert setup.daemon.commands == []
    ok = post(c, "/api/command", {"command": "hold"}, csrf, origin=ORIGIN)
    assert ok.json() == {
        "command": "hold", "state": "accepted", "error": "", "sysid": None, "network": None,
    }  # fmt: skip
    assert [x.command for x in setup.daemon.commands] == ["hold"]


def test_a_bad_or_refused_command_is_answered_and_changes_nothing(setup: Setup) -> None:
    c = setup.client
    csrf = sign_in(c, "ada", "operator-password")
    for body, error in (
        (b"{not json", "command: not valid JSON"),
        ({"command": "fly-away"}, "command: unknown command"),
        ({"command": "hold", "sysid": 3}, "command: 'sysid' and 'network' are for takeover"),
    ):
        r = post(c, "/api/command", body, csrf)
        assert r.status_code == 200
        assert r.json()["state"] == "rejected"
        assert r.json()["error"].startswith(error), r.json()
    setup.daemon.refuse = "resume: nothing is held"
    r = post(c, "/api/command", {"command": "resume"}, csrf).json()
    assert r["state"] == "rejected"
    assert r["error"] == "command: resume: nothing is held"
    assert setup.daemon.commands == []


def test_a_mission_is_validated_line_by_line_before_it_is_sent(setup: Setup) -> None:
    c = setup.client
    csrf = sign_in(c, "ada", "operator-password")
    good = (ROOT / "missions" / "attack.json").read_bytes()
    assert post(c, "/api/validate", good, csrf).json() == {"ok": True, "problems": []}
    data = json.loads(good)
    data["fleet"]["count"] = 0
    data["dt"] = -1
    bad = post(c, "/api/validate", json.dumps(data).encode(), csrf).json()
    assert bad["ok"] is False
    assert any(p.startswith("fleet.count") for p in bad["problems"]), bad
    assert any(p.startswith("dt") for p in bad["problems"]), bad
    assert post(c, "/api/validate", b"\xff", csrf).json()["problems"] == [
        "mission: not UTF-8 text: invalid start byte at byte 0"
    ]
    assert setup.daemon.uploads == []
    assert setup.daemon.said == []


def test_an_upload_gets_its_verdict_told_to_every_outlet_and_flies_once(setup: Setup) -> None:
    c = setup.client
    csrf = sign_in(c, "ada", "operator-password")
    mission = json.loads((ROOT / "missions" / "attack.json").read_text())
    first = post(c, "/api/upload", {"id": "attack-1", "mission": mission}, csrf).json()
    assert first == {"id": "attack-1", "state": "queued", "errors": []}
    again = post(c, "/api/upload", {"id": "attack-1", "mission": mission}, csrf).json()
    assert again["state"] == "duplicate"
    mission["fleet"]["count"] = -3
    bad = post(c, "/api/upload", {"id": "attack-2", "mission": mission}, csrf).json()
    assert bad["state"] == "rejected"
    assert bad["errors"][0] == "fleet.count: must be >= 1, got -3", bad
    assert [u[0] for u in setup.daemon.uploads] == ["attack-1"]
    assert [(s.id, s.state) for s in setup.daemon.said] == [  # type: ignore[union-attr]
        ("attack-1", "queued"), ("attack-1", "duplicate"), ("attack-2", "rejected"),
    ]  # fmt: skip


def frame(n: int, t: float) -> SwarmFrame:
    rng = np.random.default_rng(n)
    pose = rng.uniform(-50, 50, (n, 3))
    return SwarmFrame(
        t, pose, np.zeros(n), np.zeros(n, dtype=np.int64), np.arange(n) % 2,
        np.ones(n, dtype=bool), np.zeros(n, dtype=bool), np.array([[1.0, 2.0, 0.5]]),
        np.array([True]), np.array([60.0, 60.0]),
    )  # fmt: skip


def test_the_socket_gives_the_snapshot_then_the_frames(setup: Setup) -> None:
    c, hub = setup.client, setup.hub
    hub.fleet(FleetView("m-1", MISSION, [(0, i + 1) for i in range(MISSION.fleet.count)]))
    summary = Summary(t=1.0, mission_id="m-1", mission_state="flying", modes={"foraging": 4},
                      clusters=1, survivors=4, fleet=4, centroid=(0.0, 0.0))  # fmt: skip
    hub.publish(summary)
    hub.publish(Event(kind="cluster_split", t=1.5, detail="1 -> 2 clusters"))
    hub.frame(frame(4, 1.5))
    sign_in(c, "bob", "viewer-password")
    with c.websocket_connect("/ws", headers={"origin": ORIGIN}) as ws:
        kinds = [json.loads(ws.receive_text())["type"] for _ in range(4)]
        assert kinds == ["fleet", "summary", "event", "queue"]
        got = decode(ws.receive_bytes())
        assert got.t == 1.5
        np.testing.assert_allclose(got.pose, frame(4, 1.5).pose, atol=1e-5)
        ws.send_text(json.dumps({"type": "hold"}))
        answer = json.loads(ws.receive_text())
        assert answer["type"] == "error"
        assert "live" in answer["error"]
        ws.send_text("][")
        assert json.loads(ws.receive_text())["error"].startswith("message: not JSON")
    assert setup.daemon.commands == []


def test_a_cross_site_socket_is_refused(setup: Setup) -> None:
    sign_in(setup.client, "bob", "viewer-password")
    with (
        pytest.raises(WebSocketDisconnect) as closed,
        setup.client.websocket_connect("/ws", headers={"origin": "http://evil.example"}) as ws,
    ):
        ws.receive_text()
    assert closed.value.code == 4403


def test_geodetic_of_a_world_point(setup: Setup) -> None:
    c = setup.client
    sign_in(c, "bob", "viewer-password")
    at = c.get("/api/geodetic?x=0&y=0").json()
    assert at == pytest.approx({"lat": MISSION.origin.lat, "lon": MISSION.origin.lon})
    north = c.get("/api/geodetic?x=0&y=111.2").json()
    assert north["lat"] - MISSION.origin.lat == pytest.approx(0.001, abs=2e-5)
    assert c.get("/api/geodetic?x=nan&y=0").status_code == 400
    assert c.get("/api/geodetic?x=a").status_code == 400
