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
    m = graph.i.shape[0]
    for q in range(q_all):
        informed = False  # a contact nobody knows or measures costs nothing
        for k in range(n):
            if meas.seen[idx[k], q] or est.age[idx[k], q] != NONE:
                informed = True
                break
        if not informed:
            continue
        # Adapt: psi_k and the age of what it rests on.
        px, py = np.zeros(n), np.zeros(n)
        p_age = np.full(n, NONE, np.int64)
        for k in range(n):
            a = idx[k]
            w_age = est.age[a, q]
            if meas.seen[a, q]:
                zx, zy = meas.pos[a, q, 0], meas.pos[a, q, 1]
                if w_age == NONE or w_age > memory_ticks:
                    px[k], py[k] = zx, zy
                else:
                    px[k] = zx + (1.0 - mu) * (est.pos[a, q, 0] - zx)
                    py[k] = zy + (1.0 - mu) * (est.pos[a, q, 1] - zy)
                p_age[k] = 0
            elif w_age != NONE:
                px[k], py[k] = est.pos[a, q, 0], est.pos[a, q, 1]
                p_age[k] = min(w_age + 1, PRIOR)
        # The freshest age around each UAV, and one estimate of that age (the reference).
        best = p_age.copy()
        ref = np.full(n, -1, np.int64)
        for k in range(n):
            if p_age[k] != NONE:
                ref[k] = k
        for e in range(m):
            i, j = graph.i[e], graph.j[e]
            if p_age[j] != NONE and (best[i] == NONE or p_age[j] < best[i]):
                best[i], ref[i] = p_age[j], j
            if p_age[i] != NONE and (best[j] == NONE or p_age[i] < best[j]):
                best[j], ref[j] = p_age[i], i
        # Combine: psi_ref + sum a (psi_l - psi_ref) / sum a over the freshest.
        wsum, ax, ay = np.zeros(n), np.zeros(n), np.zeros(n)
        for k in range(n):
            if best[k] != NONE and p_age[k] == best[k]:
                r = ref[k]
                wsum[k] += self_w[k]
                ax[k] += self_w[k] * (px[k] - px[r])
                ay[k] += self_w[k] * (py[k] - py[r])
        for e in range(m):
            i, j, w = graph.i[e], graph.j[e], edge_w[e]
            if best[i] != NONE and p_age[j] == best[i]:
                r = ref[i]
                wsum[i] += w
                ax[i] += w * (px[j] - px[r])
                ay[i] += w * (py[j] - py[r])
            if best[j] != NONE and p_age[i] == best[j]:
                r = ref[j]
                wsum[j] += w
                ax[j] += w * (px[i] - px[r])
                ay[j] += w * (py[i] - py[r])
        for k in range(n):
            if best[k] == NONE:
                continue
            a, r = idx[k], ref[k]
            s = wsum[k] if wsum[k] > 0.0 else 1.0
            pos[a, q, 0] = px[r] + ax[k] / s
            pos[a, q, 1] = py[r] + ay[k] / s
            age[a, q] = best[k]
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
