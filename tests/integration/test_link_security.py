"""An attacker on the same network as swarmd and its fleet, over real UDP on 127.0.0.1: frames
crafted with pymavlink, sent to swarmd's port from a socket of the attacker's own. Only a
vehicle's own link may change what swarmd believes about it (issue 11): a fleet system id
claimed from another port moves no vehicle's address, latches no termination, takes no
vehicle out of the network and places no target; a ground station's heartbeat from a host
not listed makes it no ground station."""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import logging
import math
import socket
from collections import Counter

import numpy as np
import pymap3d  # type: ignore[import-untyped]
import pytest

from sim_autopilot.fleet import FleetHost
from sim_autopilot.perception import ICAO_TARGET
from sim_autopilot.px4 import FORCE_DISARM_MAGIC, Mode
from swarmd import mavlink as mav
from swarmd.daemon import protocol
from swarmd.daemon.daemon import Daemon
from swarmd.mission import Mission
from tests.integration.live import fly
from tests.integration.small import small_mission

pytestmark = pytest.mark.integration

KEY = hashlib.sha256(b"issue 11").digest()
TARGET = (200.0, 200.0)  # small_mission's target, where the fleet's vehicles report it
PERIOD = 0.02  # wall seconds between an attacker's bursts: 50 Hz


def mission(duration: float = 8.0) -> Mission:
    return small_mission("link-security", duration)


class Attacker:
    """A socket of its own on 127.0.0.1, sending frames as whatever system id it claims (never
    signed: it has no key), and counting what swarmd sends it by message type."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.codecs: dict[tuple[int, int], mav.Codec] = {}
        self.heard: Counter[str] = Counter()
        self._parser = mav.Codec(0, 0)  # no key: reads signed frames as well

    def send(self, port: int, msg: mav.Message, sysid: int, compid: int = 1) -> None:
        codec = self.codecs.setdefault((sysid, compid), mav.Codec(sysid, compid))
        self.sock.sendto(codec.encode(msg), ("127.0.0.1", port))

    def pump(self) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return
            for msg in self._parser.parse(data).messages:
                self.heard[msg.get_type()] += 1

    async def repeat(self, daemon: Daemon, mission_s: float, burst: object) -> None:
        """`burst()` every PERIOD for `mission_s` mission seconds, reading what comes back."""
        end = daemon.clock.now() + mission_s
        while daemon.clock.now() < end:
            burst()  # type: ignore[operator]
            self.pump()
            await asyncio.sleep(PERIOD)
        await daemon.clock.sleep(0.5)
        self.pump()


def heartbeat(status: int = 4, custom_mode: int = protocol.OFFBOARD) -> mav.Message:
    """A PX4 quadrotor's heartbeat, armed, in `custom_mode`, with `system_status`."""
    return mav.build(
        "HEARTBEAT", type=2, autopilot=12,
        base_mode=protocol.CUSTOM_MODE_FLAG | protocol.ARMED_FLAG, custom_mode=custom_mode,
        system_status=status, mavlink_version=3,
    )  # fmt: skip


def fake_target(daemon: Daemon, x: float, y: float) -> mav.Message:
    """An ADSB_VEHICLE placing the target at world (x, y), seen this instant."""
    g = daemon.sortie.geodesy
    lat, lon, _ = pymap3d.ned2geodetic(y, x, 0.0, g.lat, g.lon, g.alt)
    return mav.build(
        "ADSB_VEHICLE", ICAO_address=ICAO_TARGET, lat=round(float(lat) * 1e7),
        lon=round(float(lon) * 1e7),
        altitude_type=1, altitude=488_000, heading=0, hor_velocity=0, ver_velocity=0,
        callsign="TARGET", emitter_type=14, tslc=0, flags=1 | 2 | 4 | 8 | 16, squawk=0,
    )  # fmt: skip


class Watch:
    """What the test reads of the flight while it is on: the fleet's own addresses (the
    vehicles' sockets are closed after it), and what swarmd believes after the attack."""

    def __init__(self) -> None:
        self.addrs: list[tuple[str, int]] = []
        self.believed: list[tuple[str, int]] = []
        self.target = np.full(2, np.nan)
        self.measured = np.zeros((0, 2))
        self.armed: list[bool] = []

    def before(self, host: FleetHost) -> None:
        self.host = host

    def after(self, daemon: Daemon) -> None:
        self.addrs = [e.address for e in self.host.endpoints]
        self.believed = list(daemon.roster.addr)
        now = daemon.clock.now()
        picture = daemon.sortie.contacts.picture(now, daemon.roster.size)
        self.target = picture.target
        self.measured = picture.meas_pos[:, -1]  # each vehicle's own target measurement
        self.armed = [sim.state.armed for sim in self.host.vehicles]


