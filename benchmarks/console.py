"""The swarm console at scale, in a real browser: a synthetic swarm of N UAVs (circling in
clusters, three predators, a summary twice a second and a few events a second) fed to the
console's Hub at 10 Hz, exactly as the daemon feeds it, served by the console's own server,
and drawn by the page in Debian's Chromium (headless, no GPU: the canvas drawn in software).
For each N, after a warm-up, over --seconds: the frames the page received per second, the bytes
per second on the WebSocket, the page's draw time per redraw (performance.now() around each
canvas redraw: mean, p95, max) and its animation frames per second.

Beside it, the baseline: the same state as MQTT's vehicle states (one JSON VehicleState per
vehicle, swarmd/<id>/vehicle/<i>), were they sent at the console's 10 Hz, in bytes per second.
Smooth means: every frame received (10 per second), a p95 redraw well inside a 60 Hz frame
(16.7 ms), and the animation near 60 frames per second.

Result (`nice .venv/bin/python benchmarks/console.py`, the 2-core machine otherwise idle,
2026-12-16; Chromium 156 headless, software canvas):

    # the console at 10 Hz in headless Chromium (10 s per size)
        N  frame B  frames/s     kB/s  MQTT JSON kB/s  draw ms mean    p95    max   fps
       25      567      10.0      6.6            43.6          0.60   1.50   9.00    60
      254     5143      10.0     52.3           446.8          1.23   1.60  21.90    60
     1000    20063      10.0    200.9          1763.2          5.56   8.60  25.70    60

At 1,000 UAVs every frame arrives, a redraw takes 5.6 ms (p95 8.6 ms, inside a 60 Hz frame's
16.7 ms) and the page animates at 60 frames per second; the WebSocket carries 201 kB/s, a ninth
of what the same state costs as MQTT's JSON vehicle states at 10 Hz. The max (9 to 26 ms) is
one redraw in hundreds, at every size; what causes it was not measured.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # tests.integration.browser, the browser and the sign-in

from swarmd.daemon.outlet import FleetView, SwarmFrame  # noqa: E402
from swarmd.geodesy import Geodesy  # noqa: E402
from swarmd.mission import load_mission  # noqa: E402
from swarmd.mqtt.payloads import Event, Summary, VehicleState  # noqa: E402
from swarmd.web.app import Console  # noqa: E402
from swarmd.web.auth import Gate, _user  # noqa: E402
from swarmd.web.frames import encode  # noqa: E402
from swarmd.web.hub import Hub  # noqa: E402
from swarmd.web.server import serve  # noqa: E402
from tests.integration.browser import browser, page_of, sign_in  # noqa: E402

MISSION = load_mission(ROOT / "missions" / "attack.json")
USER = ("bench", "bench-password")
RATE = 10.0  # Hz, the guidance's


class Swarm:
    """N UAVs in 8 clusters circling the target, three predators crossing."""

    def __init__(self, n: int) -> None:
        self.n = n
        rng = np.random.default_rng(n)
        self.cluster = rng.integers(0, 8, n)
        self.radius = 20.0 + 4.0 * self.cluster + rng.uniform(0, 3, n)
        self.phase = rng.uniform(0, 2 * np.pi, n)

    def frame(self, t: float) -> SwarmFrame:
        a = self.phase + 0.05 * t
        x = 60 + self.radius * np.cos(a)
        y = 60 + self.radius * np.sin(a)
        pose = np.column_stack((x, y, a + np.pi / 2))
        mode = np.where((self.cluster == 3) & (math.sin(t / 5) > 0), 1, 0)
        k = np.arange(3)
        pred = np.column_stack((20 + 10 * k + 2 * t % 80, 30 + 5 * k, np.zeros(3)))
        n = self.n
        return SwarmFrame(
            t, pose, np.full(n, 0.05), mode, self.cluster, np.ones(n, dtype=bool),
            np.zeros(n, dtype=bool), pred, np.ones(3, dtype=bool), np.array([60.0, 60.0]),
        )  # fmt: skip

    def summary(self, t: float) -> Summary:
        return Summary(
            t=t, mission_id="bench", mission_state="flying", modes={"foraging": self.n},
            clusters=8, survivors=self.n, fleet=self.n, centroid=(60.0, 60.0),
            in_network=self.n, min_separation=3.2, spacing_compliance=0.9,
        )  # fmt: skip

    def vehicle_json_bytes(self, t: float) -> int:
        """MQTT's vehicle states of one instant, every vehicle, in bytes."""
        f = self.frame(t)
        return sum(
            len(
                VehicleState(
                    t=t, index=i, sysid=i % 254 + 1, network=i // 254, x=float(f.pose[i, 0]),
                    y=float(f.pose[i, 1]), heading=math.degrees(float(f.pose[i, 2])), alt=10.0,
                    mode="foraging", cluster=int(f.cluster[i]), in_network=True,
                ).model_dump_json()
            )
            for i in range(self.n)
        )  # fmt: skip


