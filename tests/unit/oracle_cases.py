"""Random parameters, random states and one comparison, shared by tests/unit/test_oracle_*.py.

`random_params` draws every field of the five parameter dataclasses within the range a mission
may give it (swarmd/mission/model.py), so that no two fields share a value and a law reading
the wrong one disagrees with the oracle. `random_fleet` and `random_world` draw states that
reach every branch: fleets of 0..60 UAVs, some inactive, split into clusters or whole,
predators among them, near and far, seen and unseen, escapes starting, running and ending,
trackers primed or not. Each state is built once as the product's NamedTuples; `to_oracle`
copies it into the oracle's dataclasses. `mismatches` lists every field on which two results
differ beyond rounding (exactly, for integers and booleans), so the same function says "equal"
in the equality tests and "caught" in the swap test.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from sklearn.cluster import DBSCAN

from swarmd.core import world as product_world
from swarmd.core.estimates import NONE, PRIOR, Estimates
from swarmd.core.fleet import FleetInfo, FleetMemory, FleetObservation
from swarmd.core.modes import PredatorMode
from swarmd.core.params import (
    ControlParams,
    FleetParams,
    PredatorParams,
    SpacingParams,
    TargetParams,
    WorldParams,
)
from swarmd.core.tracking import Tracker
from tests.oracle import fleet as oracle_fleet
from tests.oracle import tracking as oracle_tracking
from tests.oracle import world as oracle_world

RTOL = 1e-9
ATOL = 1e-9
ANGLES = {"theta_d", "esc_heading"}  # compared on the circle: pi and -pi are one heading


# --- parameters -------------------------------------------------------------------------------


def hurwitz(rng: np.random.Generator) -> np.ndarray:
    """A random 2x2 matrix whose eigenvalues all have negative real part (eq. 46)."""
    m = rng.normal(0.0, 1.0, (2, 2))
    shift = float(np.max(np.linalg.eigvals(m).real)) + rng.uniform(0.1, 2.0)
    a = m - shift * np.eye(2)
    assert np.all(np.linalg.eigvals(a).real < 0)
    return a


def random_spacing(rng: np.random.Generator, **fixed: Any) -> SpacingParams:
    r = rng.uniform(1.5, 8.0)
    social = r + rng.uniform(0.0, 0.6) * r  # >= r
    comm = social * rng.uniform(1.0, 2.5)  # >= social_range
    values: dict[str, Any] = {
        "r": r,
        "eps": rng.uniform(0.02, 0.9) * r,  # (0, r)
        "social_range": social,
        "comm_range": comm,
        "min_samples": 1 if rng.random() < 0.6 else int(rng.integers(2, 6)),
        "reunion_range": math.inf if rng.random() < 0.3 else comm * rng.uniform(0.5, 8.0),
        "cohesion": rng.uniform(0.05, 1.0),  # (0, 1]
    }
    return SpacingParams(**(values | fixed))


def random_fleet_params(rng: np.random.Generator, **fixed: Any) -> FleetParams:
    speed_max = rng.uniform(0.5, 5.0)
    r_p = rng.uniform(1.0, 12.0)
    values: dict[str, Any] = {
        "alpha": rng.uniform(0.0, 3.0),
        "beta": rng.uniform(0.0, 3.0),
        "gamma": rng.uniform(0.0, 5.0),
        "lam": rng.uniform(0.0, 1.0),
        "mu": rng.uniform(0.0, 1.0),
        "v_max": speed_max * rng.uniform(0.2, 1.0),  # <= speed_max
        "speed_max": speed_max,
        "yaw_rate_max": math.radians(rng.uniform(10.0, 300.0)),
        "r_p": r_p,
        "r_down": rng.uniform(0.1, 3.0),
        "sensing_range": r_p * rng.uniform(1.0, 3.0),  # >= r_p
        "evasion_angle": math.radians(rng.uniform(1.0, 90.0)),  # (0, 90] degrees
        "evasion_speed": speed_max * rng.uniform(0.05, 1.0),  # (0, speed_max]
        "line_escape": bool(rng.random() < 0.6),
        "pursuit_radius": rng.uniform(1.0, 40.0),
        "arrival_radius": rng.uniform(0.5, 40.0),
        "printed_side": bool(rng.random() < 0.5),
    }
    # Derived from a draw above, not drawn: the seeded cases that follow keep their stream.
    spread = values["arrival_radius"] * 1e3 % 1.0
    values["gather_area"] = 0.0 if spread < 0.2 else 3.0 * spread
    return FleetParams(**(values | fixed))


def random_predator_params(rng: np.random.Generator, p: int, **fixed: Any) -> PredatorParams:
    values: dict[str, Any] = {
        "R_ps": rng.uniform(2.0, 40.0),
        "r_pp": rng.uniform(0.5, 15.0),
        "r_ft": rng.uniform(1.0, 20.0),
        "guard": rng.uniform(0.0, 4.0),
        "gamma3": rng.uniform(0.05, 3.0),
        "gamma4": rng.uniform(0.05, 3.0),
        "gamma5": rng.uniform(0.05, 3.0),
        "v_max": rng.uniform(0.3, 4.0, p),
        "yaw_rate_max": math.radians(rng.uniform(10.0, 300.0)),
        "territory": math.inf if rng.random() < 0.4 else rng.uniform(3.0, 60.0),
    }
    # Derived from a draw above, not drawn: the seeded cases that follow keep their stream.
    values["prey_to_target"] = values["gamma3"] * 1e3 % 1.0 < 0.5
    return PredatorParams(**(values | fixed))


def random_target_params(rng: np.random.Generator, **fixed: Any) -> TargetParams:
    values: dict[str, Any] = {
        "mobile": bool(rng.random() < 0.5),
        "r_tp": rng.uniform(1.0, 30.0),
        "gain": rng.uniform(0.0, 2.0),
        "v_max": rng.uniform(0.0, 3.0),
        "yaw_rate_max": math.radians(rng.uniform(10.0, 300.0)),
    }
    return TargetParams(**(values | fixed))


def random_control(rng: np.random.Generator, **fixed: Any) -> ControlParams:
    values: dict[str, Any] = {
        "k1": rng.uniform(0.2, 5.0),
        "A_c": hurwitz(rng),
        "eta": rng.uniform(0.01, 1.0),
        "boundary_layer": rng.uniform(0.05, 2.0),
        "cos_min": math.cos(math.radians(rng.uniform(1.0, 89.0))),  # guard_deg in (0, 90)
        "leash": rng.uniform(0.2, 5.0),
    }
    return ControlParams(**(values | fixed))


def random_params(rng: np.random.Generator, p: int, **fixed: dict[str, Any]) -> WorldParams:
    """Every field drawn; `fixed` pins fields per part, e.g. fleet={"line_escape": True}."""
    return WorldParams(
        spacing=random_spacing(rng, **fixed.get("spacing", {})),
        fleet=random_fleet_params(rng, **fixed.get("fleet", {})),
        predators=random_predator_params(rng, p, **fixed.get("predators", {})),
        target=random_target_params(rng, **fixed.get("target", {})),
        control=random_control(rng, **fixed.get("control", {})),
    )


def random_dt(rng: np.random.Generator) -> float:
    return float(rng.uniform(0.02, 0.5))


# --- states -----------------------------------------------------------------------------------


def random_positions(rng: np.random.Generator, n: int, comm: float) -> np.ndarray:
    """n points in 1-4 blobs: sometimes one connected fleet, sometimes clusters out of range."""
    blobs = int(rng.integers(1, 5))
    spread = comm * rng.uniform(0.3, 1.5)
    centres = rng.uniform(-1.0, 1.0, (blobs, 2)) * comm * rng.uniform(0.5, 4.0) * blobs
    which = rng.integers(0, blobs, n)
    return centres[which] + rng.uniform(-spread, spread, (n, 2))


def random_fleet(
    rng: np.random.Generator, params: WorldParams, n: int, p: int
) -> tuple[FleetObservation, FleetMemory]:
    """A fleet observation and memory that reach every branch of the guidance tick."""
    f = params.fleet
    pos = random_positions(rng, n, params.spacing.comm_range)
    pose = np.column_stack((pos, rng.uniform(-np.pi, np.pi, n)))
    active = np.ones(n, dtype=bool) if rng.random() < 0.4 else rng.random(n) < 0.8
    # Predators among the fleet (zones II-IV), at the edge of sensing, and far away.
    pred = np.empty((p, 2))
    for q in range(p):
        kind = rng.random()
        anchor = pos[rng.integers(0, n)] if n else np.zeros(2)
        if kind < 0.6:
            pred[q] = anchor + rng.normal(0.0, f.r_p, 2)
        elif kind < 0.85:
            pred[q] = anchor + rng.normal(0.0, f.sensing_range, 2)
        else:
            pred[q] = anchor + 10.0 * f.sensing_range * rng.uniform(1.0, 2.0, 2)
    seen = rng.random(p) < 0.8
    if n and rng.random() < 0.6:  # within pursuit of some UAVs
        target = pos[rng.integers(0, n)] + rng.normal(0.0, f.pursuit_radius, 2)
    else:
        target = rng.uniform(-200.0, 200.0, 2)
    obs = FleetObservation.exact(pose, active, pred, seen, target, f.sensing_range)
    # The oracle keeps one last sighting for the fleet: every UAV holds it (tiled).
    pred_prev = pred + rng.normal(0.0, 0.3, (p, 2))
    pred_prev_seen = rng.random(p) < 0.8
    target_prev = target + rng.normal(0.0, 0.2, 2)
    est_pos = np.zeros((n, p + 1, 2))
    est_pos[:, :p] = pred_prev
    est_pos[:, p] = target_prev
    est_age = np.full((n, p + 1), NONE, dtype=np.int64)
    est_age[:, :p] = np.where(pred_prev_seen, 0, NONE)
    est_age[:, p] = 0 if rng.random() < 0.7 else PRIOR
    mem = FleetMemory(
        tracker=Tracker(
            pos + rng.normal(0.0, params.control.leash, (n, 2)),
            rng.uniform(-np.pi, np.pi, n),
            rng.random(n) < 0.7,
        ),
        vg=rng.normal(0.0, f.v_max, (n, 2)),
        v_prev=rng.normal(0.0, f.v_max, (n, 2)),
        mode=rng.integers(0, 5, n).astype(np.int64),
        escaping=rng.random(n) < 0.3,
        esc_origin=pos + rng.normal(0.0, 3.0, (n, 2)),
        esc_heading=rng.uniform(-np.pi, np.pi, n),
        esc_step=rng.integers(0, 8, n).astype(np.float64),
        estimates=Estimates(est_pos, est_age),
    )
    if n and rng.random() < 0.5:  # bodies out of the network, some within r of the fleet
        near = pos[rng.integers(0, n, int(rng.integers(1, 4)))]
        bodies = near + rng.normal(0.0, params.spacing.r, near.shape)
        obs = obs._replace(bodies=bodies)
    return obs, mem


def random_world(
    rng: np.random.Generator, params: WorldParams, n: int, p: int
) -> product_world.World:
    """A world whose predators idle, hunt and return, crowd each other and the target's zone,
    catch UAVs; the fleet's memory as `random_fleet` draws it."""
    obs, mem = random_fleet(rng, params, n, p)
    truth = oracle_observation(obs)
    pp = params.predators
    pred_theta = rng.uniform(-np.pi, np.pi, p)
    pred_pose = np.column_stack((truth.pred_pos, pred_theta))
    # Some predators right on a UAV (caught within r_down), some near the target's zone.
    for q in range(p):
        kind = rng.random()
        if kind < 0.25 and n:
            pred_pose[q, :2] = obs.pose[rng.integers(0, n), :2] + rng.normal(
                0.0, params.fleet.r_down * 0.5, 2
            )
        elif kind < 0.45:
            pred_pose[q, :2] = truth.target + rng.normal(0.0, pp.r_ft + pp.guard, 2)
    home = pred_pose[:, :2] + rng.normal(0.0, 30.0, (p, 2))  # some far from home: returning
    target_pose = np.array([*truth.target, rng.uniform(-np.pi, np.pi)])
    adv = product_world.Adversaries(
        pred_pose=pred_pose,
        pred_home=home,
        pred_mode=rng.integers(0, 3, p).astype(np.int64),
        pred_prey=rng.integers(-1, max(n, 1), p).astype(np.int64),
        pred_tracker=Tracker(
            pred_pose[:, :2] + rng.normal(0.0, 2.0, (p, 2)),
            rng.uniform(-np.pi, np.pi, p),
            rng.random(p) < 0.7,
        ),
        target_pose=target_pose,
        target_mode=int(rng.integers(0, 2)),
        target_tracker=Tracker(
            target_pose[None, :2] + rng.normal(0.0, 1.0, (1, 2)),
            rng.uniform(-np.pi, np.pi, 1),
            np.array([rng.random() < 0.5]),
        ),
    )
    k = int(rng.integers(0, 1000))
    dt = 0.1
    return product_world.World(k, k * dt, obs.pose, obs.active, mem, adv)


