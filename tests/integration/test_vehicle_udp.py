"""One simulated vehicle over real UDP on 127.0.0.1, driven by pymavlink's own mavutil client:
identity, connect sequence, arm -> takeoff -> offboard body-velocity flight -> offboard loss."""

from __future__ import annotations

import asyncio
import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pymap3d
import pytest

from sim_autopilot.frames import Origin, Pose
from sim_autopilot.runner import SimVehicle, run
from sim_autopilot.state import initial
from sim_autopilot.transport import UdpEndpoint
from swarmd.mavlink import mavutil

pytestmark = pytest.mark.integration

SYSID = 7
ORIGIN = Origin(47.397742, 8.545594, 488.0)
M = mavutil.mavlink


class Vehicle:
    """A SimVehicle served on its own event loop in a thread, sending to `remote_port`."""

    def __init__(self, remote_port: int) -> None:
        self.sim: SimVehicle | None = None
        self._ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None
        self._thread = threading.Thread(target=asyncio.run, args=(self._main(remote_port),))

    async def _main(self, remote_port: int) -> None:
        self._loop = asyncio.get_running_loop()
        async with UdpEndpoint(("127.0.0.1", 0), ("127.0.0.1", remote_port)) as ep:
            now = self._loop.time()
            self.sim = SimVehicle(initial(SYSID, ORIGIN, Pose(0, 0, 0, 0), now), Pose(0, 0, 0, 0),
                                  ep)  # fmt: skip
            self._task = asyncio.current_task()
            self._ready.set()
            with contextlib.suppress(asyncio.CancelledError):
                await run(self.sim, ep, dt=0.02)

    def __enter__(self) -> Vehicle:
        self._thread.start()
        assert self._ready.wait(5.0)
        return self

    def __exit__(self, *exc: object) -> None:
        assert self._loop is not None
        assert self._task is not None
        self._loop.call_soon_threadsafe(self._task.cancel)
        self._thread.join(5.0)
        assert not self._thread.is_alive()


@pytest.fixture
def link() -> Iterator[tuple[Any, Vehicle]]:
    client = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255,
                                        source_component=190)  # fmt: skip
    port = client.port.getsockname()[1]
    try:
        with Vehicle(port) as vehicle:
            yield client, vehicle
    finally:
        client.close()


def wait(client: Any, kind: str, cond: Callable[[Any], bool] = lambda m: True,
         timeout: float = 3.0) -> Any:  # fmt: skip
    """The first `kind` message from the vehicle meeting `cond`, within `timeout` seconds."""
    end = time.monotonic() + timeout
    while (left := end - time.monotonic()) > 0:
        msg = client.recv_match(type=kind, blocking=True, timeout=left)
        if msg is not None and msg.get_srcSystem() == SYSID and cond(msg):
            return msg
    raise AssertionError(f"no {kind} within {timeout} s")


def command(client: Any, cmd: int, *p: float) -> int:
    ps = [*p, *[0.0] * (7 - len(p))]
    client.mav.command_long_send(SYSID, 1, cmd, 0, *ps)
    ack = wait(client, "COMMAND_ACK", lambda m: m.command == cmd)
    assert (ack.target_system, ack.target_component) == (255, 190)
    return int(ack.result)


def test_identity_and_qgc_connect_sequence(link: tuple[Any, Vehicle]) -> None:
    client, _ = link
    hb = wait(client, "HEARTBEAT")
    assert hb.get_srcComponent() == 1
    assert hb.get_msgbuf()[0] == 0xFD
    assert (hb.type, hb.autopilot, hb.custom_mode) == (2, 12, 196608)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED

    client.mav.command_long_send(SYSID, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    version = wait(client, "AUTOPILOT_VERSION", timeout=1.0)
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    for msgid in (435, 397, 300):
        assert command(client, M.MAV_CMD_REQUEST_MESSAGE, msgid) == M.MAV_RESULT_UNSUPPORTED

    client.mav.param_request_list_send(SYSID, 1)
    first = wait(client, "PARAM_VALUE")
    seen = {first.param_index: first}
    while len(seen) < first.param_count:
        value = wait(client, "PARAM_VALUE", timeout=1.0)
        assert value.param_count == first.param_count
        seen[value.param_index] = value
    assert sorted(seen) == list(range(first.param_count))
    assert any(v.param_id == "COM_RC_IN_MODE" for v in seen.values())

    for kind in (0, 1, 2):
        client.mav.mission_request_list_send(SYSID, 1, kind)
        count = wait(client, "MISSION_COUNT", lambda m, k=kind: m.mission_type == k)
        assert count.count == 0

    client.mav.ping_send(123, 4, 0, 0)
    assert wait(client, "PING", lambda m: m.seq == 4).target_system == 255


def _position(client: Any) -> tuple[float, float]:
    """The vehicle's newest position (older queued frames drained), metres north and east."""
    while client.recv_match(blocking=False) is not None:
        pass
    g = wait(client, "GLOBAL_POSITION_INT")
    n, e, _ = pymap3d.geodetic2ned(g.lat / 1e7, g.lon / 1e7, g.alt / 1000, ORIGIN.lat,
                                   ORIGIN.lon, ORIGIN.alt)  # fmt: skip
    return float(n), float(e)


def _stream(client: Any, seconds: float, vx: float = 4.0) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        client.mav.set_position_target_local_ned_send(
            0, SYSID, 1, M.MAV_FRAME_BODY_NED, 1479, 0, 0, 0, vx, 0, 0, 0, 0, 0, 0, 0
        )
        time.sleep(0.05)


def test_arm_takeoff_offboard_flight_and_offboard_loss(link: tuple[Any, Vehicle]) -> None:
    client, vehicle = link
    wait(client, "HEARTBEAT")
    assert command(client, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    takeoff = [0.0] * 6 + [ORIGIN.alt + 2.5]
    assert command(client, M.MAV_CMD_NAV_TAKEOFF, *takeoff) == M.MAV_RESULT_ACCEPTED
    wait(client, "HEARTBEAT", lambda m: m.custom_mode == 33816576)  # AUTO.TAKEOFF
    wait(client, "HEARTBEAT", lambda m: m.custom_mode == 50593792, timeout=6.0)  # AUTO.LOITER
    assert wait(client, "EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_IN_AIR

    offboard = (1, 6, 0)
    assert command(client, M.MAV_CMD_DO_SET_MODE, *offboard) == M.MAV_RESULT_TEMPORARILY_REJECTED
    _stream(client, 0.5)
    assert command(client, M.MAV_CMD_DO_SET_MODE, *offboard) == M.MAV_RESULT_ACCEPTED
    n0, e0 = _position(client)
    _stream(client, 1.5)
    stopped = time.monotonic()
    n1, e1 = _position(client)
    assert e1 - e0 > 3.0  # heading east: ~4 m/s along the heading
    assert abs(n1 - n0) < 0.05  # and never sideways
    assert vehicle.sim is not None
    assert vehicle.sim.state.mode == 393216

    text = wait(client, "STATUSTEXT", lambda m: "offboard" in m.text, timeout=3.0)
    assert text.severity == M.MAV_SEVERITY_CRITICAL
    assert time.monotonic() - stopped >= 0.8  # COM_OF_LOSS_T = 1 s after the last setpoint
    wait(client, "HEARTBEAT", lambda m: m.custom_mode == 196608)  # POSCTL: COM_OBL_RC_ACT 0
    n2, e2 = _position(client)
    n3, e3 = _position(client)
    assert math.hypot(n3 - n2, e3 - e2) < 0.05  # holding
