"""Each UAV's own estimate of the adversaries' positions and velocities, Section V-B: the
adapt-then-combine (ATC) diffusion of eqs. (2)-(5) over the communication graph, then eqs.
(22)-(23) by differencing those estimates.

Contacts are indexed q = 0 .. P - 1 for the predators and q = P for the target. Per UAV k and
contact q the fleet carries w_k (its estimate) and its age: the ticks since the newest
measurement it holds was taken (0: measured this tick, by k or by a neighbour; -1: no estimate).

The measurement (eqs. 2 and 5). The paper's regressor u_k = [cos th_k, sin th_k] projects the
UAV-to-contact offset on the UAV's heading: one scalar, which leaves the lateral component
unobservable for a fleet heading one way. A range-and-bearing sensor measures the whole offset
in the body frame, d_k = R(th_k)(w - x_k) + n_k with R's first row the paper's u_k; with
d^_k = d_k + R x_k (eq. 5) the LMS step of eq. (4), psi = w + mu R^T (d^ - R w), is
psi = w + mu (z - w) with z = R^T d^ = x_k + (w - x_k) + R^T n_k, the measured position. It is
computed as z + (1 - mu)(w - z), so that mu = 1 gives the measurement exactly.

The combine (eqs. 3-4) runs over k and its neighbours holding an estimate, the freshest of
them only (the smallest age): an old estimate never dilutes a new one, the weights are eq.
(3)'s Metropolis weights renormalised over those taken (they still sum to one and vanish
outside N_k), and information travels one hop per tick. It is written as
psi_ref + sum a_l (psi_l - psi_ref) / sum a_l, which equals the weighted mean and gives psi
exactly when all agree: with zero noise every fresh estimate is the truth, bit for bit.

A UAV with no measurement and no neighbour holding an estimate keeps its last (its age grows).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.jit import njit
from swarmd.core.neighbours import NeighbourGraph

NONE = -1  # the age of an estimate not held
PRIOR = 1 << 40  # the age of what was known before the flight: older than any measurement


class Estimates(NamedTuple):
    """Per UAV and contact (N, Q): the estimate w_k and its age in ticks (-1: none)."""

    pos: FloatArray  # (N, Q, 2)
    age: IntArray  # (N, Q)

    @staticmethod
    def initial(n: int, n_predators: int, target: FloatArray) -> Estimates:
        """Nothing known of the predators; the target's position known a priori (Section II:
        the fleet flies to a known target), as a measurement older than any."""
        pos = np.zeros((n, n_predators + 1, 2))
        age = np.full((n, n_predators + 1), NONE, dtype=np.int64)
        pos[:, n_predators] = target
        age[:, n_predators] = PRIOR
        return Estimates(pos, age)


class Measurements(NamedTuple):
    """What each UAV's sensors give this tick: the contact positions measured (N, Q, 2), in the
    world frame (z of the module docstring), and which were measured (N, Q)."""

    pos: FloatArray
    seen: BoolArray


@njit
def sense(
    pose: FloatArray, active: BoolArray, truth: FloatArray, visible: BoolArray,
    sensing_range: float, range_sd: float, bearing_sd: float, noise: FloatArray,
) -> Measurements:  # fmt: skip
    """The measurements an active UAV's range-and-bearing sensor takes of the contacts
    `truth` (Q, 2) that are `visible`: the predators within its sensing range, the target
    always (Section II). `noise` is a (N, Q, 2) standard normal draw (empty for none): the range
    is off by range_sd * noise[..., 0], the bearing by bearing_sd * noise[..., 1]."""
    n, q_all = pose.shape[0], truth.shape[0]
    pos = np.zeros((n, q_all, 2))
    seen = np.zeros((n, q_all), np.bool_)
    noisy = noise.shape[0] > 0
    for k in range(n):
        if not active[k]:
            continue
        x, y = pose[k, 0], pose[k, 1]
        for q in range(q_all):
            if not visible[q]:
                continue
            dx, dy = truth[q, 0] - x, truth[q, 1] - y
            rho = np.sqrt(dx * dx + dy * dy)
            if q < q_all - 1 and rho > sensing_range:
                continue
            seen[k, q] = True
            if noisy:
                rng = max(rho + range_sd * noise[k, q, 0], 0.0)
                bearing = np.arctan2(dy, dx) + bearing_sd * noise[k, q, 1]
                pos[k, q, 0] = x + rng * np.cos(bearing)
                pos[k, q, 1] = y + rng * np.sin(bearing)
            else:
                pos[k, q, 0], pos[k, q, 1] = truth[q, 0], truth[q, 1]
    return Measurements(pos, seen)


@njit
def diffuse(
    graph: NeighbourGraph, edge_w: FloatArray, self_w: FloatArray, idx: IntArray,
    est: Estimates, meas: Measurements, mu: float, memory_ticks: int,
) -> Estimates:  # fmt: skip
    """One ATC tick, eq. (4), for the UAVs `idx` (the graph's nodes, in the fleet's index);
    the other UAVs' estimates are left as they are. The LMS step adapts from the UAV's own
    estimate only while it is recent (age at most `memory_ticks`, the time a threat is
    remembered): an older one says where the contact was, not where it is, and a measurement
    replaces it."""
    n, q_all = idx.shape[0], est.pos.shape[1]
    pos, age = est.pos.copy(), est.age.copy()
    psi = np.zeros((n, q_all, 2))
    psi_age = np.full((n, q_all), NONE, np.int64)
    for k in range(n):  # adapt
        a = idx[k]
        for q in range(q_all):
            w_age = est.age[a, q]
            if meas.seen[a, q]:
                zx, zy = meas.pos[a, q, 0], meas.pos[a, q, 1]
                if w_age == NONE or w_age > memory_ticks:
                    psi[k, q, 0], psi[k, q, 1] = zx, zy
                else:
                    psi[k, q, 0] = zx + (1.0 - mu) * (est.pos[a, q, 0] - zx)
                    psi[k, q, 1] = zy + (1.0 - mu) * (est.pos[a, q, 1] - zy)
                psi_age[k, q] = 0
            elif w_age != NONE:
                psi[k, q, 0], psi[k, q, 1] = est.pos[a, q, 0], est.pos[a, q, 1]
                psi_age[k, q] = min(w_age + 1, PRIOR)
    # The freshest age among k and its neighbours, and a reference estimate of that age.
    best = psi_age.copy()
    for e in range(graph.i.shape[0]):
        i, j = graph.i[e], graph.j[e]
        for q in range(q_all):
            if psi_age[j, q] != NONE and (best[i, q] == NONE or psi_age[j, q] < best[i, q]):
                best[i, q] = psi_age[j, q]
            if psi_age[i, q] != NONE and (best[j, q] == NONE or psi_age[i, q] < best[j, q]):
                best[j, q] = psi_age[i, q]
    ref = np.full((n, q_all), -1, np.int64)
    for k in range(n):
        for q in range(q_all):
            if best[k, q] != NONE and psi_age[k, q] == best[k, q]:
                ref[k, q] = k
    for e in range(graph.i.shape[0]):
        i, j = graph.i[e], graph.j[e]
        for q in range(q_all):
            if ref[i, q] < 0 and best[i, q] != NONE and psi_age[j, q] == best[i, q]:
                ref[i, q] = j
            if ref[j, q] < 0 and best[j, q] != NONE and psi_age[i, q] == best[j, q]:
                ref[j, q] = i
    # Combine: psi_ref + sum a (psi_l - psi_ref) / sum a over the freshest.
    wsum = np.zeros((n, q_all))
    acc = np.zeros((n, q_all, 2))
    for k in range(n):
        for q in range(q_all):
            if best[k, q] != NONE and psi_age[k, q] == best[k, q]:
                wsum[k, q] += self_w[k]
                r = ref[k, q]
                acc[k, q, 0] += self_w[k] * (psi[k, q, 0] - psi[r, q, 0])
                acc[k, q, 1] += self_w[k] * (psi[k, q, 1] - psi[r, q, 1])
    for e in range(graph.i.shape[0]):
        i, j, w = graph.i[e], graph.j[e], edge_w[e]
        for q in range(q_all):
            if best[i, q] != NONE and psi_age[j, q] == best[i, q]:
                r = ref[i, q]
                wsum[i, q] += w
                acc[i, q, 0] += w * (psi[j, q, 0] - psi[r, q, 0])
                acc[i, q, 1] += w * (psi[j, q, 1] - psi[r, q, 1])
            if best[j, q] != NONE and psi_age[i, q] == best[j, q]:
                r = ref[j, q]
                wsum[j, q] += w
                acc[j, q, 0] += w * (psi[i, q, 0] - psi[r, q, 0])
                acc[j, q, 1] += w * (psi[i, q, 1] - psi[r, q, 1])
    for k in range(n):
        a = idx[k]
        for q in range(q_all):
            if best[k, q] == NONE:
                continue
            r = ref[k, q]
            s = wsum[k, q] if wsum[k, q] > 0.0 else 1.0
            pos[a, q, 0] = psi[r, q, 0] + acc[k, q, 0] / s
            pos[a, q, 1] = psi[r, q, 1] + acc[k, q, 1] / s
            age[a, q] = best[k, q]
    return Estimates(pos, age)


@njit
def velocities(before: Estimates, after: Estimates, idx: IntArray, dt: float) -> FloatArray:
    """Eqs. (22)-(23) for the UAVs `idx`: v = (w_k - w_{k-1}) / (the time between the two
    estimates' measurements), (n, Q, 2); zero where either is missing or a priori, or nothing
    new came (both rest on the same measurement). With a fresh measurement on consecutive ticks the
    interval is dt, as printed."""
    n, q_all = idx.shape[0], after.pos.shape[1]
    out = np.zeros((n, q_all, 2))
    for k in range(n):
        a = idx[k]
        for q in range(q_all):
            was, now = before.age[a, q], after.age[a, q]
            if min(was, now) == NONE or max(was, now) == PRIOR:  # missing, or a priori
                continue
            ticks = 1 + was - now
            if ticks <= 0:
                continue
            span = ticks * dt
            out[k, q, 0] = (after.pos[a, q, 0] - before.pos[a, q, 0]) / span
            out[k, q, 1] = (after.pos[a, q, 1] - before.pos[a, q, 1]) / span
    return out


@njit
def memory_ticks(memory: float, dt: float) -> int:
    """The ticks an estimate not refreshed still counts as a threat (`memory` seconds)."""
    return int(np.floor(memory / dt + 1e-9))


@njit
def usable(est: Estimates, idx: IntArray, memory_ticks: int) -> BoolArray:
    """(n, Q): the estimates of the UAVs `idx` recent enough for the laws to act on (age at
    most `memory_ticks`; the target's always, known a priori)."""
    n, q_all = idx.shape[0], est.age.shape[1]
    out = np.zeros((n, q_all), np.bool_)
    for k in range(n):
        for q in range(q_all):
            a = est.age[idx[k], q]
            out[k, q] = a != NONE and (q == q_all - 1 or a <= memory_ticks)
    return out