def returning_modes(p: int) -> np.ndarray:
    return np.full(p, int(PredatorMode.RETURNING), dtype=np.int64)


# --- into the oracle's types ------------------------------------------------------------------


def _copy(a: Any) -> Any:
    return a.copy() if isinstance(a, np.ndarray) else a


def oracle_tracker(t: Tracker) -> oracle_tracking.Tracker:
    return oracle_tracking.Tracker(t.ref.copy(), t.theta_d.copy(), t.primed.copy())


def oracle_memory(mem: FleetMemory) -> oracle_fleet.FleetMemory:
    """The oracle's one last sighting per contact: any UAV's fresh estimate (all of them equal
    the truth of the last tick, with exact sensors)."""
    fields = {k: _copy(v) for k, v in mem._asdict().items() if k != "estimates"}
    fields["tracker"] = oracle_tracker(mem.tracker)
    est = mem.estimates
    p = est.age.shape[1] - 1
    fresh = est.age == 0
    last = np.zeros((p + 1, 2))
    for q in range(p + 1):
        rows = np.flatnonzero(fresh[:, q])
        if rows.size:
            last[q] = est.pos[rows[0], q]
    held = fresh.any(axis=0)
    fields["pred_prev"] = last[:p].copy()
    fields["pred_prev_seen"] = held[:p].copy()
    fields["target_prev"] = last[p].copy()
    fields["target_prev_valid"] = bool(held[p])
    return oracle_fleet.FleetMemory(**fields)


