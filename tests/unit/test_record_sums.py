"""MetricsAccumulator's compiled tick sums (swarmd.record.sums) against the plain numpy
accumulation they replaced, kept here as the reference: random sequences of ticks, with UAVs
caught, evading, foraging, reuniting and pursuing, predators entering and leaving the target's
zone, sharing prey and chasing it across the zone, give the same metrics."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.geometry import norm
from swarmd.core.modes import FleetMode
from swarmd.record.metrics import HOLD_FRACTION, MetricsAccumulator


class Reference(MetricsAccumulator):
    """MetricsAccumulator.update as it was in numpy (before the compiled sums)."""

    def update(  # type: ignore[override]
        self, t, fleet_pos, mode, nearest, edges, n_clusters, pred_pos, pred_prey, target,
        pred_mode,
    ):  # fmt: skip
        # A steal: q now pursued by p, at the last tick by o != p still hunting within R_ps.
        for p, q in enumerate(pred_prey):
            for o, before in enumerate(self.pred_prev_prey):
                pursued = q >= 0 and o != p and before == q and pred_mode[o] == 1
                if pursued and np.hypot(*(pred_pos[o] - fleet_pos[q])) <= self.R_ps:
                    self.prey_steals += 1
        self.pred_prev_prey = np.array(pred_prey, dtype=np.int64)
        # The zone in a hunting predator's way: the segment to its prey within r_ft of the target.
        left = self.pred_left_zone | (norm(pred_pos - target[None, :]) >= self.r_ft)
        for p, q in enumerate(pred_prey):
            if q >= 0 and pred_mode[p] == 1 and left[p]:
                a, b = pred_pos[p], fleet_pos[q]
                s = np.clip(np.dot(target - a, b - a) / max(np.dot(b - a, b - a), 1e-300), 0, 1)
                self.predator_blocked_ticks += bool(norm(a + s * (b - a) - target) < self.r_ft)
        self.steps += 1
        active = mode != FleetMode.INACTIVE
        self.survivors = int(active.sum())
        band = (nearest >= self.r - self.eps) & (nearest <= self.r + self.eps)  # eq. (15)
        foraging = mode == FleetMode.FORAGING
        self.foraging_ticks += int(foraging.sum())
        self.compliant_ticks += int((foraging & band).sum())
        reuniting = mode == FleetMode.REUNITING
        self.reuniting_ticks += int(reuniting.sum())
        self.reuniting_compliant_ticks += int((reuniting & band).sum())
        gathered = mode == FleetMode.PURSUING
        self.gathered_ticks += int(gathered.sum())
        self.gathered_compliant_ticks += int((gathered & band).sum())
        calm = active & (mode != FleetMode.EVADING)
        ei, ej, ed = edges
        if ed.size:
            both = np.take(calm, ei) & np.take(calm, ej)
            self.min_separation = min(
                self.min_separation, float(np.min(ed, where=both, initial=np.inf))
            )
        self.max_clusters = max(self.max_clusters, n_clusters)
        self.final_clusters = n_clusters
        if self.n_predators:
            d_target = norm(pred_pos - target[None, :])
            self.pred_left_zone |= d_target >= self.r_ft
            if self.pred_left_zone.any():
                self.predator_min_target_distance = min(
                    self.predator_min_target_distance, float(d_target[self.pred_left_zone].min())
                )
            if self.n_predators > 1:
                d = norm(pred_pos[:, None, :] - pred_pos[None, :, :])
                d[np.diag_indices(self.n_predators)] = np.inf
                self.predator_min_separation = min(self.predator_min_separation, float(d.min()))
            hunted = pred_prey[pred_prey >= 0]
            if hunted.size != np.unique(hunted).size:
                self.shared_prey_ticks += 1
        if (
            self.time_to_target_s is None
            and active.any()
            and float(norm(fleet_pos[active].mean(axis=0) - target)) <= self.r
        ):
            self.time_to_target_s = t
        if (mode == FleetMode.EVADING).any():
            self.last_attack_end = t + self.dt
            self.spacing_held_at = None
        elif (
            self.spacing_held_at is None
            and calm.any()
            and float(band[calm].mean()) >= HOLD_FRACTION
        ):
            self.spacing_held_at = t


@settings(max_examples=120, deadline=None)
@given(st.integers(0, 2**31), st.integers(0, 30), st.integers(0, 4), st.integers(1, 25))
def test_the_compiled_sums_give_the_reference_metrics(
    seed: int, n: int, p: int, ticks: int
) -> None:
    rng = np.random.default_rng(seed)
    kw = {"r": 4.0, "eps": 0.5, "r_ft": 12.0, "dt": 0.1, "fleet_size": n, "n_predators": p,
          "R_ps": float(rng.uniform(5.0, 30.0))}  # fmt: skip
    ours, ref = MetricsAccumulator(**kw), Reference(**kw)
    target = rng.uniform(-10, 10, 2)
    for k in range(ticks):
        pos = target + rng.normal(0.0, 8.0, (n, 2))
        modes = rng.choice([0, 0, 0, 1, 2, 3, 4], n) if rng.random() < 0.8 else np.zeros(n, int)
        nearest = np.where(rng.random(n) < 0.8, rng.uniform(3.0, 5.0, n), np.inf)
        m = int(rng.integers(0, 3 * n + 1))
        i = rng.integers(0, max(n, 1), m)
        j = rng.integers(0, max(n, 1), m)
        edges = (i, j, rng.uniform(1.0, 8.0, m)) if n else (i[:0], j[:0], np.zeros(0))
        pred = target + rng.normal(0.0, 12.0, (p, 2))
        prey = rng.integers(-1, max(n, 1), p) if n else np.full(p, -1)
        pred_mode = rng.integers(0, 3, p).astype(np.int64)
        args = (k * 0.1, pos, modes.astype(np.int64), nearest, edges, int(rng.integers(1, 4)),
                pred, prey.astype(np.int64), target, pred_mode)  # fmt: skip
        ours.update(*args)
        ref.update(*args)
    assert ours.result() == ref.result()


def test_spacing_compliance_is_reported_per_mode() -> None:
    """Each mode's compliance counts its own UAV-ticks only: a foraging UAV off the band does not
    lower the gathered fleet's number, nor a gathered one the foraging number."""
    acc = MetricsAccumulator(r=4.0, eps=0.5, r_ft=12.0, dt=0.1, fleet_size=5, n_predators=0)
    pos = np.zeros((5, 2))
    F, R, P, E = FleetMode.FORAGING, FleetMode.REUNITING, FleetMode.PURSUING, FleetMode.EVADING
    mode = np.array([F, F, R, P, E], dtype=np.int64)
    nearest = np.array([4.0, 9.0, 3.4, 4.4, 1.0])  # in, out, out, in, (evading)
    edges = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    for t in (0.0, 0.1):
        acc.update(t, pos, mode, nearest, edges, 1, np.zeros((0, 2)), np.zeros(0, np.int64),
                   np.zeros(2), np.zeros(0, np.int64))  # fmt: skip
    m = acc.result()
    assert m["spacing_compliance"] == m["spacing_compliance_foraging"] == 0.5
    assert m["foraging_uav_ticks"] == 4
    assert (m["spacing_compliance_reuniting"], m["reuniting_uav_ticks"]) == (0.0, 2)
    assert (m["spacing_compliance_gathered"], m["gathered_uav_ticks"]) == (1.0, 2)


