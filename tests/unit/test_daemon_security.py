"""Only a vehicle's own link may change what swarmd believes about it (issue 11), through the
whole daemon on the in-memory transport (tests/fakes.py): a report from a vehicle's own address
that puts the target 70 m from where it just was is not believed, and a vehicle heard from a
new address after silence at its old one is moved there, which is an event."""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np
import pymap3d  # type: ignore[import-untyped]

from swarmd import mavlink as mav
from swarmd.daemon import protocol
from swarmd.daemon.daemon import Daemon
from swarmd.daemon.settings import Settings
from swarmd.daemon.transport import MemoryTransport
from tests.fakes import Harness
from tests.integration.small import small_mission

TARGET = (200.0, 200.0)  # small_mission's


def target_report(h: Harness, x: float, y: float) -> mav.Message:
    o = h.fleet.origin
    lat, lon, _ = pymap3d.ned2geodetic(y, x, 0.0, o.lat, o.lon, o.alt)
    return mav.build(
        "ADSB_VEHICLE", ICAO_address=0xFB0000, lat=round(float(lat) * 1e7),
        lon=round(float(lon) * 1e7), altitude_type=1, altitude=488_000, heading=0,
        hor_velocity=0, ver_velocity=0, callsign="TARGET", emitter_type=14, tslc=0,
        flags=1 | 2 | 4 | 8 | 16, squawk=0,
    )  # fmt: skip


def test_a_target_jumping_onto_the_fleet_from_a_vehicles_own_address_is_not_believed(
    daemon_harness: type[Harness],
) -> None:
    """Every vehicle reports the target where it is; then reports from their own addresses
    (a spoofer that forges the source address, or a faulty receiver) put it on the fleet, 280
    m off, at 50 Hz: the mission does not end 'gathered on the target'."""
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        for v in h.fleet.vehicles:
            h.fleet.send(v.sysid, target_report(h, *TARGET))
        for _ in range(100):
            for v in h.fleet.vehicles:
                h.fleet.send(v.sysid, target_report(h, 0.0, 0.0))
            await h.sleep(0.1)
        now = h.daemon.clock.now()
        picture = h.daemon.sortie.contacts.picture(now, h.daemon.roster.size)
        seen["target"] = picture.target
        seen["measured"] = picture.meas_pos[:, -1]
        seen["ended"] = h.daemon.sortie.ended

    h = daemon_harness(small_mission("spoofed-target", 60.0)).fly(script)
    assert seen["ended"] == ""  # still flying: not "gathered on the target"
    assert np.allclose(seen["target"], TARGET, atol=0.5)
    assert np.allclose(seen["measured"], TARGET, atol=0.5)
    ((_, result),) = h.done
    assert result.metrics["telemetry"]["adsb_implausible"] >= 100


def test_a_vehicle_heard_from_a_new_address_after_silence_is_moved_and_it_is_an_event(
    daemon_harness: type[Harness],
) -> None:
    """A vehicle whose link comes back from a new port (its companion restarted, say) is
    refused there while its old address might still be live, then moved: the move is in the
    mission's events and on MQTT, and it flies on from the new address."""
    seen: dict[str, Any] = {}
    new = ("10.0.0.1", 15600)

    async def script(h: Harness) -> None:
        fleet = h.fleet
        fleet.move(1, new)
        mark = len(fleet.log)
        await h.until(lambda: h.daemon.roster.addr[0] == new, "moved", timeout=20.0)
        await h.until(lambda: fleet.setpoints(mark, 1) != [], "flown at the new address")
        seen["events"] = list(h.daemon.sortie.events)

    h = daemon_harness(small_mission("moved", 60.0)).fly(script)
    assert any("sysid 1 moved from 10.0.0.1:14600 to 10.0.0.1:15600" in e for e in seen["events"])
    moves = h.mqtt.events("address_changed")
    assert [e.vehicle for e in moves] == [0]
    # Named as the log names it, too (issue 12: MQTT said only the fleet index).
    assert [(e.network, e.sysid) for e in moves] == [(0, 1)]


def test_a_vehicle_disarmed_in_offboard_leaves_the_network_and_does_not_rejoin(
    daemon_harness: type[Harness],
) -> None:
    """Issue 11: after a routed force-disarm the vehicle fell, and swarmd said it 'rejoined
    the network' while disarmed. A disarmed vehicle is not flying, whatever its mode says."""
    seen: dict[str, Any] = {}

    async def script(h: Harness) -> None:
        await h.sleep(1.0)
        h.fleet.vehicle(2).armed = False  # still reports OFFBOARD
        await h.sleep(3.0)
        seen["events"] = list(h.daemon.sortie.events)
        seen["active"] = bool(h.daemon.sortie.carry.was_active[1])  # type: ignore[union-attr]

    daemon_harness(small_mission("disarmed", 60.0)).fly(script)
    events = [e for e in seen["events"] if "sysid 2" in e]
    assert any("left the network" in e for e in events), events
    assert not any("rejoined the network" in e for e in events), events
    assert not seen["active"]


def test_a_vehicles_address_is_never_learned_as_a_ground_station() -> None:
    """With --learn-gcs, a ground station's heartbeat from a fleet vehicle's address (a
    forged source, or a companion sharing its port) must not turn the vehicle's link into a
    ground station's: its telemetry would stop reaching the roster."""
    transport = MemoryTransport()
    d = Daemon(Settings(small_mission("gcs-at-vehicle", 60.0), learn_gcs=True),
               transport=transport)  # fmt: skip
    vehicle, gcs = mav.Codec(1, 1), mav.Codec(1, 1)
    addr = ("10.0.0.1", 14601)
    beat = mav.build("HEARTBEAT", type=2, autopilot=12, base_mode=0, custom_mode=0,
                     system_status=4, mavlink_version=3)  # fmt: skip
    gcs_beat = mav.build("HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0,
                         system_status=4, mavlink_version=3)  # fmt: skip

    async def feed() -> None:
        async with d.link:
            transport.inject(0, addr, vehicle.encode(beat))
            d.roster.assign(1)
            transport.inject(0, addr, gcs.encode(gcs_beat))
            transport.inject(0, ("10.0.0.7", 14550), gcs.encode(gcs_beat))  # a real one
            offboard = mav.build("HEARTBEAT", type=2, autopilot=12, base_mode=0,
                                 custom_mode=protocol.OFFBOARD, system_status=4,
                                 mavlink_version=3)  # fmt: skip
            transport.inject(0, addr, vehicle.encode(offboard))
            assert d.roster.custom_mode[0] == protocol.OFFBOARD  # still the vehicle's link

    asyncio.run(feed())
    assert d.router.learned == [{("10.0.0.7", 14550): d.router.learned[0][("10.0.0.7", 14550)]}]
