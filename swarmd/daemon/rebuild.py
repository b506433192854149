"""A live mission's outputs rebuilt from what is on disk (`swarmd report`), for a swarmd that was
killed before it wrote them.

From the tick journal (ticklog.py) the trajectory and the metrics are those the daemon would
have written: every tick is folded again through the same accumulator (flightlog.accumulate).
What the journal does not hold is null, and named in `rebuilt.unknown`: the estimation errors
(the fleet's memory is not journalled), the telemetry counters, the events, the bring-up
failures, the skipped periods, the wall time.

From a flight.tlog alone (no journal: any tlog, with the mission that was flown): the ticks are
swarmd's setpoint batches (one per dt, from the first vehicle's bring-up on, so t = 0 is the
first setpoint, not the mission's first guidance tick); each vehicle's pose at a tick is its
newest GLOBAL_POSITION_INT and ATTITUDE (as swarmd reads them) at or before it, NaN before;
the swarm modes and clusters are swarmd's own NAMED_VALUE_INT reports (`swm_mode`,
`swm_clus`, once a second, in the tlog only when a ground station was configured), else
unknown (-1). The metrics that need the modes or the network are null: the tlog does not
hold what the guidance decided. Vehicles are told apart by system id only (a tlog does not say
which MAVLink network a frame came on)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from swarmd.core.fleet import FleetInfo
from swarmd.daemon.flightlog import Recorder, Timing, accumulate, survivors
from swarmd.daemon.link import SYSID
from swarmd.daemon.tick import BODY_HORIZON
from swarmd.daemon.ticklog import Journal
from swarmd.errors import ConfigError
from swarmd.geodesy import Geodesy, from_e7, heading_of_yaw
from swarmd.mavlink import mavutil
from swarmd.mission import Mission
from swarmd.record.estimation import EstimationAccumulator
from swarmd.record.trajectory import UNKNOWN_MODE, Trajectory

NOT_JOURNALLED = (
    "wall_time_s", "vehicles_discovered", "terminated", "bring_up_failures", "skipped_periods",
    "telemetry", "ground_stations", "events", "shared_prey_ticks", "prey_steals",
)  # fmt: skip
SETPOINT = "SET_POSITION_TARGET_LOCAL_NED"


def _estimation_unknown() -> dict[str, Any]:
    """The estimation metrics' names, every value null (the fleet's memory is not on disk)."""
    blank = EstimationAccumulator(n_predators=0, dt=1.0, r=1.0, memory_ticks=1).result()
    return dict.fromkeys(blank)


def from_journal(journal: Journal) -> tuple[dict[str, Any], Trajectory]:
    """The metrics and trajectory of a journalled mission, as far as it was flown."""
    m = journal.mission
    metrics: dict[str, Any] = {"mission": m.name, "seed": m.seed}
    p = journal.params
    if p is None:
        recorder = Recorder(m.fleet.count, len(m.predators.agents))
        timing = Timing()
        flown = 0
    else:
        acc = p.accumulator()
        recorder = Recorder(p.fleet_size, p.n_predators)
        timing = Timing()
        ever = np.zeros(p.fleet_size, dtype=bool)
        empty = np.zeros((p.fleet_size, p.n_predators, 2))
        for k in journal.ticks:
            info = FleetInfo(
                k.cluster, k.n_clusters, k.nearest, *k.edges, empty, np.zeros((p.fleet_size, 2))
            )
            accumulate(acc, k.t, k.pose, k.mode, info, k.pred_pose[:, :2], k.pred_seen, k.target)
            target = np.array([k.target[0], k.target[1], 0.0])
            recorder.put(k.t, k.pose, k.mode, k.cluster, k.pred_pose, target, k.terminated)
            timing.put(*k.timing, period=p.dt)
            ever |= k.active
        metrics.update(acc.result())
        if journal.ticks:
            # Gone: out of the network through the journal's last BODY_HORIZON seconds.
            last = journal.ticks[-1]
            recent = [k.active for k in journal.ticks if k.t >= last.t - BODY_HORIZON]
            gone = ~np.any(recent, axis=0) & ever
            metrics.update(survivors(metrics, last.terminated, gone))
        flown = int(ever.sum())
    unknown = [*_estimation_unknown(), *NOT_JOURNALLED]
    metrics.update(_estimation_unknown())
    metrics.update(timing.result())
    metrics.update(dict.fromkeys(NOT_JOURNALLED))
    metrics["vehicles_flown"] = flown
    metrics["system_ids"] = [sysid for _, sysid in journal.keys]
    metrics["networks"] = [network for network, _ in journal.keys]
    metrics["ended"] = journal.ended
    metrics["rebuilt"] = {
        "from": [str(journal.path)],
        "ticks": len(journal.ticks),
        "last_line_cut": journal.cut,
        "ended_in_journal": journal.ended is not None,
        "unknown": unknown,
    }
    return metrics, recorder.trajectory()


def _read_tlog(path: Path) -> list[Any]:
    try:
        log = mavutil.mavlink_connection(str(path), notimestamps=False)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    kinds = ["GLOBAL_POSITION_INT", "ATTITUDE", "NAMED_VALUE_INT", SETPOINT]
    out: list[Any] = []
    try:
        while (msg := log.recv_match(type=kinds)) is not None:
            out.append(msg)
    finally:
        log.close()
    return out


def from_tlog(path: Path, mission: Mission) -> tuple[dict[str, Any], Trajectory]:
    """The trajectory of the vehicles in a tlog, on swarmd's setpoint ticks, and the metrics
    that it can give (the rest null)."""
    frames = _read_tlog(path)
    sysids = sorted(
        {f.get_srcSystem() for f in frames if f.get_type() == "GLOBAL_POSITION_INT"} - {SYSID}
    )
    if not sysids:
        raise ConfigError(f"{path}: no vehicle's GLOBAL_POSITION_INT in it: nothing to rebuild")
    column = {s: k for k, s in enumerate(sysids)}
    n, n_pred = len(sysids), len(mission.predators.agents)
    geodesy = Geodesy.of(mission)
    pose = np.full((n, 3), np.nan)
    mode = np.full(n, UNKNOWN_MODE, dtype=np.int64)
    cluster = np.full(n, -1, dtype=np.int64)
    recorder = Recorder(n, n_pred)
    no_pred = np.full((n_pred, 3), np.nan)
    no_target = np.full(3, np.nan)
    t0: float | None = None
    last_batch: float | None = None
    modes_seen = False
    for f in frames:
        kind, stamp, src = f.get_type(), float(f._timestamp), f.get_srcSystem()
        if kind == SETPOINT and src == SYSID:
            if stamp != last_batch:  # a tick's setpoints share one stamp
                last_batch = stamp
                t0 = stamp if t0 is None else t0
                recorder.put(stamp - t0, pose, mode, cluster, no_pred, no_target)
        elif kind == "GLOBAL_POSITION_INT" and src in column:
            k = column[src]
            xy = geodesy.world(np.array([from_e7(f.lat)]), np.array([from_e7(f.lon)]))
            pose[k, :2] = xy[0]
        elif kind == "ATTITUDE" and src in column:
            pose[column[src], 2] = heading_of_yaw(np.array([f.yaw]))[0]
        elif kind == "NAMED_VALUE_INT" and src in column:
            name = f.name.rstrip("\x00")
            if name == "swm_mode":
                mode[column[src]] = f.value
                modes_seen = True
            elif name == "swm_clus":
                cluster[column[src]] = f.value
    traj = recorder.trajectory()
    ticks = int(traj.t.size)
    metrics: dict[str, Any] = {"mission": mission.name, "seed": mission.seed}
    blank = EstimationAccumulator(n_predators=0, dt=1.0, r=1.0, memory_ticks=1).result()
    guided = [
        "survivors", "inactivated", "spacing_compliance", "foraging_uav_ticks",
        "spacing_compliance_foraging", "spacing_compliance_gathered", "gathered_uav_ticks",
        "spacing_compliance_reuniting", "reuniting_uav_ticks", "min_separation",
        "predator_min_target_distance", "predator_min_separation", "predator_blocked_ticks",
        "max_clusters", "final_clusters", "time_to_target_s", "last_attack_end_s",
        "transient_s", *blank, *NOT_JOURNALLED, "vehicles_flown", "ended",
    ]  # fmt: skip
    metrics.update(
        {"steps": ticks, "sim_time_s": float(traj.t[-1]) if ticks else 0.0, "fleet_size": n}
    )
    metrics.update(dict.fromkeys(guided))
    metrics["system_ids"] = sysids
    metrics["rebuilt"] = {
        "from": [str(path)],
        "ticks": ticks,
        "t0_unix": t0,  # the tlog's time of t = 0, its first setpoint
        "modes": "swarmd's swm_mode reports (once a second)" if modes_seen else "unknown",
        "unknown": guided,
    }
    return metrics, traj
