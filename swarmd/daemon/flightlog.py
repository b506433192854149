"""A live mission's flight log: the trajectory as swarmd saw it (the same arrays as the offline
simulator's), the metrics accumulated from it, and the loop's timing."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarmd.core.fleet import FleetInfo
from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.daemon.contacts import Contacts
from swarmd.daemon.link import LinkCounts
from swarmd.daemon.roster import Counts
from swarmd.daemon.router import Router
from swarmd.record.metrics import MetricsAccumulator
from swarmd.record.trajectory import UNKNOWN_MODE, Trajectory

LATE = 0.1  # of a period: setpoints out later than this after the deadline make a late tick


@dataclass(slots=True)
class Recorder:
    """Per guidance tick: what the fleet saw and decided."""

    n: int
    n_pred: int
    t: list[float] = field(default_factory=list)
    fleet_pose: list[FloatArray] = field(default_factory=list)
    fleet_mode: list[IntArray] = field(default_factory=list)
    fleet_cluster: list[IntArray] = field(default_factory=list)
    predator_pose: list[FloatArray] = field(default_factory=list)
    target_pose: list[FloatArray] = field(default_factory=list)
    terminated: list[BoolArray] = field(default_factory=list)

    def put(
        self,
        t: float,
        pose: FloatArray,
        mode: IntArray,
        cluster: IntArray,
        pred_pose: FloatArray,
        target_pose: FloatArray,
        terminated: BoolArray | None = None,
    ) -> None:
        self.t.append(t)
        self.fleet_pose.append(pose.copy())
        self.fleet_mode.append(mode.copy())
        self.fleet_cluster.append(cluster.copy())
        self.predator_pose.append(pred_pose.copy())
        self.target_pose.append(target_pose.copy())
        if terminated is not None:
            self.terminated.append(terminated.copy())

    def trajectory(self, estimation_error: FloatArray | None = None) -> Trajectory:
        """The ticks put so far, with the estimation errors per tick if given."""
        k = len(self.t)

        def stack(rows: list[np.ndarray], shape: tuple[int, ...], dtype: type) -> np.ndarray:
            return np.array(rows, dtype=dtype) if rows else np.zeros((0, *shape), dtype=dtype)

        return Trajectory(
            t=np.array(self.t, dtype=np.float64),
            fleet_pose=stack(self.fleet_pose, (self.n, 3), np.float64),
            fleet_mode=stack(self.fleet_mode, (self.n,), np.int64),
            fleet_cluster=stack(self.fleet_cluster, (self.n,), np.int64),
            predator_pose=stack(self.predator_pose, (self.n_pred, 3), np.float64),
            predator_mode=np.full((k, self.n_pred), UNKNOWN_MODE, dtype=np.int64),
            target_pose=stack(self.target_pose, (3,), np.float64),
            target_mode=np.full(k, UNKNOWN_MODE, dtype=np.int64),
            estimation_error=estimation_error,
            fleet_terminated=(
                stack(self.terminated, (self.n,), np.bool_) if len(self.terminated) == k else None
            ),
        )


@dataclass(slots=True)
class Timing:
    """The guidance loop's deadline record: latency (telemetry snapshot to the last setpoint
    sent, wall seconds) and lateness (setpoints out later than LATE of a period after the
    tick's deadline)."""

    latency: list[float] = field(default_factory=list)
    sending: list[float] = field(default_factory=list)  # the part spent sending setpoints
    behind: list[float] = field(default_factory=list)  # mission s after the deadline
    late: int = 0
    skipped: int = 0  # whole periods missed (the loop resynchronises instead of bursting)
    step_waits: int = 0  # lockstep: ticks that gave up waiting for some vehicle's report

    def put(self, latency: float, sending: float, behind: float, period: float) -> None:
        """One tick: wall seconds from the telemetry read to the last setpoint sent, of which
        `sending` sending them, and mission seconds after the deadline they were out."""
        self.latency.append(latency)
        self.sending.append(sending)
        self.behind.append(behind)
        if behind > LATE * period:
            self.late += 1

    def result(self) -> dict[str, Any]:
        lat = np.array(self.latency) * 1e3
        ticks = len(self.latency)

        def pct(q: float) -> float | None:
            return round(float(np.percentile(lat, q)), 4) if ticks else None

        return {
            "ticks": ticks,
            "late_ticks": self.late,
            "late_tick_fraction": self.late / ticks if ticks else None,
            "skipped_periods": self.skipped,
            "lockstep_timeouts": self.step_waits,
            "tick_behind_ms_p99": (
                round(float(np.percentile(self.behind, 99)) * 1e3, 4) if ticks else None
            ),
            "tick_behind_ms_max": round(max(self.behind) * 1e3, 4) if ticks else None,
            "tick_latency_ms_p50": pct(50),
            "tick_latency_ms_p99": pct(99),
            "tick_latency_ms_max": round(float(lat.max()), 4) if ticks else None,
            "tick_sending_ms_p50": (
                round(float(np.percentile(self.sending, 50)) * 1e3, 4) if ticks else None
            ),
        }


def accumulate(
    acc: MetricsAccumulator,
    t: float,
    pose: FloatArray,
    mode: IntArray,
    info: FleetInfo,
    pred_pos: FloatArray,
    pred_seen: BoolArray,
    target: FloatArray,
) -> None:
    """Fold one live tick into the offline metrics. Predator distances count only predators
    the fleet sees this tick (the others are NaN, which no comparison takes); which prey a
    predator hunts is not observable, so no prey is passed (the shared-prey count stays 0 and
    is reported as unknown)."""
    pred = np.where(pred_seen[:, None], pred_pos, np.nan)
    acc.update(
        t,
        pose[:, :2],
        mode,
        info.nearest,
        (info.edge_i, info.edge_j, info.edge_dist),
        info.n_clusters,
        pred,
        np.full(pred.shape[0], -1, dtype=np.int64),
        target,
    )


def survivors(metrics: dict[str, Any], terminated: BoolArray, gone: BoolArray) -> dict[str, int]:
    """Live, a survivor is a vehicle that neither reported flight termination (a caught one
    does) nor went silent for good (`gone`: nothing heard of it for the body horizon, as a dead
    process), whether or not it was in the network at the last tick: the offline count of UAVs
    not inactive would count every vehicle out of the network at the end (a lossy link, an
    operator's) as caught. That count is kept as `in_network_at_end`."""
    n = int(terminated.size)
    lost = int(np.count_nonzero(terminated))
    silent = int(np.count_nonzero(gone & ~terminated))
    return {
        "survivors": n - lost - silent,
        "inactivated": lost,
        "gone_silent": silent,
        "in_network_at_end": int(metrics.get("survivors", 0)),
    }


def ground_stations(router: Router | None) -> dict[str, object]:
    """What the ground stations were shown and what the forwarding held back (since swarmd
    started): frames forwarded (counted once per station), frames of vehicles not shown,
    frames over the rate cap, and a station's commands to a vehicle it was not shown."""
    if router is None:
        return {}
    f = router.forwarding
    return {
        "vehicles_shown": f.vehicles.describe(),
        "rate_cap_hz": None if f.period == 0.0 else f.rate,
        "frames_forwarded": router.frames_to_gcs,
        "frames_hidden": f.hidden,
        "frames_thinned": f.thinned,
        "commands_to_hidden": router.unshown,
    }


def telemetry(link: LinkCounts, counts: Counts, contacts: Contacts) -> dict[str, int]:
    """The counters of odd input, for metrics: the link's and the roster's since swarmd
    started (a serving swarmd keeps its links across missions), the ADS-B ones per mission."""
    return {
        "frames_in": link.frames_in,
        "frames_out": link.frames_out,
        "parse_errors": link.parse_errors,
        "bad_signatures": link.bad_signatures,
        "handler_errors": link.handler_errors,
        "unknown_system": counts.unknown_system,
        "other_component": counts.other_component,
        "out_of_order": counts.out_of_order,
        "bad_values": counts.bad_values,
        "wrong_address": counts.wrong_address,
        "unsigned_traffic": counts.unsigned,
        "adsb_reports": contacts.reports,
        "adsb_unknown": contacts.unknown,
        "adsb_implausible": contacts.implausible,
    }
