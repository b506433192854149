"""The console's web application (Starlette): the page, its assets, the API and the WebSocket
of CONSOLE.md, behind the Gate (auth.py). Live, a `Hub` feeds it and a `Control` carries its
orders to the daemon; in replay a `Replay` feeds it and there are no orders.

Every request is hostile until a session says otherwise: no session, 401 (the page: a redirect
to /login); a viewer's order, 403; an order needs the session's CSRF token in `X-Swarmd-CSRF`,
a JSON body, and (when the browser says) the console's own origin; the WebSocket takes the
console's own origin only. A bad body is answered with one line saying what is wrong, and
changes nothing that flies."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
import urllib.parse
from collections.abc import Awaitable, Callable
from importlib import resources
from importlib.resources.abc import Traversable
from typing import Any, Literal, Protocol

import numpy as np
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.base import BaseHTTPMiddleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, RedirectResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from swarmd.daemon.outlet import Control, SwarmFrame
from swarmd.geodesy import Geodesy
from swarmd.web.auth import Gate, Session
from swarmd.web.hub import Page, message
from swarmd.web.orders import command, upload, validate

log = logging.getLogger(__name__)

COOKIE = "swarmd_console"
CSRF_HEADER = "x-swarmd-csrf"
MAX_BODY = 1 << 20  # bytes: a mission file is a few kB
MAX_FORM = 4096  # bytes of a sign-in form
MAX_WS_MESSAGE = 4096
WRONG = "wrong user or password"
STATIC = resources.files("swarmd.web") / "static"
Mode = Literal["live", "replay"]
CSP = (
    "default-src 'self'; img-src 'self' data: blob:{tiles}; connect-src 'self'; "
    "style-src 'self'; script-src 'self'; frame-ancestors 'none'; base-uri 'none'; "
    "form-action 'self'"
)


class Feed(Protocol):
    """What the WebSocket serves: the Hub live, a Replay of a recorded flight."""

    @property
    def mode(self) -> Mode: ...

    def join(self) -> Page: ...

    def leave(self, page: Page) -> None: ...

    def encoded(self, frame: SwarmFrame) -> bytes: ...

    def handle(self, page: Page, data: Any) -> str | None:
        """A page's message acted on; the error to answer it with, or None."""
        ...


def _origin_ok(headers: Any, host: str | None) -> bool:
    """Whether a request's Origin (if the browser sent one) is the console itself."""
    origin = headers.get("origin")
    return origin is None or (host is not None and origin in (f"http://{host}", f"https://{host}"))