def test_a_mode_never_flown_has_no_compliance() -> None:
    acc = MetricsAccumulator(r=4.0, eps=0.5, r_ft=12.0, dt=0.1, fleet_size=2, n_predators=0)
    edges = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    acc.update(0.0, np.zeros((2, 2)), np.zeros(2, np.int64), np.full(2, 4.0), edges, 1,
               np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(2))  # fmt: skip
    m = acc.result()
    assert m["spacing_compliance_foraging"] == 1.0
    assert m["spacing_compliance_gathered"] is None
    assert m["gathered_uav_ticks"] == 0


def test_a_predator_is_blocked_only_when_its_prey_lies_behind_the_zone() -> None:
    """Predator 0 hunts prey 0 across the target's zone (blocked); predator 1 hunts prey 1 on its
    own side (not); predator 2 is across too but idle (not): one blocked predator-tick."""
    acc = MetricsAccumulator(r=4.0, eps=0.5, r_ft=12.0, dt=0.1, fleet_size=2, n_predators=3)
    fleet = np.array([[-20.0, 1.0], [30.0, 5.0]])
    pred = np.array([[20.0, 0.0], [30.0, -5.0], [0.0, 20.0]])
    prey, pred_mode = np.array([0, 1, 0]), np.array([1, 1, 0])
    edges = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    acc.update(0.0, fleet, np.zeros(2, np.int64), np.full(2, 4.0), edges, 1, pred, prey,
               np.zeros(2), pred_mode)  # fmt: skip
    assert acc.result()["predator_blocked_ticks"] == 1