class Feeder:
    """The console served in a thread of its own, fed at 10 Hz like the daemon feeds it."""

    def __init__(self, n: int) -> None:
        self.swarm = Swarm(n)
        self.hub = Hub()
        self.url = ""
        self.stop = threading.Event()
        self.ready = threading.Event()
        self.thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)

    async def _run(self) -> None:
        geo = Geodesy.of(MISSION)
        console = Console(self.hub, Gate([_user("viewer", *USER, "bench")]), lambda: geo)
        keys = [(i // 254, i % 254 + 1) for i in range(self.swarm.n)]
        self.hub.fleet(FleetView("bench", MISSION, keys))
        async with serve(console, "127.0.0.1", 0) as url:
            self.url = url
            self.ready.set()
            k, start = 0, time.monotonic()
            while not self.stop.is_set():
                t = k / RATE
                self.hub.frame(self.swarm.frame(t))
                if k % 5 == 0:
                    self.hub.publish(self.swarm.summary(t))
                if k % 3 == 0:
                    self.hub.publish(Event(kind="mode_change", t=t, vehicle=k % self.swarm.n,
                                           detail="foraging -> evading"))  # fmt: skip
                k += 1
                await asyncio.sleep(max(0.0, start + k / RATE - time.monotonic()))

    def __enter__(self) -> Feeder:
        self.thread.start()
        self.ready.wait(30)
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(10)


def measure(page: Any, seconds: float) -> dict[str, float]:
    before = page.evaluate("window.swarmdConsole.stats()")
    t0 = time.monotonic()
    time.sleep(seconds)
    after = page.evaluate("window.swarmdConsole.stats()")
    span = time.monotonic() - t0
    return {
        "frames_s": (after["frames"] - before["frames"]) / span,
        "bytes_s": (after["bytes"] - before["bytes"]) / span,
        "draw_mean": after["drawMsMean"],
        "draw_p95": after["drawMsP95"],
        "draw_max": after["drawMsMax"],
        "fps": after["fps"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[25, 254, 1000])
    parser.add_argument("--seconds", type=float, default=10.0, help="measured per size")
    parser.add_argument("--warmup", type=float, default=3.0)
    args = parser.parse_args()
    rows = []
    with browser() as b:
        for n in args.sizes:
            with Feeder(n) as feeder:
                errors: list[str] = []
                page = page_of(b, errors)
                sign_in(page, feeder.url, USER)
                page.wait_for_function(f"window.swarmdConsole.frame()?.n === {n}")
                time.sleep(args.warmup)
                m = measure(page, args.seconds)
                page.context.close()
                swarm = feeder.swarm
                frame_bytes = len(encode(swarm.frame(0.0)))
                mqtt_s = swarm.vehicle_json_bytes(0.0) * RATE
                rows.append((n, frame_bytes, m, mqtt_s, errors))
    print(f"# the console at 10 Hz in headless Chromium ({args.seconds:g} s per size)")
    print(
        f"{'N':>5} {'frame B':>8} {'frames/s':>9} {'kB/s':>8} {'MQTT JSON kB/s':>15} "
        f"{'draw ms mean':>13} {'p95':>6} {'max':>6} {'fps':>5}"
    )
    for n, fb, m, mqtt_s, errors in rows:
        print(
            f"{n:>5} {fb:>8} {m['frames_s']:>9.1f} {m['bytes_s'] / 1e3:>8.1f} "
            f"{mqtt_s / 1e3:>15.1f} {m['draw_mean']:>13.2f} {m['draw_p95']:>6.2f} "
            f"{m['draw_max']:>6.2f} {m['fps']:>5.0f}"
        )
        if errors:
            print(f"  ! page errors: {errors[:3]}")


if __name__ == "__main__":
    main()
