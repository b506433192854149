"""One guidance tick of the live daemon, once per mission dt: the newest telemetry in, the
paper's guidance (the core, unchanged) on the vehicles in the network, setpoints out to every
vehicle in the stream, then the bookkeeping: who left or rejoined, the trajectory and metrics,
MQTT and the ground stations, and whether the mission has ended. Mixed into Daemon."""

from __future__ import annotations

import abc
import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmd.clock import Clock
from swarmd.core.fleet import FleetInfo, FleetMemory, FleetObservation, restart
from swarmd.core.geometry import BoolArray, FloatArray, IntArray, norm
from swarmd.core.modes import FleetMode
from swarmd.core.params import WorldParams
from swarmd.daemon import gcs, protocol
from swarmd.daemon.contacts import Contacts
from swarmd.daemon.gcs import GcsReporter
from swarmd.daemon.link import MavlinkLink
from swarmd.daemon.publish import Publisher
from swarmd.daemon.record import Recorder, Timing, accumulate
from swarmd.daemon.roster import Roster
from swarmd.daemon.router import Router
from swarmd.daemon.settings import Settings, Status
from swarmd.daemon.takeover import Takeovers
from swarmd.kernel.guidance import fleet_guidance  # the compiled twin of the core's
from swarmd.mission import Mission
from swarmd.mqtt.payloads import EventKind
from swarmd.record.metrics import MetricsAccumulator

LATE = 0.1  # of a period: setpoints out later than this after the deadline make a late tick
ALT_GAIN = 0.5  # 1/s: vertical speed per metre of altitude error
ALT_SPEED = 1.0  # m/s: the most the altitude hold asks for