def test_unsigned_traffic_with_a_fleet_sysid_moves_no_signed_vehicle() -> None:
    """Signing on: unsigned ADSB_VEHICLE (accepted unsigned, as PX4 does for traffic) claiming
    sysid 1 and 2 from the attacker's port neither moves their addresses (so no setpoint or
    heartbeat goes to the attacker) nor places the target."""
    attacker, watch = Attacker(), Watch()

    async def attack(port: int, daemon: Daemon) -> None:
        def burst() -> None:
            for _ in range(5):  # outnumbering the vehicles' own telemetry
                for sysid in (1, 2):
                    attacker.send(port, fake_target(daemon, 0.0, 0.0), sysid)

        await attacker.repeat(daemon, 3.0, burst)
        watch.after(daemon)

    with attacker.sock:
        result, _, _ = asyncio.run(
            fly(mission(), before=watch.before, during=attack, signing_key=KEY)
        )
    assert attacker.heard["SET_POSITION_TARGET_LOCAL_NED"] == 0
    assert attacker.heard["HEARTBEAT"] == 0
    assert watch.believed == watch.addrs
    assert math.dist(watch.target, TARGET) < 1.0
    tel = result.metrics["telemetry"]
    assert tel["wrong_address"] >= 100
    assert tel["adsb_reports"] > 0  # the fleet's own traffic, signed, counts
    assert tel["unsigned_traffic"] == 0
    assert not [e for e in result.events if "left the network" in e]
    assert result.metrics["survivors"] == 4