FAR = 1e7  # where the oracle puts a predator no UAV measured: beyond every sensing range


def oracle_observation(obs: FleetObservation) -> oracle_fleet.FleetObservation:
    """The truth the exact sensors measured: a contact's position from any UAV that measured
    it; a predator no one measured is far away and unseen."""
    p = obs.meas_seen.shape[1] - 1
    pos = np.full((p + 1, 2), FAR)
    seen = obs.meas_seen.any(axis=0)
    for q in np.flatnonzero(seen):
        pos[q] = obs.meas_pos[np.flatnonzero(obs.meas_seen[:, q])[0], q]
    if not seen[p]:
        pos[p] = 0.0
    return oracle_fleet.FleetObservation(
        obs.pose.copy(), obs.active.copy(), pos[:p].copy(), seen[:p].copy(), pos[p].copy(),
        obs.bodies.copy(),
    )  # fmt: skip


def in_product_terms(
    ref: Any, got: Any, before: FleetMemory, after: FleetMemory, active: np.ndarray
) -> Any:
    """The oracle's result `ref` in the product's terms, for `mismatches(got, ...)`: its one
    last sighting per contact becomes every `active` UAV's estimate that is fresh in `after`,
    its velocities (eqs. 22-23) those of every active UAV that differenced two fresh estimates
    (`before`, the memory the tick started from, and `after`). The others are the product's own
    relays (or untouched) and are not compared."""
    if isinstance(ref, oracle_fleet.FleetMemory):
        est = got.estimates
        pos = est.pos.copy()
        p = pos.shape[1] - 1
        for q in range(p + 1):
            pos[(est.age[:, q] == 0) & active, q] = ref.target_prev if q == p else ref.pred_prev[q]
        fields = {
            f.name: getattr(ref, f.name)
            for f in dataclasses.fields(ref)
            if f.name not in ("pred_prev", "pred_prev_seen", "target_prev", "target_prev_valid")
        }
        fields["tracker"] = Tracker(ref.tracker.ref, ref.tracker.theta_d, ref.tracker.primed)
        return FleetMemory(**fields, estimates=Estimates(pos, est.age.copy()))
    if isinstance(ref, oracle_fleet.FleetInfo):
        both = (before.estimates.age == 0) & (after.estimates.age == 0) & active[:, None]
        p = both.shape[1] - 1
        fields = {f.name: getattr(ref, f.name) for f in dataclasses.fields(ref)}
        fields["pred_vel"] = np.where(both[:, :p, None], ref.pred_vel[None, :, :], got.pred_vel)
        fields["target_vel"] = np.where(both[:, p, None], ref.target_vel[None, :], got.target_vel)
        return FleetInfo(**fields)
    if dataclasses.is_dataclass(ref) and not isinstance(ref, type):
        parts = {
            f.name: in_product_terms(
                getattr(ref, f.name), getattr(got, f.name), before, after, active
            )
            for f in dataclasses.fields(ref)
        }
        return type(ref)(**parts)
    if isinstance(ref, tuple) and isinstance(got, tuple):
        items = [
            in_product_terms(r, g, before, after, active) for r, g in zip(ref, got, strict=True)
        ]
        return type(got)(*items) if hasattr(got, "_fields") else tuple(items)
    return ref


