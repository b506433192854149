"""A client library this project did not write flies a simulated vehicle: MAVSDK (its
mavsdk_server, the C++ core QGroundControl's sibling tools share) connects to sim-autopilot
running as its own process, waits for a position and home like its PX4 examples, arms, takes
off, flies a body-frame velocity in offboard mode, reads the motion back and lands."""

from __future__ import annotations

import asyncio
import json
import math
import os
import socket
import subprocess
import sys
from collections.abc import AsyncIterator
from pathlib import Path
from typing import TypeVar

import pytest

pytestmark = [
    pytest.mark.integration,
    # mavsdk 3 locates its bundled mavsdk_server with importlib.resources.path().
    pytest.mark.filterwarnings("ignore:path is deprecated:DeprecationWarning"),
]

ROOT = Path(__file__).resolve().parents[2]
T = TypeVar("T")

try:
    from mavsdk import System
    from mavsdk.offboard import VelocityBodyYawspeed
except ImportError:  # pragma: no cover - exercised only where the dev extra is missing
    if os.environ.get("CI") == "true":
        raise
    pytest.skip("MAVSDK is not installed (pip install -e '.[dev]')", allow_module_level=True)


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def one_vehicle_mission(tmp_path: Path) -> Path:
    data = json.loads((ROOT / "missions" / "fig11-spread.json").read_text())
    data["fleet"]["count"] = 1
    path = tmp_path / "one.json"
    path.write_text(json.dumps(data))
    return path


async def first(stream: AsyncIterator[T]) -> T:
    """The next value of one of MAVSDK's telemetry streams."""
    async for value in stream:
        return value
    raise AssertionError("the stream ended")


async def fly(udp_port: int, grpc_port: int) -> dict[str, float | str]:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udp://:{udp_port}")
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok and health.is_armable:
            break
    start = await first(drone.telemetry.position())
    await drone.action.set_takeoff_altitude(8.0)
    await drone.action.arm()
    async for armed in drone.telemetry.armed():
        if armed:
            break
    await drone.action.takeoff()
    async for p in drone.telemetry.position():
        if p.relative_altitude_m > 7.5:
            break
    await drone.offboard.set_velocity_body(VelocityBodyYawspeed(2.0, 0.0, 0.0, 0.0))
    await drone.offboard.start()
    await asyncio.sleep(3.0)
    moved = await first(drone.telemetry.position())
    offboard = str(await first(drone.telemetry.flight_mode()))
    await drone.offboard.stop()
    await drone.action.land()
    north = (moved.latitude_deg - start.latitude_deg) * 111_320.0
    east = (
        (moved.longitude_deg - start.longitude_deg)
        * 111_320.0
        * math.cos(math.radians(start.latitude_deg))
    )
    return {"distance": math.hypot(north, east), "alt": moved.relative_altitude_m, "mode": offboard}


def test_mavsdk_connects_arms_takes_off_and_flies_offboard(tmp_path: Path) -> None:
    udp_port = free_port(socket.SOCK_DGRAM)
    grpc_port = free_port(socket.SOCK_STREAM)
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(one_vehicle_mission(tmp_path)),
         "--connect", f"udp:127.0.0.1:{udp_port}"],
        stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        result = asyncio.run(asyncio.wait_for(fly(udp_port, grpc_port), 60.0))
    finally:
        sim.terminate()
        sim.wait(10.0)
        assert sim.stderr is not None
        sim.stderr.close()
    assert float(result["alt"]) > 7.5
    assert result["mode"] == "OFFBOARD"
    # 3 s at 2 m/s forward: well over half of it after the controller's own latency.
    assert 3.0 < float(result["distance"]) < 7.5
