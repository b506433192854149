"""Predator behaviour, Algorithm 3, eqs. (25)-(29), under Assumption 1.

Readings: the collision-avoidance step (eq. 26) is conditioned on ||w^p - T|| < r_pp in the text,
a typo for r_ft. To keep a predator out of the no-go circle rather than push it out once inside,
the zone already repels within r_ft + guard, and there the inward radial part of the predator's
velocity is removed, so a predator whose prey is across the zone skirts its edge. The avoidance
terms act in idle mode too: the paper's Fig. 10 starts both predators inside the circle, and
eq. (26) is what gets them out.

`p` is the predators' record (swarmd.core.params.PredatorParams); their speed limits, one per
predator, come as the array `v_max`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray, IntArray, saturate2, unit2
from swarmd.core.jit import njit
from swarmd.core.modes import PredatorMode

IDLE, HUNTING, RETURNING = (
    int(PredatorMode.IDLE),
    int(PredatorMode.HUNTING),
    int(PredatorMode.RETURNING),
)


@njit
def prey_distances(pred_pos: FloatArray, prey_pos: FloatArray) -> FloatArray:
    """(P, n) predator-prey distances, computed once per tick for eq. (27) and step 3."""
    out = np.empty((pred_pos.shape[0], prey_pos.shape[0]))
    for p in range(pred_pos.shape[0]):
        for q in range(prey_pos.shape[0]):
            dx = pred_pos[p, 0] - prey_pos[q, 0]
            dy = pred_pos[p, 1] - prey_pos[q, 1]
            out[p, q] = np.sqrt(dx * dx + dy * dy)
    return out


@njit
def target_distances(prey_pos: FloatArray, target: FloatArray) -> FloatArray:
    """(n,) prey-target distances, the ranking key of eq. (27) when prey closer to the target
    come first."""
    out = np.empty(prey_pos.shape[0])
    for q in range(prey_pos.shape[0]):
        dx = prey_pos[q, 0] - target[0]
        dy = prey_pos[q, 1] - target[1]
        out[q] = np.sqrt(dx * dx + dy * dy)
    return out


@njit
def assign_prey(
    dist: FloatArray,
    hunting: BoolArray,
    kept: IntArray,
    R_ps: float,
    to_target: FloatArray,
    by_target: bool,
) -> IntArray:
    """Eq. (27) under Assumption 1 ("a prey cannot be attacked by predator j if it is already in
    pursuit by predator i"), from the (P, n) distances: a hunting predator keeps the prey it
    pursued (`kept`, -1 for none) until it catches it, loses it (out of R_ps) or abandons the
    chase (it is no longer hunting); a prey claimed by two keepers stays with the closer. Every
    other hunting predator takes the nearest prey nobody pursues, conflicts going to the closer
    predator (greedy on distance, the first minimum on a tie). The paper's predators attack the
    nearest prey; re-deciding that every tick would let a closer predator take another's prey.

    Prey priority (`by_target`, Section VIII's "high score values given to those prey that are
    closer to the target"): a predator takes instead, among the free prey within R_ps, the one
    closest to the target (`to_target`, (n,)); the greedy order is then that distance first and
    the predator's distance second, so two predators wanting one prey leave it to the closer,
    and a predator with no free prey within R_ps takes none. Keepers are as above."""
    n_pred, n_prey = dist.shape
    prey = np.full(n_pred, -1, np.int64)
    if n_prey == 0:
        return prey
    taken = np.zeros(n_prey, np.bool_)
    keep_d = np.full(n_pred, np.inf)
    for p in range(n_pred):
        q = kept[p]
        if hunting[p] and 0 <= q < n_prey and dist[p, q] <= R_ps:
            keep_d[p] = dist[p, q]
    for p in np.argsort(keep_d, kind="mergesort"):
        if np.isfinite(keep_d[p]) and not taken[kept[p]]:
            prey[p] = kept[p]
            taken[kept[p]] = True
    d = dist.copy()  # the tie-break: the predator's distance
    key = dist.copy()  # the ranking: the predator's distance, or the prey's to the target
    if by_target:
        for p in range(n_pred):
            for q in range(n_prey):
                key[p, q] = to_target[q] if dist[p, q] <= R_ps else np.inf
    rounds = 0
    for p in range(n_pred):
        if hunting[p] and prey[p] < 0:
            rounds += 1
        else:
            d[p, :] = np.inf
            key[p, :] = np.inf
    for q in range(n_prey):
        if taken[q]:
            d[:, q] = np.inf
            key[:, q] = np.inf
    for _ in range(min(rounds, n_prey)):
        bp, bq, bk, bd = 0, 0, key[0, 0], d[0, 0]
        for p in range(n_pred):
            for q in range(n_prey):
                if key[p, q] < bk or (key[p, q] == bk and d[p, q] < bd):
                    bp, bq, bk, bd = p, q, key[p, q], d[p, q]
        if not np.isfinite(bk):
            break
        prey[bp] = bq
        d[bp, :] = np.inf
        d[:, bq] = np.inf
        key[bp, :] = np.inf
        key[:, bq] = np.inf
    return prey


@njit
def predator_modes(
    pred_pos: FloatArray,
    prev_mode: IntArray,
    home: FloatArray,
    dist: FloatArray,
    R_ps: float,
    territory: float,
) -> IntArray:
    """Steps 3 and 8: hunting while any active prey is within R_ps (`dist`, (P, n)), idle
    otherwise.

    Chase abandonment (Remark 4, one of the paper's open problems): a predator that finds itself
    farther than `territory` from its home (its starting point) gives the chase up and returns,
    ignoring prey, until it is back within a quarter of that distance. With an infinite
    territory, the paper's behaviour, no chase is ever abandoned.
    """
    n_pred = pred_pos.shape[0]
    mode = np.empty(n_pred, np.int64)
    for p in range(n_pred):
        hx, hy = pred_pos[p, 0] - home[p, 0], pred_pos[p, 1] - home[p, 1]
        from_home = np.sqrt(hx * hx + hy * hy)
        returning = from_home > territory or (
            prev_mode[p] == RETURNING and from_home > 0.25 * territory
        )
        hunting = dist.shape[1] > 0 and dist[p].min() <= R_ps
        mode[p] = RETURNING if returning else (HUNTING if hunting else IDLE)
    return mode


@njit
def separation_one(pred_pos: FloatArray, p: int, r_pp: float) -> tuple[float, float]:
    """delta^p of eq. (25) for predator p: (r_pp - d) u(w_p - w_j) over predators j closer
    than r_pp."""
    sx, sy = 0.0, 0.0
    for q in range(pred_pos.shape[0]):
        ox, oy = pred_pos[p, 0] - pred_pos[q, 0], pred_pos[p, 1] - pred_pos[q, 1]
        d = np.sqrt(ox * ox + oy * oy)
        if d < r_pp and d > 0.0:
            ux, uy = unit2(ox, oy)
            sx += (r_pp - d) * ux
            sy += (r_pp - d) * uy
    return sx, sy


@njit
def zone_one(x: float, y: float, target: FloatArray, radius: float) -> tuple[float, float]:
    """delta^T of eq. (26): (radius - d) u(w^p - T) inside `radius` of the target."""
    ox, oy = x - target[0], y - target[1]
    d = np.sqrt(ox * ox + oy * oy)
    if d < radius:
        ux, uy = unit2(ox, oy)
        return (radius - d) * ux, (radius - d) * uy
    return 0.0, 0.0


@njit
def separation(pred_pos: FloatArray, r_pp: float) -> FloatArray:
    """`separation_one` for every predator."""
    out = np.empty((pred_pos.shape[0], 2))
    for p in range(pred_pos.shape[0]):
        out[p, 0], out[p, 1] = separation_one(pred_pos, p, r_pp)
    return out


@njit
def zone_repulsion(pred_pos: FloatArray, target: FloatArray, radius: float) -> FloatArray:
    """`zone_one` for every predator."""
    out = np.empty((pred_pos.shape[0], 2))
    for p in range(pred_pos.shape[0]):
        out[p, 0], out[p, 1] = zone_one(pred_pos[p, 0], pred_pos[p, 1], target, radius)
    return out


@njit
def predator_velocity(
    pred_pos: FloatArray,
    mode: IntArray,
    prey: IntArray,
    prey_pos: FloatArray,
    target: FloatArray,
    home: FloatArray,
    p: Any,
    v_max: FloatArray,
) -> FloatArray:
    """Eq. (29): v^p = v_max (gamma3 v^p_h + gamma4 delta^p + gamma5 delta^T), saturated at
    v_max per predator. The gammas are dimensionless weights and each predator's own top speed
    scales them, so "predator speed" means what it says (the paper gives no speed). A returning
    predator's v^p_h points home instead of at a prey; within the guard band any motion toward
    the target is removed (the predator skirts the zone)."""
    n_pred = pred_pos.shape[0]
    guard_radius = p.r_ft + p.guard
    out = np.empty((n_pred, 2))
    for j in range(n_pred):
        px, py = pred_pos[j, 0], pred_pos[j, 1]
        hx, hy = 0.0, 0.0
        if mode[j] == HUNTING and prey[j] >= 0:
            q = prey[j]
            hx, hy = unit2(prey_pos[q, 0] - px, prey_pos[q, 1] - py)  # eq. (28)
        elif mode[j] == RETURNING:
            hx, hy = unit2(home[j, 0] - px, home[j, 1] - py)
        sx, sy = separation_one(pred_pos, j, p.r_pp)
        zx, zy = zone_one(px, py, target, guard_radius)
        vm = v_max[j]
        vx = vm * (p.gamma3 * hx + p.gamma4 * sx + p.gamma5 * zx)
        vy = vm * (p.gamma3 * hy + p.gamma4 * sy + p.gamma5 * zy)
        ox, oy = px - target[0], py - target[1]
        outx, outy = unit2(ox, oy)
        inward = min(vx * outx + vy * outy, 0.0)
        if np.sqrt(ox * ox + oy * oy) < guard_radius:
            vx -= inward * outx
            vy -= inward * outy
        out[j, 0], out[j, 1] = saturate2(vx, vy, vm)
    return out