def compare(got: Any, ref: Any, before: FleetMemory, active: np.ndarray) -> list[str]:
    """`mismatches(got, ref in the product's terms)` for a guidance tick (u1, u2, memory,
    info), a world step (world, step info) or an advance (world, caught); `before` is the
    fleet memory the tick started from, `active` the UAVs that flew it."""
    after = got[0].fleet_memory if isinstance(got[0], product_world.World) else got[2]
    return mismatches(got, in_product_terms(ref, got, before, after, active))


def oracle_world_of(w: product_world.World) -> oracle_world.World:
    adv = {k: _copy(v) for k, v in w.adversaries._asdict().items()}
    adv["pred_tracker"] = oracle_tracker(w.adversaries.pred_tracker)
    adv["target_tracker"] = oracle_tracker(w.adversaries.target_tracker)
    return oracle_world.World(
        w.k,
        w.t,
        w.fleet_pose.copy(),
        w.fleet_active.copy(),
        oracle_memory(w.fleet_memory),
        oracle_world.Adversaries(**adv),
    )


def border_tie(pos: np.ndarray, eps: float, min_samples: int) -> bool:
    """A border point within reach of two DBSCAN clusters: either is correct (a tie)."""
    if min_samples <= 1 or pos.shape[0] == 0:
        return False
    fit = DBSCAN(eps=eps, min_samples=min_samples).fit(pos)
    core = np.zeros(pos.shape[0], dtype=bool)
    core[fit.core_sample_indices_] = True
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    return any(
        len({int(fit.labels_[q]) for q in np.flatnonzero((d[k] <= eps) & core)}) > 1
        for k in np.flatnonzero(~core)
    )