class Ticking(abc.ABC):
    """`_tick(due)` and what it calls."""

    s: Settings
    mission: Mission
    params: WorldParams
    clock: Clock
    link: MavlinkLink
    router: Router
    roster: Roster
    contacts: Contacts
    takeovers: Takeovers
    memory: FleetMemory
    mission_t0: float | None
    k0: int
    k_last: int
    resumed: bool
    flying: BoolArray
    streaming: BoolArray
    was_active: BoolArray
    ever_active: BoolArray
    u1: FloatArray
    u2: FloatArray
    network_of: IntArray
    sysid_of: IntArray
    timing: Timing
    recorder: Recorder | None
    acc: MetricsAccumulator | None
    publisher: Publisher | None
    reporter: GcsReporter | None
    progress: Callable[[Status], None] | None

    @abc.abstractmethod
    def stop(self, reason: str, land: bool = True) -> None: ...

    @abc.abstractmethod
    def _vehicle_event(
        self, i: int, text: str, severity: int = gcs.INFO, kind: EventKind | None = None
    ) -> None: ...

    def _tick(self, due: float) -> None:
        wall0 = time.perf_counter()
        m, p = self.mission, self.params
        assert self.mission_t0 is not None
        slot = round((due - self.mission_t0) / m.dt)
        if self.k_last < 0:
            self.k0 = slot  # the first tick is mission time 0
        k = slot - self.k0
        if self.resumed:  # the mission's clock stood still while held
            self.resumed = False
            self.k0 += k - self.k_last - 1
            k = self.k_last + 1
            # The threats moved meanwhile: no finite difference across the hold, eqs. (22)-(23).
            self.memory = dataclasses.replace(
                self.memory,
                pred_prev_seen=np.zeros_like(self.memory.pred_prev_seen),
                target_prev_valid=False,
            )
        elapsed = (k - self.k_last) * m.dt if self.k_last >= 0 else m.dt
        self.k_last = k
        now = self.clock.now()
        r = self.roster
        offboard = r.custom_mode == protocol.OFFBOARD
        for i in self.takeovers.update(offboard, now):
            self._vehicle_event(i, "handed back to the swarm")
        active = (
            r.fresh(now, self.s.link_timeout, self.s.pose_timeout)
            & self.flying
            & offboard
            & self.takeovers.free
            & ~r.terminated
        )
        pose = r.poses()
        back = active & ~self.was_active & self.ever_active
        if back.any():
            self.memory = restart(self.memory, back, pose)
        picture = self.contacts.picture(now)
        pred_pos = np.nan_to_num(picture.pred_pos)  # the core ignores what is not seen
        obs = FleetObservation(pose, active, pred_pos, picture.pred_seen, picture.target)
        u1, u2, self.memory, info = fleet_guidance(
            obs,
            self.memory,
            elapsed,
            p.spacing,
            p.fleet,
            p.control,
            p.target.mobile,
        )
        self.u1, self.u2 = u1, u2
        wall1 = time.perf_counter()
        self._send_setpoints(active)
        wall2 = time.perf_counter()
        self.timing.latency.append(wall2 - wall0)
        self.timing.sending.append(wall2 - wall1)
        behind = self.clock.now() - due  # mission seconds after the deadline, setpoints out
        self.timing.behind.append(behind)
        if behind > LATE * m.dt:
            self.timing.late += 1
        self._report_changes(active)  # the bookkeeping waits until the setpoints are out
        self.was_active = active
        self.ever_active |= active
        t = k * m.dt
        self._record(t, pose, info, picture, active)
        if t + m.dt >= m.duration - 1e-9:
            self.stop("duration")
        elif not active.any() and not (self.flying & ~r.terminated).any():
            self.stop("fleet lost")
        elif self._gathered(pose, active, info, picture.target):
            self.stop("gathered on the target")

    def _send_setpoints(self, active: np.ndarray) -> None:
        """One setpoint to every vehicle in the stream: the guidance's command in the
        network, zero velocity outside it; altitude held by the vertical speed."""
        r = self.roster
        on = active if active.size == self.streaming.size else np.zeros_like(self.streaming)
        err = self.mission.fleet.altitude - r.rel_alt
        down = -np.clip(ALT_GAIN * err, -ALT_SPEED, ALT_SPEED)
        forward = np.where(on, self.u1, 0.0)
        turn_cw = np.where(on, -self.u2, 0.0)  # MAVLink yaw rate is clockwise
        boot_ms = int(self.clock.now() * 1000) & 0xFFFFFFFF
        to = np.flatnonzero(self.streaming & ~r.terminated)
        networks = self.network_of[to]
        for network in np.unique(networks).tolist():
            rows = to[networks == network]
            frames = self.link.codecs[network].encode_velocity_setpoints(
                self.sysid_of[rows].tolist(), boot_ms, forward[rows], turn_cw[rows], down[rows]
            )
            self.link.send_frames(network, [r.addr[i] for i in rows.tolist()], frames)

    def _record(
        self, t: float, pose: np.ndarray, info: FleetInfo, picture: Any, active: np.ndarray
    ) -> None:
        mode = self.memory.mode
        acc, recorder = self.acc, self.recorder
        assert acc is not None  # both made by _fly
        assert recorder is not None
        accumulate(acc, t, pose, mode, info, picture.pred_pos, picture.pred_seen, picture.target)
        pred_pose = np.column_stack((picture.pred_pos, picture.pred_heading))
        target = np.array([picture.target[0], picture.target[1], 0.0])
        recorder.put(t, pose, mode, info.cluster, pred_pose, target)
        if self.publisher is not None:
            r = self.roster
            self.publisher.tick(t, pose, r.rel_alt, mode, info.cluster, info.n_clusters, active)
        if self.reporter is not None and self._any_gcs():
            boot_ms = int(self.clock.now() * 1000) & 0xFFFFFFFF
            frames, swarm = self.reporter.tick(t, boot_ms, mode, info.cluster, info.n_clusters)
            for network, frame in frames:
                self.link.send_gcs(network, frame)
            for msg in swarm:
                for network, codec in enumerate(self.link.codecs):
                    self.link.send_gcs(network, codec.encode(msg))
        if self.progress is not None:
            names = {FleetMode(c).name.lower(): int((mode == c).sum()) for c in FleetMode}
            self.progress(Status(t, names, info.n_clusters, acc.survivors, mode.size))

    def _any_gcs(self) -> bool:
        return any(self.router.endpoints(k) for k in range(self.s.networks))

    def _gathered(
        self, pose: np.ndarray, active: np.ndarray, info: FleetInfo, target: np.ndarray
    ) -> bool:
        """The survivors are on the target: every vehicle that can fly in the network is in
        it (none away on a lost link or a recovery), their centroid within r of the target,
        one cluster, no one evading. Operators' vehicles do not count."""
        could = self.flying & ~self.roster.terminated & self.takeovers.free
        if not active.any() or (could & ~active).any() or info.n_clusters != 1:
            return False
        if (self.memory.mode[active] == FleetMode.EVADING).any():
            return False
        centroid = pose[active, :2].mean(axis=0)
        return float(norm(centroid - target)) <= self.params.spacing.r

    def _report_changes(self, active: np.ndarray) -> None:
        left = self.was_active & ~active
        joined = active & ~self.was_active & self.ever_active
        for i in np.flatnonzero(left).tolist():
            if self.roster.terminated[i]:
                why = "flight terminated"
            elif not self.takeovers.free[i]:
                why = "operator"
            else:
                why = "link or OFFBOARD lost"
            kind: EventKind = "inactivated" if self.roster.terminated[i] else "left_network"
            self._vehicle_event(i, f"left the network ({why})", gcs.WARNING, kind)
        for i in np.flatnonzero(joined).tolist():
            self._vehicle_event(i, "rejoined the network", kind="rejoined_network")
