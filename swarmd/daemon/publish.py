"""What the daemon tells MQTT while it flies (`swarmd/<swarm-id>/...`, swarmd.mqtt.topics): the
swarm summary about twice a second, every vehicle's state once a second (a tenth of the fleet
each tick at 10 Hz, not all in one tick), and events as they happen; and to the views (the
browser console, swarmd.daemon.outlet) the fleet of the mission and a frame of every tick.
Publishing goes to a Fanout of the MQTT bridge and the views, whose publish never blocks the
flight."""

from __future__ import annotations

import math

import numpy as np

from swarmd.core.modes import FleetMode
from swarmd.daemon.outlet import Fanout, FleetView, SwarmFrame
from swarmd.daemon.tick import Snapshot, TickOut
from swarmd.mission import Mission
from swarmd.mqtt.payloads import Event, EventKind, MissionPhase, Summary, VehicleState
from swarmd.record.metrics import MetricsAccumulator

SUMMARY_PERIOD = 0.5  # mission seconds
VEHICLES_PERIOD = 1.0


def mode_name(code: int) -> str:
    return FleetMode(code).name.lower()


def mode_counts(mode: np.ndarray) -> dict[str, int]:
    """How many UAVs are in each mode, by name, the modes none is in left out (the summary's)."""
    counts = np.bincount(mode, minlength=len(FleetMode))
    return {mode_name(c): int(counts[c]) for c in FleetMode if counts[c]}


def due(n: int, tick: int, slots: int) -> range:
    """The vehicles whose state is published at this tick: every `slots`-th one, starting at
    tick % slots, so that each vehicle is published once every `slots` ticks and no tick
    publishes more than ceil(n / slots) (at 1,000 UAVs all at once cost 4 ms of one tick in
    pydantic alone, every second)."""
    return range(tick % slots, n, slots)


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


class Publisher:
    """The swarm's state onto the outlets, each kind at its own rate; the views first learn
    the mission's fleet."""

    def __init__(
        self, bridge: Fanout, mission_id: str, mission: Mission, keys: list[tuple[int, int]]
    ) -> None:
        self.bridge = bridge
        self.mission_id = mission_id
        self.keys = keys
        bridge.fleet(FleetView(mission_id, mission, list(keys)))
        self.summary_at = -math.inf
        self.slots = max(1, round(VEHICLES_PERIOD / mission.dt))
        self.ticks = 0
        self.mode_said: np.ndarray | None = None
        self.clusters_said = -1

    def event(self, kind: EventKind, t: float, detail: str, vehicle: int | None = None) -> None:
        """An event; a vehicle's named by fleet index and by (network, system id), as the logs
        and the ground stations name it."""
        network, sysid = (None, None) if vehicle is None else self.keys[vehicle]
        self.bridge.publish(
            Event(
                kind=kind, t=t, vehicle=vehicle, sysid=sysid, network=network,
                detail=detail[:200],
            )
        )  # fmt: skip

    def phase(self, t: float, phase: MissionPhase, fleet: int = 0) -> None:
        """A mission state change: an event, and a summary right away."""
        self.event("mission_state", t, f"{self.mission_id}: {phase}")
        self.bridge.publish(
            Summary(
                t=t, mission_id=self.mission_id, mission_state=phase, modes={}, clusters=0,
                survivors=0, fleet=fleet, centroid=None,
            )
        )  # fmt: skip

    def tick(self, snap: Snapshot, out: TickOut, acc: MetricsAccumulator) -> None:
        """After a guidance tick: the frame to the views; mode changes and splits or merges as
        events, the summary and the vehicles' states when due. Survivors are the vehicles that
        did not report flight termination, in the network or not (live, a caught vehicle is
        terminated); the centroid is of those in the network."""
        t, pose, mode, info, active = snap.t, snap.pose, out.mode, out.info, out.active
        terminated, cluster, n_clusters = snap.terminated, info.cluster, info.n_clusters
        p = snap.picture
        if self.bridge.views:  # built only for a view that draws it (MQTT alone takes none)
            self.bridge.frame(
                SwarmFrame(
                    t, pose, np.minimum(snap.pose_age, 1e9), mode, cluster, active, terminated,
                    np.column_stack((p.pred_pos, p.pred_heading)), p.pred_seen, p.target,
                )
            )  # fmt: skip
        if self.mode_said is not None:
            for i in np.flatnonzero(mode != self.mode_said).tolist():
                detail = f"{mode_name(int(self.mode_said[i]))} -> {mode_name(int(mode[i]))}"
                self.event("mode_change", t, detail, i)
        self.mode_said = mode.copy()
        if self.clusters_said >= 0 and n_clusters != self.clusters_said:
            kind: EventKind = (
                "cluster_split" if n_clusters > self.clusters_said else "cluster_merge"
            )
            self.event(kind, t, f"{self.clusters_said} -> {n_clusters} clusters")
        self.clusters_said = n_clusters
        survivors = ~terminated
        if t - self.summary_at >= SUMMARY_PERIOD - 1e-9:
            self.summary_at = t
            centroid = pose[active, :2].mean(axis=0) if active.any() else None
            self.bridge.publish(
                Summary(
                    t=t,
                    mission_id=self.mission_id,
                    mission_state="flying",
                    modes=mode_counts(mode),
                    clusters=n_clusters,
                    survivors=int(survivors.sum()),
                    fleet=int(mode.size),
                    centroid=None if centroid is None else (float(centroid[0]), float(centroid[1])),
                    in_network=int(active.sum()),
                    min_separation=_finite(acc.min_separation),
                    spacing_compliance=acc.spacing_compliance(),
                )
            )
        k, self.ticks = self.ticks, self.ticks + 1
        for i in due(len(self.keys), k, self.slots):
            network, sysid = self.keys[i]
            self.bridge.publish(
                VehicleState(
                    t=t, index=i, sysid=sysid, network=network, x=float(pose[i, 0]),
                    y=float(pose[i, 1]), heading=math.degrees(float(pose[i, 2])),
                    alt=float(snap.rel_alt[i]), mode=mode_name(int(mode[i])),
                    cluster=int(cluster[i]), in_network=bool(active[i]),
                )
            )  # fmt: skip