# --- comparison -------------------------------------------------------------------------------


def _fields(x: Any) -> dict[str, Any]:
    if hasattr(x, "_asdict"):
        return dict(x._asdict())
    if dataclasses.is_dataclass(x):
        return {f.name: getattr(x, f.name) for f in dataclasses.fields(x)}
    raise TypeError(type(x))


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.allclose(a, b, rtol=RTOL, atol=ATOL))


def _angles_close(a: np.ndarray, b: np.ndarray) -> bool:
    gap = np.pi - np.mod(np.pi - (np.asarray(a) - np.asarray(b)), 2.0 * np.pi)
    return bool(np.all(np.abs(gap) <= ATOL + RTOL * np.abs(a)))


def _arrays(name: str, a: Any, b: Any) -> list[str]:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return [f"{name}: shape {a.shape} != {b.shape}"]
    if a.dtype.kind in "biu" or b.dtype.kind in "biu":
        if a.dtype.kind == "f" or b.dtype.kind == "f":
            ok = _close(a.astype(float), b.astype(float))
        else:
            ok = bool(np.array_equal(a, b))
    elif name.rsplit(".", 1)[-1] in ANGLES:
        ok = _angles_close(a, b)
    elif name.endswith("pose"):
        ok = _close(a[..., :2], b[..., :2]) and _angles_close(a[..., 2], b[..., 2])
    else:
        ok = _close(a, b)
    return [] if ok else [f"{name}: {a.tolist()} != {b.tolist()}"]


def _edges(x: Any) -> list[tuple[int, int, float]]:
    return sorted(zip(x.edge_i.tolist(), x.edge_j.tolist(), x.edge_dist.tolist(), strict=True))


def mismatches(a: Any, b: Any, name: str = "") -> list[str]:
    """Every field on which the results `a` and `b` differ (tuples, NamedTuples, dataclasses,
    arrays, numbers; the links of a tick as a set, in no particular order)."""
    if isinstance(a, (tuple, list)) and not hasattr(a, "_fields"):
        if len(a) != len(b):
            return [f"{name}: {len(a)} items != {len(b)}"]
        return [
            m
            for k, (x, y) in enumerate(zip(a, b, strict=True))
            for m in mismatches(x, y, f"{name}[{k}]")
        ]
    if hasattr(a, "_asdict") or dataclasses.is_dataclass(a):
        fa, fb = _fields(a), _fields(b)
        out: list[str] = []
        if "edge_i" in fa:
            ea, eb = _edges(a), _edges(b)
            if [e[:2] for e in ea] != [e[:2] for e in eb]:
                out.append(f"{name}.edges: {[e[:2] for e in ea]} != {[e[:2] for e in eb]}")
            elif not _close(np.array([e[2] for e in ea]), np.array([e[2] for e in eb])):
                out.append(f"{name}.edge_dist")
            fa = {k: v for k, v in fa.items() if not k.startswith("edge_")}
        for key, value in fa.items():
            out += mismatches(value, fb[key], f"{name}.{key}")
        return out
    return _arrays(name, a, b)
