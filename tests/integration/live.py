"""Flying the small mission live over real UDP on 127.0.0.1: a FleetHost (sim-autopilot in this
process) and a Daemon, with hooks to act on the link before and during the flight."""

from __future__ import annotations

import asyncio
import contextlib
import subprocess
import time
from typing import Any

from sim_autopilot.fleet import FleetHost
from swarmd.daemon.daemon import Daemon
from swarmd.daemon.demo import free_ports
from swarmd.daemon.settings import LiveResult, Settings
from swarmd.mission import Mission

SCALE = 5.0


def wait_for_line(proc: subprocess.Popen[str], text: str, timeout: float = 90.0) -> str:
    """Read a process's stderr until a line contains `text`; what was read (AssertionError
    with it all if the line never came within `timeout` wall seconds or the process ended)."""
    assert proc.stderr is not None
    seen: list[str] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if not line and proc.poll() is not None:
            break
        seen.append(line)
        if text in line:
            return "".join(seen)
    raise AssertionError(f"{text!r} never appeared:\n" + "".join(seen))


async def fly(
    mission: Mission,
    before: Any = None,
    during: Any = None,
    stop_after: float | None = None,
    signing_key: bytes | None = None,
    **settings: Any,
) -> tuple[LiveResult, FleetHost, Daemon]:
    """Serve `mission` with a FleetHost and fly it with a Daemon (both signing with
    `signing_key` if given; `settings` go to the daemon's); `before(host)` runs once the
    vehicles exist, `during(port, daemon)` once the mission has started."""
    port = free_ports(1, 17540)
    host = FleetHost(mission, ("127.0.0.1", port), time_scale=SCALE, signing_key=signing_key)
    ready = asyncio.Event()
    serving = asyncio.create_task(host.run(ready))
    await ready.wait()
    if before is not None:
        before(host)
    daemon = Daemon(
        Settings(
            mission,
            listen=("127.0.0.1", port),
            time_scale=SCALE,
            signing_key=signing_key,
            **settings,
        )
    )
    flying = asyncio.create_task(daemon.run())
    try:
        while daemon.sortie.mission_t0 is None and not flying.done():
            await asyncio.sleep(0.02)
        if during is not None and not flying.done():
            await during(port, daemon)
        if stop_after is not None and not flying.done():
            await daemon.clock.sleep(stop_after)
            daemon.stop("test stop", land=False)
        result = await asyncio.wait_for(flying, 120)
    finally:
        serving.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await serving
    return result, host, daemon
