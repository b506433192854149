"""Mission metrics, accumulated tick by tick from what the core reports (no I/O, no clock).

Definitions (also in README):
- spacing_compliance: fraction of active FORAGING UAV-ticks whose nearest neighbour lies in
  [r - eps, r + eps] (eq. 15); a UAV with no neighbour in communication range is not compliant.
  spacing_compliance_foraging is the same number under the name of its mode.
- spacing_compliance_gathered: the same fraction over the PURSUING UAV-ticks, the fleet on the
  target: an active UAV within pursuit_radius of the target and no predator sensed within 2 r_p
  (Fig. 2); with a stationary target the gathered fleet, with a fleeing one the chase.
- spacing_compliance_reuniting: the same over the REUNITING UAV-ticks (the network split into
  clusters, eq. 14, no predator near). Each with its count of UAV-ticks (`*_uav_ticks`).
- min_separation: smallest distance between two active UAVs neither of which is EVADING.
- predator_min_target_distance: smallest predator-target distance, counted for each predator
  from the first tick it is outside r_ft (Fig. 10 starts the predators inside the zone).
- predator_blocked_ticks: predator-ticks in which a hunting predator that has left the zone has
  its prey behind the zone (the straight segment to it passes within r_ft of the target): the
  ticks where eq. (26) is what keeps it out, so that predator_min_target_distance says something.
- shared_prey_ticks: ticks in which two predators hunt the same prey (Assumption 1 forbids it).
- prey_steals: times a prey passed to another predator while the one pursuing it was still
  hunting within R_ps of it (Assumption 1 forbids it too), read from the assignment history.
- time_to_target_s: first time the centroid of the surviving UAVs is within r of the target.
- transient_s: time from the start, or from the end of the last tick with a UAV EVADING, until
  spacing holds again: at least `hold_fraction` of the active, non-evading UAVs compliant.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.record.sums import SUMS, tick_sums

HOLD_FRACTION = 0.9


@dataclass(slots=True)
class MetricsAccumulator:
    """Running sums and extremes over the ticks of one run."""

    r: float
    eps: float
    r_ft: float
    dt: float
    fleet_size: int
    n_predators: int
    R_ps: float = float("inf")  # the predators' sensing range, for prey_steals
    steps: int = 0
    compliant_ticks: int = 0
    foraging_ticks: int = 0
    reuniting_ticks: int = 0
    reuniting_compliant_ticks: int = 0
    gathered_ticks: int = 0
    gathered_compliant_ticks: int = 0
    min_separation: float = float("inf")
    predator_min_target_distance: float = float("inf")
    predator_min_separation: float = float("inf")
    shared_prey_ticks: int = 0
    prey_steals: int = 0
    predator_blocked_ticks: int = 0
    max_clusters: int = 0
    final_clusters: int = 0
    time_to_target_s: float | None = None
    last_attack_end: float = 0.0
    spacing_held_at: float | None = None
    survivors: int = field(init=False)
    pred_left_zone: BoolArray = field(init=False)
    pred_prev_prey: IntArray = field(init=False)

    def __post_init__(self) -> None:
        self.survivors = self.fleet_size
        self.pred_left_zone = np.zeros(self.n_predators, dtype=bool)
        self.pred_prev_prey = np.full(self.n_predators, -1, dtype=np.int64)

    def update(
        self,
        t: float,
        fleet_pos: FloatArray,
        mode: IntArray,
        nearest: FloatArray,
        edges: tuple[IntArray, IntArray, FloatArray],
        n_clusters: int,
        pred_pos: FloatArray,
        pred_prey: IntArray,
        target: FloatArray,
        pred_mode: IntArray | None = None,
    ) -> None:
        """Fold in one tick: the state at time t and what the guidance decided at t (the
        tick's sums in one compiled call, swarmd.record.sums). Without the predators' modes
        (live, where they are not observable) no steal is counted."""
        ei, ej, ed = edges
        if pred_mode is None:
            pred_mode = np.full(self.n_predators, -1, dtype=np.int64)
        sums = np.zeros(1, dtype=SUMS)
        tick_sums(
            sums, 0, np.ascontiguousarray(fleet_pos, dtype=np.float64), mode, nearest, ei, ej,
            ed, np.ascontiguousarray(pred_pos, dtype=np.float64), pred_prey,
            np.ascontiguousarray(target, dtype=np.float64), self.pred_left_zone,
            self.r, self.eps, self.r_ft, pred_mode, self.pred_prev_prey, self.R_ps,
        )  # fmt: skip
        self.add(t, sums[0], n_clusters)

    def add(self, t: float, sums: Any, n_clusters: int) -> None:
        """Fold in one tick's sums (a record of swarmd.record.sums.SUMS) and cluster count."""
        self.steps += 1
        self.survivors = int(sums["survivors"])
        self.foraging_ticks += int(sums["foraging"])
        self.compliant_ticks += int(sums["compliant"])
        self.reuniting_ticks += int(sums["reuniting"])
        self.reuniting_compliant_ticks += int(sums["reuniting_compliant"])
        self.gathered_ticks += int(sums["gathered"])
        self.gathered_compliant_ticks += int(sums["gathered_compliant"])
        self.min_separation = min(self.min_separation, float(sums["closest"]))
        self.max_clusters = max(self.max_clusters, n_clusters)
        self.final_clusters = n_clusters
        self.predator_min_target_distance = min(
            self.predator_min_target_distance, float(sums["to_target"])
        )
        self.predator_min_separation = min(self.predator_min_separation, float(sums["pair"]))
        self.shared_prey_ticks += int(sums["shared"])
        self.prey_steals += int(sums["steals"])
        self.predator_blocked_ticks += int(sums["blocked"])
        if self.time_to_target_s is None and sums["centroid"] <= self.r:
            self.time_to_target_s = t
        calm, calm_band = int(sums["calm"]), int(sums["calm_band"])
        if sums["evading"]:
            self.last_attack_end = t + self.dt
            self.spacing_held_at = None
        elif self.spacing_held_at is None and calm and calm_band / calm >= HOLD_FRACTION:
            self.spacing_held_at = t

    def spacing_compliance(self) -> float | None:
        """spacing_compliance so far (see the module's docstring); None before any foraging."""
        return self.compliant_ticks / self.foraging_ticks if self.foraging_ticks else None

    def result(self) -> dict[str, Any]:
        """The metrics as JSON-ready values (None where undefined)."""

        def finite(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        def share(part: int, whole: int) -> float | None:
            return part / whole if whole else None

        transient = (
            None
            if self.spacing_held_at is None
            else round(self.spacing_held_at - self.last_attack_end, 9)
        )
        return {
            "steps": self.steps,
            "sim_time_s": round(self.steps * self.dt, 9),
            "fleet_size": self.fleet_size,
            "survivors": self.survivors,
            "inactivated": self.fleet_size - self.survivors,
            "spacing_compliance": self.spacing_compliance(),
            "foraging_uav_ticks": self.foraging_ticks,
            "spacing_compliance_foraging": self.spacing_compliance(),
            "spacing_compliance_gathered": share(
                self.gathered_compliant_ticks, self.gathered_ticks
            ),
            "gathered_uav_ticks": self.gathered_ticks,
            "spacing_compliance_reuniting": share(
                self.reuniting_compliant_ticks, self.reuniting_ticks
            ),
            "reuniting_uav_ticks": self.reuniting_ticks,
            "min_separation": finite(self.min_separation),
            "predator_min_target_distance": finite(self.predator_min_target_distance),
            "predator_min_separation": finite(self.predator_min_separation),
            "predator_blocked_ticks": self.predator_blocked_ticks,
            "shared_prey_ticks": self.shared_prey_ticks,
            "prey_steals": self.prey_steals,
            "max_clusters": self.max_clusters,
            "final_clusters": self.final_clusters,
            "time_to_target_s": self.time_to_target_s,
            "last_attack_end_s": round(self.last_attack_end, 9),
            "transient_s": transient,
        }


def warm_up() -> None:
    """Compile (or load from the disk cache) the per-tick sums on a tiny tick, so that a live
    mission's first tick does not wait for them."""
    acc = MetricsAccumulator(r=1.0, eps=0.1, r_ft=1.0, dt=0.1, fleet_size=2, n_predators=1)
    pos = np.zeros((2, 2))
    edges = (np.zeros(1, np.int64), np.ones(1, np.int64), np.ones(1))
    acc.update(0.0, pos, np.zeros(2, np.int64), np.ones(2), edges, 1, np.ones((1, 2)),
               np.full(1, -1, np.int64), np.zeros(2))  # fmt: skip
