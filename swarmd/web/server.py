"""The console served by uvicorn inside the running event loop: `async with serve(console,
host, port) as url:`. The socket is bound here first, so that a taken port is a clear error
before anything flies, and port 0 gets a free one; uvicorn leaves the process's signals to
swarmd. `live_view` is the daemon's ViewFactory of a console."""

from __future__ import annotations

import asyncio
import contextlib
import errno
import logging
import socket
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager
from typing import Any

import uvicorn

from swarmd.daemon.outlet import Control, View
from swarmd.errors import ConfigError
from swarmd.geodesy import Geodesy
from swarmd.mission import Mission
from swarmd.web.app import Console, Feed
from swarmd.web.auth import Gate
from swarmd.web.hub import Hub

log = logging.getLogger(__name__)

LOOPBACK = ("127.0.0.1", "::1", "localhost")


class _Server(uvicorn.Server):
    """uvicorn without its signal handlers: swarmd owns SIGINT and SIGTERM."""

    @contextlib.contextmanager
    def capture_signals(self) -> Any:
        yield


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on host:port; ConfigError naming the address if it cannot be."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        why = "already in use" if exc.errno == errno.EADDRINUSE else exc.strerror
        raise ConfigError(f"--web: cannot listen on {host}:{port}: {why}") from None
    sock.listen(128)
    sock.setblocking(False)
    return sock


@contextlib.asynccontextmanager
async def serve(console: Console, host: str, port: int) -> AsyncIterator[str]:
    """Serve `console` on host:port for the block; its URL (with the port bound)."""
    sock = bind(host, port)
    config = uvicorn.Config(
        console.app,
        log_level="warning",
        lifespan="off",
        ws="websockets-sansio",
        ws_max_size=1 << 16,
        access_log=False,
        proxy_headers=False,
        server_header=False,
    )
    server = _Server(config)
    task = asyncio.create_task(server.serve(sockets=[sock]))
    while not server.started and not task.done():
        await asyncio.sleep(0.01)
    if task.done():
        sock.close()
        task.result()
        raise ConfigError(f"--web: the console did not start on {host}:{port}")
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{bound}/"
    if host not in LOOPBACK:
        log.warning("console on %s: reachable from other machines (not loopback)", url)
    try:
        yield url
    finally:
        server.should_exit = True
        try:
            await asyncio.wait_for(task, 5.0)
        except (TimeoutError, asyncio.CancelledError):
            task.cancel()
        sock.close()


class _Live:
    """A live console entered for the daemon's life: the Hub is the daemon's view."""

    def __init__(
        self,
        gate: Gate,
        control: Control,
        mission: Mission,
        host: str,
        port: int,
        said: Callable[[str], None],
        tiles: str | None,
    ) -> None:
        self.hub = Hub()
        self.first = Geodesy.of(mission)
        feed: Feed = self.hub
        self.console = Console(feed, gate, self._geodesy, control, tiles=tiles)
        self.host, self.port, self.said = host, port, said
        self._stack = contextlib.AsyncExitStack()

    def _geodesy(self) -> Geodesy:
        m = self.hub.mission
        return self.first if m is None else Geodesy.of(m)

    async def __aenter__(self) -> View:
        url = await self._stack.enter_async_context(serve(self.console, self.host, self.port))
        self.said(url)
        return self.hub

    async def __aexit__(self, *exc: object) -> None:
        await self._stack.aclose()


def live_view(
    gate: Gate,
    mission: Mission,
    host: str,
    port: int,
    said: Callable[[str], None],
    tiles: str | None = None,
) -> Callable[[Control], AbstractAsyncContextManager[View]]:
    """The daemon's ViewFactory for a console on host:port; `said` is told its URL."""

    def factory(control: Control) -> AbstractAsyncContextManager[View]:
        return _Live(gate, control, mission, host, port, said, tiles)

    return factory
