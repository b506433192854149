"""Predator behaviour, Algorithm 3, eqs. (25)-(29), under Assumption 1.

Readings: the collision-avoidance step (eq. 26) is conditioned on ||w^p - T|| < r_pp in the text,
a typo for r_ft. To keep a predator out of the no-go circle rather than push it out once inside,
the zone already repels within r_ft + guard, and there the inward radial part of the predator's
velocity is removed, so a predator whose prey is across the zone skirts its edge. The avoidance
terms act in idle mode too: the paper's Fig. 10 starts both predators inside the circle, and
eq. (26) is what gets them out.
"""

from __future__ import annotations

import numpy as np

from swarmd.core.modes import PredatorMode
from swarmd.core.params import PredatorParams
from tests.oracle.geometry import BoolArray, FloatArray, IntArray, norm, saturate, unit


def prey_distances(pred_pos: FloatArray, prey_pos: FloatArray) -> FloatArray:
    """(P, n) predator-prey distances, computed once per tick for eqs. (27) and step 3."""
    dx = pred_pos[:, 0, None] - prey_pos[None, :, 0]
    dy = pred_pos[:, 1, None] - prey_pos[None, :, 1]
    out: FloatArray = np.sqrt(dx * dx + dy * dy)
    return out


def assign_prey(
    pred_pos: FloatArray,
    hunting: BoolArray,
    prey_pos: FloatArray,
    dist: FloatArray | None = None,
    kept: IntArray | None = None,
    R_ps: float = np.inf,
    target: FloatArray | None = None,
) -> IntArray:
    """Eq. (27) under Assumption 1: a hunting predator keeps its prey (`kept`, local indices)
    while it is within R_ps, the closer keeper winning a prey claimed twice; the others take the
    nearest free prey, conflicts going to the closer predator (greedy on distance).

    With a `target` (prey priority, Section VIII), the others take instead the free prey within
    R_ps closest to the target, a prey two of them want going to the closer predator."""
    n_pred = pred_pos.shape[0]
    prey = np.full(n_pred, -1, dtype=np.int64)
    if prey_pos.shape[0] == 0 or not hunting.any():
        return prey
    dist = prey_distances(pred_pos, prey_pos) if dist is None else dist.copy()
    n_prey = prey_pos.shape[0]
    kept = np.full(n_pred, -1) if kept is None else kept
    claims = sorted(
        (float(dist[p, kept[p]]), p)
        for p in range(n_pred)
        if hunting[p] and 0 <= kept[p] < n_prey and dist[p, kept[p]] <= R_ps
    )
    for _, p in claims:
        if kept[p] not in prey:
            prey[p] = kept[p]
    if target is None:
        key = dist.copy()
    else:
        to_target = norm(prey_pos - target)
        key = np.where(dist <= R_ps, to_target[None, :], np.inf)
    for m in (dist, key):
        m[~hunting | (prey >= 0)] = np.inf
        m[:, prey[prey >= 0]] = np.inf
    for _ in range(min(int((hunting & (prey < 0)).sum()), n_prey)):
        best = key == key.min()  # the best rank; among equals, the closer predator
        flat = int(np.argmin(np.where(best, dist, np.inf)))
        p, q = divmod(flat, n_prey)
        if not np.isfinite(key[p, q]):
            break
        prey[p] = q
        for m in (dist, key):
            m[p, :] = np.inf
            m[:, q] = np.inf
    return prey


def predator_modes(
    pred_pos: FloatArray,
    prev_mode: IntArray,
    home: FloatArray,
    prey_pos: FloatArray,
    R_ps: float,
    territory: float,
    dist: FloatArray | None = None,
) -> IntArray:
    """Steps 3 and 8: hunting while any active prey is within R_ps, idle otherwise.

    Chase abandonment (Remark 4, one of the paper's open problems): a predator that finds itself
    farther than `territory` from its home (its starting point) gives the chase up and returns,
    ignoring prey, until it is back within a quarter of that distance. With an infinite
    territory, the paper's behaviour, no chase is ever abandoned.
    """
    from_home = norm(pred_pos - home)
    returning = (from_home > territory) | (
        (prev_mode == PredatorMode.RETURNING) & (from_home > 0.25 * territory)
    )
    if prey_pos.shape[0] == 0:
        hunting = np.zeros(pred_pos.shape[0], dtype=bool)
    else:
        d = prey_distances(pred_pos, prey_pos) if dist is None else dist
        hunting = d.min(axis=1) <= R_ps
    mode = np.where(hunting, PredatorMode.HUNTING, PredatorMode.IDLE)
    return np.where(returning, PredatorMode.RETURNING, mode).astype(np.int64)


def separation(pred_pos: FloatArray, r_pp: float) -> FloatArray:
    """delta^p of eq. (25): (r_pp - d) u(w_l - w_j) summed over predators j closer than r_pp."""
    off = pred_pos[:, None, :] - pred_pos[None, :, :]
    d = norm(off)
    close = (d < r_pp) & (d > 0.0)
    mag = np.where(close, r_pp - d, 0.0)
    out: FloatArray = np.einsum("pq,pqi->pi", mag, unit(off))
    return out


def zone_repulsion(pred_pos: FloatArray, target: FloatArray, radius: float) -> FloatArray:
    """delta^T of eq. (26): (radius - d) u(w^p - T) inside `radius` of the target."""
    off = pred_pos - target[None, :]
    d = norm(off)
    return np.where((d < radius)[:, None], (radius - d)[:, None] * unit(off), 0.0)


def predator_velocity(
    pred_pos: FloatArray,
    mode: IntArray,
    prey: IntArray,
    prey_pos: FloatArray,
    target: FloatArray,
    home: FloatArray,
    p: PredatorParams,
) -> FloatArray:
    """Eq. (29): v^p = v_max (gamma3 v^p_h + gamma4 delta^p + gamma5 delta^T), saturated at
    v_max per predator. The gammas are dimensionless weights and each predator's own top speed
    scales them, so "predator speed" means what it says (the paper gives no speed). A returning
    predator's v^p_h points home instead of at a prey."""
    hunt = np.zeros_like(pred_pos)
    chasing = (mode == PredatorMode.HUNTING) & (prey >= 0)
    if chasing.any():
        hunt[chasing] = unit(prey_pos[prey[chasing]] - pred_pos[chasing])  # eq. (28)
    back = mode == PredatorMode.RETURNING
    if back.any():
        hunt[back] = unit(home[back] - pred_pos[back])
    guard_radius = p.r_ft + p.guard
    v = p.v_max[:, None] * (
        p.gamma3 * hunt
        + p.gamma4 * separation(pred_pos, p.r_pp)
        + p.gamma5 * zone_repulsion(pred_pos, target, guard_radius)
    )
    # Within the guard band, remove any motion toward the target: skirt the zone.
    out = unit(pred_pos - target[None, :])
    inward = np.minimum(np.einsum("pi,pi->p", v, out), 0.0)
    near = norm(pred_pos - target[None, :]) < guard_radius
    v = v - np.where(near, inward, 0.0)[:, None] * out
    return saturate(v, p.v_max)