def test_a_spoofed_heartbeat_from_another_port_changes_no_belief(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """No signing: heartbeats of fleet system ids from the attacker's port, one claiming flight
    termination, one POSCTL, one OFFBOARD (to steal the setpoints), change nothing: no vehicle
    is latched terminated, none leaves the network, no setpoint goes to the attacker, and
    every vehicle lands at the end."""
    attacker, watch = Attacker(), Watch()

    async def attack(port: int, daemon: Daemon) -> None:
        def burst() -> None:
            attacker.send(port, heartbeat(custom_mode=protocol.OFFBOARD), 1)
            attacker.send(port, heartbeat(status=protocol.FLIGHT_TERMINATION), 2)
            attacker.send(port, heartbeat(custom_mode=protocol.POSCTL), 3)

        await attacker.repeat(daemon, 3.0, burst)
        watch.after(daemon)

    port = attacker.sock.getsockname()[1]
    with attacker.sock, caplog.at_level(logging.WARNING):
        result, host, _ = asyncio.run(fly(mission(), before=watch.before, during=attack))
    for sysid in (1, 2, 3):  # the spoofer is told, once per vehicle
        said = [r for r in caplog.records if f"sysid {sysid} heard from 127.0.0.1:{port}," in
                r.getMessage()]  # fmt: skip
        assert len(said) == 1
    m = result.metrics
    assert attacker.heard["SET_POSITION_TARGET_LOCAL_NED"] == 0
    assert watch.believed == watch.addrs
    assert m["terminated"] == 0
    assert not [e for e in result.events if "left the network" in e]
    assert m["telemetry"]["wrong_address"] >= 50
    assert m["ended"] == "duration"
    for sim in host.vehicles:
        assert sim.state.mode is Mode.AUTO_LAND


def test_a_fake_target_from_another_port_is_not_believed() -> None:
    """No signing: the target placed on the fleet by ADSB_VEHICLE claiming each fleet system
    id from the attacker's port stays where the vehicles report it, in the fleet's picture
    and in each vehicle's own measurement."""
    attacker, watch = Attacker(), Watch()

    async def attack(port: int, daemon: Daemon) -> None:
        def burst() -> None:
            for sysid in range(1, 5):
                attacker.send(port, fake_target(daemon, 0.0, 0.0), sysid)

        await attacker.repeat(daemon, 3.0, burst)
        watch.after(daemon)

    with attacker.sock:
        result, _, _ = asyncio.run(fly(mission(), before=watch.before, during=attack))
    assert math.dist(watch.target, TARGET) < 1.0
    assert np.all(np.hypot(*(watch.measured - TARGET).T) < 1.0)
    assert result.metrics["ended"] == "duration"


def test_a_ground_station_heartbeat_from_an_unlisted_host_commands_nothing() -> None:
    """No signing, no --gcs, learning off (the default): a ground station's heartbeat makes
    the attacker no ground station, its force-disarm reaches no vehicle, and it is sent none
    of the fleet's traffic."""
    attacker, watch = Attacker(), Watch()
    gcs_beat = mav.build(
        "HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=4,
        mavlink_version=3,
    )  # fmt: skip
    disarm = mav.build(
        "COMMAND_LONG", target_system=1, target_component=1, command=protocol.CMD_ARM,
        confirmation=0, param1=0.0, param2=float(FORCE_DISARM_MAGIC), param3=0.0, param4=0.0,
        param5=0.0, param6=0.0, param7=0.0,
    )  # fmt: skip

    async def attack(port: int, daemon: Daemon) -> None:
        def burst() -> None:
            attacker.send(port, gcs_beat, 255, 190)
            attacker.send(port, disarm, 255, 190)

        await attacker.repeat(daemon, 2.0, burst)
        watch.after(daemon)
        assert not any(daemon.router.learned)

    with attacker.sock:
        result, _, _ = asyncio.run(fly(mission(), before=watch.before, during=attack))
    assert sum(attacker.heard.values()) == 0
    assert watch.armed == [True] * 4
    assert result.metrics["survivors"] == 4
    assert not [e for e in result.events if "left the network" in e]


def test_a_flood_of_fake_ground_stations_is_bounded_when_learning_is_allowed() -> None:
    """--learn-gcs, no signing: 300 hosts each sending a ground station's heartbeat (3,000
    made swarmd forward 103,000 datagrams a second): at most 4 are learned, the rest refused
    and sent nothing, and the fleet flies on."""
    stations = [Attacker() for _ in range(300)]
    gcs_beat = mav.build(
        "HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=4,
        mavlink_version=3,
    )  # fmt: skip
    seen: dict[str, int] = {}

    async def attack(port: int, daemon: Daemon) -> None:
        def burst() -> None:
            for s in stations:
                s.send(port, gcs_beat, 255, 190)

        await stations[0].repeat(daemon, 2.0, burst)
        for s in stations:
            s.pump()
        seen["learned"] = len(daemon.router.learned[0])
        seen["refused"] = daemon.router.refused

    try:
        result, _, _ = asyncio.run(fly(mission(), during=attack, learn_gcs=True))
    finally:
        for s in stations:
            s.sock.close()
    assert seen["learned"] == 4
    assert seen["refused"] >= 296
    assert sum(1 for s in stations if s.heard) == 4  # only the learned ones hear the fleet
    assert result.metrics["survivors"] == 4
    assert result.metrics["ended"] == "duration"


async def _at_a_vehicles_port(signing_key: bytes | None) -> tuple[Counter[str], Counter[str]]:
    """What two hosts hear from a simulated vehicle after sending to its port: one only
    garbage and unsigned frames, the other one good frame (signed if `signing_key`)."""
    host = FleetHost(mission(60.0), ("127.0.0.1", 9), time_scale=5.0, signing_key=signing_key)
    ready = asyncio.Event()
    serving = asyncio.create_task(host.run(ready))
    stranger, station = Attacker(), Attacker()
    try:
        await ready.wait()
        port = host.endpoints[0].address[1]
        good = mav.Codec(255, 190, key=signing_key)
        beat = mav.build("HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0,
                         system_status=4, mavlink_version=3)  # fmt: skip
        radio = mav.build("RADIO_STATUS", rssi=1, remrssi=1, txbuf=1, noise=1, remnoise=1,
                          rxerrors=0, fixed=0)  # fmt: skip
        for _ in range(20):
            stranger.sock.sendto(b"\xfd\x09garbage", ("127.0.0.1", port))
            if signing_key is not None:
                stranger.send(port, beat, 255, 190)  # unsigned: refused by a signing vehicle
                stranger.send(port, radio, 255, 190)  # taken unsigned, but no one's link
            await asyncio.sleep(0.02)
        station.sock.sendto(good.encode(beat), ("127.0.0.1", port))
        await asyncio.sleep(0.5)
        stranger.pump()
        station.pump()
    finally:
        serving.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await serving
        stranger.sock.close()
        station.sock.close()
    return stranger.heard, station.heard


@pytest.mark.parametrize("signing_key", [None, KEY], ids=["unsigned", "signed"])
def test_a_vehicle_streams_to_no_one_who_sent_it_nothing_it_accepts(
    signing_key: bytes | None,
) -> None:
    """A vehicle answers whoever talks to it, as PX4 does on UDP; but a datagram of garbage,
    or (with signing) an unsigned frame, even one it takes unsigned (RADIO_STATUS), is no
    talk: the sender is not sent the vehicle's telemetry (an eavesdropper's way in, and a
    reflector for a forged source address)."""
    stranger, station = asyncio.run(_at_a_vehicles_port(signing_key))
    assert sum(stranger.values()) == 0
    assert station["HEARTBEAT"] > 0  # one good frame: a peer, streamed to
