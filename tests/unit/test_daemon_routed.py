"""The whole daemon (tests/fakes.py's Harness, no socket) with the fleet behind one router's
address, as mavlink-router or a radio's bridge puts it: a message to no one (swarmd's
heartbeat, its first tick's ACTIVE one and the periodic one) goes there once, not once per
vehicle; a tick's setpoints go packed; the fleet's telemetry takes the hot path; and the
mission flies as it does with every vehicle at its own address."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmd import mavlink as mav
from swarmd.daemon.transport import Addr, Datagram
from tests.fakes import GCS_ADDR, Harness
from tests.integration.small import FLEET, small_mission

ROUTER: Addr = ("10.0.0.1", 14550)
SYSIDS = list(range(1, FLEET + 1))
ACTIVE = mav.const("MAV_STATE_ACTIVE")
_PARSER = mav.Codec(0, 0)


def _fly(router: Addr | None, duration: float = 3.0) -> tuple[Harness, dict[str, Any]]:
    """The small mission flown whole, a ground station listening, the link's hot datagrams
    counted."""
    seen: dict[str, Any] = {"hot": 0}

    async def script(h: Harness) -> None:
        decoder = h.daemon.link.decoders[0]
        scan = decoder.scan

        def counting(data: bytes, sysids: Any, compid: int) -> Any:
            frames = scan(data, sysids, compid)
            seen["hot"] += frames is not None
            return frames

        decoder.scan = counting  # type: ignore[method-assign]
        await h.until(lambda: bool(h.done), "the mission ends", timeout=60.0)

    mission = small_mission("routed", duration)
    h = Harness(mission, router=router, gcs=(GCS_ADDR,)).fly(script)
    return h, seen


def _beat(d: Datagram) -> bool:
    """Whether `d` is one swarmd HEARTBEAT."""
    msgs = _PARSER.parse(d.data).messages
    return len(msgs) == 1 and msgs[0].get_type() == "HEARTBEAT" and msgs[0].get_srcSystem() == 255


def test_one_heartbeat_goes_to_a_routers_address_per_beat() -> None:
    """A periodic beat goes to the vehicles' addresses, then to the ground station, at once:
    the heartbeats to the router just before each one to the station are that beat's copies.
    The first tick's ACTIVE heartbeat is the one other."""
    h, _ = _fly(ROUTER)
    sent = h.transport.sent
    beats = [d.addr == ROUTER and _beat(d) for d in sent] + [False]
    copies, others = [], 0
    for k in range(len(sent)):
        if beats[k] and not beats[k + 1]:  # the last of a run of heartbeats to the router
            back = k
            while back >= 0 and beats[back]:
                back -= 1
            if sent[k + 1 :][:1] and sent[k + 1].addr == GCS_ADDR and _beat(sent[k + 1]):
                copies.append(k - back)
            else:
                others += k - back
    assert len(copies) >= 3  # 1 Hz for the mission's 3 s, and more
    assert set(copies) == {1}
    assert others == 1  # the first tick's
    first_tick = [
        d for d in sent
        if d.addr == ROUTER and _beat(d)
        and mav.integer(_PARSER.parse(d.data).messages[0], "system_status") == ACTIVE
    ]  # fmt: skip
    assert first_tick
    heard = [[r for r in h.fleet.log if r.sysid == s and r.kind == "HEARTBEAT"] for s in SYSIDS]
    assert {len(beats) for beats in heard} == {sum(d.addr == ROUTER and _beat(d) for d in sent)}


def test_a_fleet_behind_a_router_flies_as_it_does_at_its_own_addresses() -> None:
    own, own_seen = _fly(None)
    routed, routed_seen = _fly(ROUTER)
    for h in (own, routed):
        assert h.mqtt.verdicts("routed") == ["flying", "done"]
        ((_, result),) = h.done
        t = result.trajectory.t
        assert t[0] == 0.0
        assert float(np.max(np.diff(t))) <= 3 * 0.1 + 1e-9  # every tick flown, near enough
        assert float(t[-1]) >= 3.0 - 3 * 0.1
        flown = _setpoints(_flying(h))
        counts = {s: sum(t == s for t in flown) for s in SYSIDS}
        assert len(set(counts.values())) == 1, counts  # each tick reached every vehicle
        assert counts[1] >= 3.0 / 0.1 - 3
        assert speeds_moved(h)
    flying = _flying(routed)  # each tick's setpoints to the router: one datagram, in fleet order
    assert all(_setpoints([d]) == SYSIDS for d in flying if _setpoints([d]))
    assert all(d.addr == ROUTER for d in flying if _setpoints([d]))
    assert own_seen["hot"] > 0
    assert routed_seen["hot"] > 0  # the router's packed telemetry skipped pymavlink


def _flying(h: Harness) -> list[Datagram]:
    """What swarmd sent from its mission's first tick on (its first ACTIVE heartbeat: the
    bring-up starts each vehicle's setpoint stream on its own tick)."""
    sent = h.transport.sent
    first = next(
        k for k, d in enumerate(sent)
        if _beat(d) and mav.integer(_PARSER.parse(d.data).messages[0], "system_status") == ACTIVE
    )  # fmt: skip
    return sent[first:]


def _setpoints(datagrams: list[Datagram]) -> list[int]:
    """The target system of each setpoint in `datagrams`, in order."""
    return [
        mav.integer(m, "target_system")
        for d in datagrams
        for m in _PARSER.parse(d.data).messages
        if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    ]


def speeds_moved(h: Harness) -> bool:
    """Every vehicle flown off its start by the guidance."""
    return all(abs(r.field("vx")) > 0 for s in SYSIDS for r in h.fleet.setpoints(sysid=s)[-1:])
