"""A real browser for the console's tests: Debian's Chromium (/usr/bin/chromium) driven by
Playwright, headless. Without it the tests skip with a loud reason; under CI (CI=true, which
installs it) a missing browser fails them instead, so that CI never passes by skipping them.

Also: signing in through the page's own form, the console's URL from a swarmd's stderr, and
a ground station's view of the vehicles' heartbeats (their PX4 modes)."""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import pytest

from swarmd import mavlink as mav
from tests.integration.live import wait_for_line

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync",
]  # fmt: skip
OPERATOR = ("ada", "operator-password")
VIEWER = ("bob", "viewer-password")
CREDENTIALS = {
    "SWARMD_WEB_OPERATOR": ":".join(OPERATOR),
    "SWARMD_WEB_VIEWER": ":".join(VIEWER),
}


def require_chromium() -> str:
    """The browser binary; skip loudly without it (or Playwright), but fail under CI."""
    why = None
    if shutil.which(CHROMIUM) is None:
        why = f"{CHROMIUM} not found: apt-get install -y chromium"
    else:
        try:
            import playwright  # noqa: F401, PLC0415
        except ImportError:
            why = "playwright not installed: pip install -e '.[dev]'"
    if why is not None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{why} (CI=true: a missing browser is a failure, not a skip)")
        pytest.skip(why)
    return CHROMIUM


@contextmanager
def browser() -> Iterator[Any]:
    """A headless Chromium, closed after the block."""
    from playwright.sync_api import sync_playwright  # noqa: PLC0415

    path = require_chromium()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=ARGS)
        try:
            yield b
        finally:
            b.close()


def page_of(b: Any, errors: list[str]) -> Any:
    """A fresh page (its own cookies), its console errors collected. Playwright's waits
    evaluate strings, which the console's CSP (script-src 'self') forbids: the test context
    bypasses the CSP; the page itself never needs it."""
    page = b.new_context(viewport={"width": 1400, "height": 900}, bypass_csp=True).new_page()
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    return page


def sign_in(page: Any, url: str, who: tuple[str, str]) -> None:
    page.goto(url)
    page.fill("input[name=user]", who[0])
    page.fill("input[name=password]", who[1])
    page.click("button[type=submit]")
    page.wait_for_url(url)


URL = re.compile(r"console\s+(http://\S+)")


def console_url(proc: subprocess.Popen[str], timeout: float = 60.0) -> str:
    """The console's URL, as the process says it on stderr."""
    said = wait_for_line(proc, "console    ", timeout)
    found = URL.search(said)
    assert found is not None, said
    return found.group(1)


@dataclass
class Station:
    """A ground station on 127.0.0.1:port: the newest PX4 custom mode of each vehicle."""

    port: int
    modes: dict[int, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", self.port))
        self.sock.setblocking(False)
        self.codec = mav.Codec(255, 190)  # a ground station's ids

    def read(self) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return
            for msg in self.codec.parse(data).messages:
                if msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1:
                    self.modes[msg.get_srcSystem()] = mav.integer(msg, "custom_mode")

    def wait(self, mode: int, count: int, timeout: float = 30.0) -> None:
        """Until `count` vehicles' heartbeats say `mode`; AssertionError with what they say."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.read()
            if sum(m == mode for m in self.modes.values()) >= count:
                return
            time.sleep(0.05)
        raise AssertionError(f"heartbeats: {self.modes}, not {count} in mode {mode}")

    def close(self) -> None:
        self.sock.close()
