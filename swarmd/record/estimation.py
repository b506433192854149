"""How well the fleet knows the adversaries (Section V-B), accumulated tick by tick.

Definitions (also in README):
- estimation_error_p50 / _p95 / _max: the distance from a UAV's estimate of a predator to the
  predator, over every (active UAV, predator, tick) where the estimate is one the laws act on
  (swarmd.core.estimates.usable). Percentiles are read from a histogram with bins 1 % wide
  (log-spaced from 0.1 mm to 10 km), the maximum is exact. Live, "the predator" is the newest
  report of any vehicle, not the truth (which the daemon does not know).
- target_error_max / _mean: the same for the target, every active UAV, every tick.
- consensus_time_s: per predator, the time from the tick it is first measured until the tick
  when every active UAV of each cluster that measures it holds an estimate of it, all within
  CONSENSUS_TOL_R * r of their cluster's mean; the largest over the predators that were seen
  (consensus_time_mean_s: their mean). consensus_unreached: predators seen that never got there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from swarmd.core.estimates import NONE, Estimates, memory_ticks
from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.jit import njit

CONSENSUS_TOL_R = 0.5  # agreement within r/2: the spacing the fleet must keep
EDGES = np.geomspace(1e-4, 1e4, 1853)  # bins of 1 %: 1.01 ** 1852 = 1e8
ROW = 5  # per tick: predator error max, sum, count; target error max, sum


class EstimationBlock(NamedTuple):
    """Where a block of ticks writes its estimation sums (`estimation_sums`)."""

    rows: FloatArray  # (m, ROW)
    hist: IntArray  # (len(EDGES) + 1,), the whole run's
    sighted: BoolArray  # (m, P)
    agreed: BoolArray  # (m, P)
    edges: FloatArray
    memory_ticks: int
    tol: float


@njit
def estimation_sums(
    rows: FloatArray, hist: IntArray, sighted: BoolArray, agreed: BoolArray, i: int,
    est: Estimates, active: BoolArray, truth: FloatArray, cluster: IntArray, n_clusters: int,
    memory_ticks: int, tol: float, edges: FloatArray,
) -> None:  # fmt: skip
    """Tick i's errors into rows[i] (ROW values) and `hist` (len(edges) + 1 bins: below the
    first edge, between edges, above the last), which predators were measured (sighted[i]) and
    which reached consensus (agreed[i]). `truth` (P + 1, 2): the predators, then the target
    (NaN rows are not compared)."""
    n, q_all = est.age.shape[0], truth.shape[0]
    n_pred = q_all - 1
    pmax, psum, pcount, tmax, tsum = 0.0, 0.0, 0.0, 0.0, 0.0
    for k in range(n):
        if not active[k]:
            continue
        for q in range(q_all):
            a = est.age[k, q]
            if a == NONE or (q < n_pred and a > memory_ticks) or np.isnan(truth[q, 0]):
                continue  # not acted on, or (live) no report to compare with
            dx = est.pos[k, q, 0] - truth[q, 0]
            dy = est.pos[k, q, 1] - truth[q, 1]
            e = np.sqrt(dx * dx + dy * dy)
            if q == n_pred:
                tmax = max(tmax, e)
                tsum += e
                continue
            pmax = max(pmax, e)
            psum += e
            pcount += 1.0
            hist[np.searchsorted(edges, e, side="right")] += 1
    rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3], rows[i, 4] = pmax, psum, pcount, tmax, tsum
    # Consensus per predator, over the clusters in which some UAV measured it this tick.
    m = max(n_clusters, 1)
    for p in range(n_pred):
        measuring = np.zeros(m, np.bool_)
        for k in range(n):
            if active[k] and cluster[k] >= 0 and est.age[k, p] == 0:
                measuring[cluster[k]] = True
        sighted[i, p] = measuring.any()
        if not sighted[i, p]:
            agreed[i, p] = False
            continue
        total = np.zeros((m, 2))
        count = np.zeros(m)
        ok = True
        for k in range(n):
            c = cluster[k]
            if not active[k] or c < 0 or not measuring[c]:
                continue
            if est.age[k, p] == NONE:
                ok = False
                break
            total[c, 0] += est.pos[k, p, 0]
            total[c, 1] += est.pos[k, p, 1]
            count[c] += 1.0
        if ok:
            for k in range(n):
                c = cluster[k]
                if not active[k] or c < 0 or not measuring[c]:
                    continue
                dx = est.pos[k, p, 0] - total[c, 0] / count[c]
                dy = est.pos[k, p, 1] - total[c, 1] / count[c]
                if dx * dx + dy * dy > tol * tol:
                    ok = False
                    break
        agreed[i, p] = ok


@dataclass(slots=True)
class EstimationAccumulator:
    """Running estimation metrics of one run; `series` keeps each tick's largest errors for
    the timeseries panel."""

    n_predators: int
    dt: float
    r: float
    memory_ticks: int = 0
    hist: IntArray = field(init=False)
    max_error: float = 0.0
    samples: int = 0
    target_max: float = 0.0
    target_sum: float = 0.0
    target_samples: int = 0
    first_seen: list[float | None] = field(init=False)
    consensus: list[float | None] = field(init=False)
    series: list[tuple[float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.hist = np.zeros(EDGES.shape[0] + 1, dtype=np.int64)
        self.first_seen = [None] * self.n_predators
        self.consensus = [None] * self.n_predators

    @property
    def tol(self) -> float:
        return CONSENSUS_TOL_R * self.r

    def block(self, m: int) -> EstimationBlock:
        """Where `m` ticks of `estimation_sums` write (the histogram is the run's own)."""
        p = self.n_predators
        return EstimationBlock(
            np.zeros((m, ROW)), self.hist, np.zeros((m, p), dtype=bool),
            np.zeros((m, p), dtype=bool), EDGES, self.memory_ticks, self.tol,
        )  # fmt: skip

    def add_block(self, t0: float, b: EstimationBlock, m: int, active: IntArray) -> None:
        """Fold in the first `m` ticks of a block flown from time t0 (`active`: how many UAVs
        were active at each)."""
        for i in range(m):
            self.add(t0 + i * self.dt, b.rows[i], b.sighted[i], b.agreed[i], int(active[i]))

    def update(
        self, t: float, est: Estimates, active: BoolArray, truth: FloatArray, cluster: IntArray,
        n_clusters: int,
    ) -> None:  # fmt: skip
        """Fold in one tick (the daemon's way; the simulator folds in whole blocks)."""
        b = self.block(1)
        estimation_sums(
            b.rows, b.hist, b.sighted, b.agreed, 0, est, np.ascontiguousarray(active, dtype=bool),
            np.ascontiguousarray(truth, dtype=np.float64), cluster, n_clusters,
            b.memory_ticks, b.tol, b.edges,
        )  # fmt: skip
        self.add(t, b.rows[0], b.sighted[0], b.agreed[0], int(np.count_nonzero(active)))

    def add(
        self, t: float, row: FloatArray, sighted: BoolArray, agreed: BoolArray, active: int
    ) -> None:
        """Fold in one tick's row of `estimation_sums` (its histogram counts are already in)."""
        count = int(row[2])
        self.samples += count
        self.max_error = max(self.max_error, float(row[0]))
        self.target_max = max(self.target_max, float(row[3]))
        self.target_sum += float(row[4])
        self.target_samples += active
        self.series.append((float(row[0]) if count else float("nan"), float(row[3])))
        for p in range(self.n_predators):
            if self.first_seen[p] is None and sighted[p]:
                self.first_seen[p] = t
            if self.first_seen[p] is not None and self.consensus[p] is None and agreed[p]:
                self.consensus[p] = t

    def percentile(self, q: float) -> float | None:
        """The q-th percentile of the predator errors: the upper edge of the bin that holds it
        (0 when it falls below 0.1 mm)."""
        if not self.samples:
            return None
        k = int(np.searchsorted(np.cumsum(self.hist), q / 100.0 * self.samples, side="left"))
        if k == 0:
            return 0.0
        return float(EDGES[min(k, EDGES.shape[0] - 1)])

    def series_array(self) -> FloatArray:
        """(T, 2): per tick the largest predator and target errors (NaN: no estimate held)."""
        return np.array(self.series, dtype=np.float64).reshape(-1, 2)

    def result(self) -> dict[str, Any]:
        seen = [
            (c - s) if c is not None else None
            for s, c in zip(self.first_seen, self.consensus, strict=True)
            if s is not None
        ]
        reached = [round(x, 9) for x in seen if x is not None]
        return {
            "estimation_error_p50": self.percentile(50.0),
            "estimation_error_p95": self.percentile(95.0),
            "estimation_error_max": self.max_error if self.samples else None,
            "estimation_samples": self.samples,
            "target_error_max": self.target_max if self.target_samples else None,
            "target_error_mean": (
                self.target_sum / self.target_samples if self.target_samples else None
            ),
            "consensus_time_s": max(reached) if reached else None,
            "consensus_time_mean_s": sum(reached) / len(reached) if reached else None,
            "consensus_unreached": sum(x is None for x in seen),
        }


def warm_up() -> None:
    """Compile (or load from the disk cache) the per-tick estimation sums on a tiny tick, so
    that a live mission's first tick does not wait for them."""
    acc = EstimationAccumulator(n_predators=1, dt=0.1, r=1.0, memory_ticks=memory_ticks(1.0, 0.1))
    est = Estimates.initial(2, 1, np.zeros(2))
    acc.update(0.0, est, np.ones(2, dtype=bool), np.zeros((2, 2)), np.zeros(2, np.int64), 1)