class Console:
    """The application's state and handlers; `app` is the Starlette application."""

    def __init__(
        self,
        feed: Feed,
        gate: Gate,
        geodesy: Callable[[], Geodesy | None],
        control: Control | None = None,
        *,
        tiles: str | None = None,
        static: Traversable = STATIC,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], Awaitable[None]] = asyncio.sleep,
    ) -> None:
        self.feed, self.gate, self.geodesy, self.control = feed, gate, geodesy, control
        self.tiles, self.static = tiles, static
        self.clock, self.sleep = clock, sleep
        self.accepted: set[str] = set()  # upload ids this console passed on, each flown once
        self._judging: dict[str, asyncio.Lock] = {}
        tile_src = ""
        if tiles:
            scheme, _, rest = tiles.partition("://")
            tile_src = " " + f"{scheme}://{rest.split('/')[0]}"
        self.csp = CSP.format(tiles=tile_src)
        self.app = Starlette(
            routes=[
                Route("/", self.index),
                Route("/login", self.login_page, methods=["GET"]),
                Route("/login", self.login, methods=["POST"]),
                Route("/logout", self.logout, methods=["POST"]),
                Route("/api/session", self.session_info),
                Route("/api/geodetic", self.geodetic),
                Route("/api/command", self.command, methods=["POST"]),
                Route("/api/validate", self.validate, methods=["POST"]),
                Route("/api/upload", self.upload, methods=["POST"]),
                WebSocketRoute("/ws", self.socket),
                Mount("/static", StaticFiles(directory=str(static)), name="static"),
            ],
            middleware=[Middleware(BaseHTTPMiddleware, dispatch=self._headers)],
        )

    async def _headers(
        self, request: Request, call_next: Callable[[Request], Awaitable[Response]]
    ) -> Response:
        response = await call_next(request)
        response.headers["Content-Security-Policy"] = self.csp
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["Referrer-Policy"] = "no-referrer"
        response.headers["X-Frame-Options"] = "DENY"
        if not request.url.path.startswith("/static/"):
            response.headers["Cache-Control"] = "no-store"
        return response

    # Sessions --------------------------------------------------------------------------------

    def _session(self, request: Request | WebSocket) -> Session | None:
        return self.gate.session(request.cookies.get(COOKIE), self.clock())

    @staticmethod
    def _client(request: Request) -> str:
        return request.client.host if request.client is not None else "?"

    def _login_html(self, error: str = "") -> str:
        page = (self.static / "login.html").read_text(encoding="utf-8")
        return page.replace("<!--ERROR-->", error)

    async def login_page(self, request: Request) -> Response:
        if self._session(request) is not None:
            return RedirectResponse("/", status_code=303)
        return HTMLResponse(self._login_html())

    async def login(self, request: Request) -> Response:
        client = self._client(request)
        lock = self._judging.setdefault(client, asyncio.Lock())
        async with lock:  # one attempt per address judged at a time
            wait = self.gate.delay(client, self.clock())
            if wait:
                await self.sleep(wait)
            name, password = await self._credentials(request)
            user = None if name is None else self.gate.check(name, password)
            if user is None:
                self.gate.failed(client, self.clock())
                log.warning("console: failed sign-in from %s", client)
                return HTMLResponse(self._login_html(WRONG), status_code=401)
            token, _ = self.gate.open(user, client, self.clock())
        log.info("console: %s (%s) signed in from %s", user.name, user.role, client)
        response = RedirectResponse("/", status_code=303)
        response.set_cookie(COOKIE, token, httponly=True, samesite="strict", path="/")
        return response

    @staticmethod
    async def _credentials(request: Request) -> tuple[str | None, str]:
        """The sign-in form's user and password (None: no readable form: a failed attempt)."""
        body = b""
        async for chunk in request.stream():
            body += chunk
            if len(body) > MAX_FORM:
                return None, ""
        kind = request.headers.get("content-type", "").split(";")[0].strip()
        if kind != "application/x-www-form-urlencoded":
            return None, ""
        try:
            form = urllib.parse.parse_qs(
                body.decode("utf-8"), max_num_fields=4, strict_parsing=True
            )
        except (UnicodeDecodeError, ValueError):
            return None, ""
        name, password = form.get("user", [None])[0], form.get("password", [""])[0]
        return name, password

    async def logout(self, request: Request) -> Response:
        refused = self._refused(request, role=None)
        if refused is not None:
            return refused
        self.gate.close(request.cookies.get(COOKIE))
        response = RedirectResponse("/login", status_code=303)
        response.delete_cookie(COOKIE, path="/")
        return response

    def _refused(self, request: Request, role: str | None = "operator") -> Response | None:
        """Why an order must not be carried out (a 401 or 403 answer), or None."""
        s = self._session(request)
        if s is None:
            return JSONResponse({"error": "not signed in"}, status_code=401)
        if not _origin_ok(request.headers, request.headers.get("host")):
            return JSONResponse({"error": "cross-site request refused"}, status_code=403)
        csrf = request.headers.get(CSRF_HEADER, "")
        if not csrf or csrf != s.csrf:
            return JSONResponse(
                {"error": f"missing or wrong {CSRF_HEADER} header (from /api/session)"},
                status_code=403,
            )
        if role == "operator" and s.role != "operator":
            return JSONResponse(
                {"error": "viewer: read-only; commands need the operator role"}, status_code=403
            )
        return None

    # The page ---------------------------------------------------------------------------------

    async def index(self, request: Request) -> Response:
        if self._session(request) is None:
            return RedirectResponse("/login", status_code=303)
        return HTMLResponse((self.static / "index.html").read_text(encoding="utf-8"))

    async def session_info(self, request: Request) -> Response:
        s = self._session(request)
        if s is None:
            return JSONResponse({"error": "not signed in"}, status_code=401)
        return JSONResponse(
            {
                "user": s.user,
                "role": s.role if self.control is not None else "viewer",
                "csrf": s.csrf,
                "mode": self.feed.mode,
                "tiles": self.tiles,
            }
        )

    async def geodetic(self, request: Request) -> Response:
        if self._session(request) is None:
            return JSONResponse({"error": "not signed in"}, status_code=401)
        try:
            x, y = float(request.query_params["x"]), float(request.query_params["y"])
        except (KeyError, ValueError):
            x = y = math.inf
        if not (abs(x) < 1e7 and abs(y) < 1e7):  # NaN too
            return JSONResponse(
                {"error": "geodetic: x and y must be numbers of metres (|v| < 1e7)"},
                status_code=400,
            )
        geo = self.geodesy()
        if geo is None:
            return JSONResponse({"error": "geodetic: no mission yet"}, status_code=404)
        lat, lon = geo.geodetic(np.array([x]), np.array([y]))
        return JSONResponse({"lat": float(lat[0]), "lon": float(lon[0])})

    # Orders -----------------------------------------------------------------------------------

    async def _body(self, request: Request) -> bytes | Response:
        size = request.headers.get("content-length")
        if size is not None and size.isdigit() and int(size) > MAX_BODY:
            return JSONResponse({"error": f"body: larger than {MAX_BODY} bytes"}, status_code=413)
        body = b""
        async for chunk in request.stream():
            body += chunk
            if len(body) > MAX_BODY:
                return JSONResponse(
                    {"error": f"body: larger than {MAX_BODY} bytes"}, status_code=413
                )
        return body

    def _no_control(self) -> Response:
        return JSONResponse({"error": "replay: a recorded flight takes no orders"}, status_code=403)

    async def _order(
        self, request: Request, act: Callable[[bytes, Session], Response], *, acts: bool = True
    ) -> Response:
        """An operator's order: refused (no session, no CSRF token, another origin, a viewer),
        or its body read (bounded) and acted on; `acts`: it changes what flies, which a replay
        refuses."""
        refused = self._refused(request)
        if refused is not None:
            return refused
        if acts and self.control is None:
            return self._no_control()
        body = await self._body(request)
        if isinstance(body, Response):
            return body
        session = self._session(request)
        if session is None:  # expired while the body came
            return JSONResponse({"error": "not signed in"}, status_code=401)
        return act(body, session)

    async def command(self, request: Request) -> Response:
        def act(body: bytes, s: Session) -> Response:
            assert self.control is not None
            return JSONResponse(command(body, self.control, s.user).model_dump(mode="json"))

        return await self._order(request, act)

    async def validate(self, request: Request) -> Response:
        def act(body: bytes, _s: Session) -> Response:
            problems = validate(body)
            return JSONResponse({"ok": not problems, "problems": problems})

        return await self._order(request, act, acts=False)

    async def upload(self, request: Request) -> Response:
        def act(body: bytes, _s: Session) -> Response:
            assert self.control is not None
            status = upload(body, self.control, self.accepted)
            return JSONResponse(status.model_dump(mode="json"))

        return await self._order(request, act)

    # The WebSocket ---------------------------------------------------------------------------

    async def socket(self, ws: WebSocket) -> None:
        if self._session(ws) is None:
            await ws.close(code=4401, reason="not signed in")
            return
        if not _origin_ok(ws.headers, ws.headers.get("host")):
            await ws.close(code=4403, reason="cross-site WebSocket refused")
            return
        await ws.accept()
        page = self.feed.join()
        sender = asyncio.create_task(self._send(ws, page))
        try:
            while True:
                text = await ws.receive_text()
                error = self._from_page(page, text)
                if error is not None:
                    page.put(message("error", {"error": error}))
        except (WebSocketDisconnect, RuntimeError, KeyError):
            pass  # gone (a binary message from a page is a KeyError in receive_text: closed too)
        finally:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await sender
            self.feed.leave(page)

    def _from_page(self, page: Page, text: str) -> str | None:
        if len(text) > MAX_WS_MESSAGE:
            return f"message: longer than {MAX_WS_MESSAGE} characters"
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            return f"message: not JSON: {exc.msg}"
        if not isinstance(data, dict) or not isinstance(data.get("type"), str):
            return "message: must be an object with a string 'type'"
        return self.feed.handle(page, data)

    async def _send(self, ws: WebSocket, page: Page) -> None:
        while not page.dropped:
            await page.wake.wait()
            page.wake.clear()
            while not page.texts.empty():
                await ws.send_text(page.texts.get_nowait())
            frame, page.frame = page.frame, None
            if frame is not None:
                await ws.send_bytes(self.feed.encoded(frame))
        await ws.close(code=4408, reason="too far behind: reconnect")
