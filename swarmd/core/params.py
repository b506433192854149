"""Plain, frozen parameter objects for the laws, and the record the compiled laws read them from.

Missions (pydantic) convert into these once; the core never sees pydantic. Symbols follow the
paper; units are metres, seconds, radians.

The compiled laws read parameters by name from one numpy record (`world_record`), whose layout
is derived from these dataclasses' fields and their annotations: a field added here is a field
of the record, `prm.fleet.<name>` in the law that uses it, with nothing in between to keep in
order. A field's type decides its slot: float -> f8, int -> i8, bool -> ?, an array with
`metadata={"shape": ...}` -> a fixed-shape f8 block. Per-agent arrays (`metadata={"per_agent":
True}`), whose length varies by mission, stay out of the record (a new length would mean a new
compilation) and are passed to the laws as arrays.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from swarmd.core.geometry import FloatArray
from swarmd.core.jit import COMPILED


@dataclass(frozen=True, slots=True)
class SpacingParams:
    """Coherent motion and the network (eqs. 3, 15-17, Section IV)."""

    r: float  # safe distance, eq. (15)
    eps: float  # tolerance, eq. (15)
    social_range: float  # neighbourhood N_i of the potential delta, eq. (16)
    comm_range: float  # communication range R: diffusion neighbours and DBSCAN eps
    min_samples: int = 1  # DBSCAN minPts; 1 makes clusters the connected components
    reunion_range: float = float("inf")  # how far an edge UAV sees another cluster, eq. (14)
    cohesion: float = 1.0  # weight of the attractive (d > r) half of eq. (16); 1 is the paper


@dataclass(frozen=True, slots=True)
class FleetParams:
    """Fleet guidance: Algorithm 1, eqs. (8)-(10), (17)-(21)."""

    alpha: float  # weight of v^a, eq. (18)
    beta: float  # weight of v^b, eq. (18)
    gamma: float  # weight of delta, eq. (18)
    lam: float  # lambda, eq. (18)
    mu: float  # diffusion step mu^v, eq. (17)
    v_max: float  # saturation of the combined velocity, eq. (18)
    speed_max: float  # vehicle limit on u1
    yaw_rate_max: float  # vehicle limit on |u2|
    r_p: float  # predator safe-zone radius (zones of Fig. 6)
    r_down: float  # inactivation distance
    sensing_range: float  # how far a UAV perceives a predator
    evasion_angle: float  # theta_c of eq. (21)
    evasion_speed: float  # speed along the escape line, scales lambda-hat of eq. (19)
    line_escape: bool  # the straight line of Section V-A inside r_p (else eq. 10 inside eq. 18)
    pursuit_radius: float  # distance to the target below which a UAV is pursuing
    arrival_radius: float  # the pull to the target tapers to zero over this, outside the disc
    printed_side: bool = False  # eq. (21)'s side from Section V-A's printed case (evasion.py)
    gather_area: float = 1.0  # area per UAV of the gathered lattice, in r^2 (swarmd.core.arrival)


@dataclass(frozen=True, slots=True)
class PredatorParams:
    """Algorithm 3, eqs. (24)-(29). Speeds are per predator."""

    R_ps: float  # sensing range: idle until a prey is this close
    r_pp: float  # distance predators keep from each other, eq. (25)
    r_ft: float  # no-go radius around the target, eq. (26)
    guard: float  # margin outside r_ft where the zone already repels and blocks inward motion
    gamma3: float
    gamma4: float
    gamma5: float
    v_max: FloatArray = field(  # (P,) speed limits
        default_factory=lambda: np.zeros(0), metadata={"per_agent": True}
    )
    yaw_rate_max: float = 1.5
    territory: float = float("inf")  # a chase farther than this from home is abandoned
    prey_to_target: bool = False  # eq. (27) ranks free prey by their distance to the target


@dataclass(frozen=True, slots=True)
class TargetParams:
    """Algorithm 4, eqs. (30)-(31)."""

    mobile: bool
    r_tp: float  # sensing range of the target: it flees a UAV closer than this
    gain: float  # scale of the flight velocity of eq. (30)
    v_max: float
    yaw_rate_max: float


@dataclass(frozen=True, slots=True)
class ControlParams:
    """Robust feedback-linearising tracking controller, Theorem 1, eqs. (33)-(37)."""

    k1: float  # heading gain, eq. (35)
    A_c: FloatArray = field(metadata={"shape": (2, 2)})  # Hurwitz error dynamics, eq. (46)
    eta: float  # robust gain, eq. (47); must exceed the disturbance bound
    boundary_layer: float  # width phi of sat(X~/phi) replacing sign(X~)
    cos_min: float  # guard on det G = cos^2 th~ near 90 degrees
    leash: float  # the reference point is kept within this of the vehicle, eq. (32)


@dataclass(frozen=True, slots=True)
class EstimationParams:
    """Each UAV's estimate of the predators and the target, Section V-B, eqs. (2)-(5)."""

    mu: float = 1.0  # LMS step size mu_k of eq. (4); 1 takes each new measurement as it is
    range_sd: float = 0.0  # standard deviation of a measured range, m
    bearing_sd: float = 0.0  # standard deviation of a measured bearing, rad
    memory: float = 0.0  # how long an estimate not refreshed still counts as a threat, s


@dataclass(frozen=True, slots=True)
class WorldParams:
    spacing: SpacingParams
    fleet: FleetParams
    predators: PredatorParams
    target: TargetParams
    control: ControlParams
    estimation: EstimationParams = field(default_factory=EstimationParams)


_SCALARS = {float: np.float64, int: np.int64, bool: np.bool_}


@cache
def record_dtype(cls: type) -> np.dtype[Any]:
    """The record layout of a parameter dataclass (nested for WorldParams), from its fields."""
    hints = typing.get_type_hints(cls)
    slots: list[Any] = []
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        if f.metadata.get("per_agent"):
            continue
        if "shape" in f.metadata:
            slots.append((f.name, np.float64, f.metadata["shape"]))
        elif dataclasses.is_dataclass(kind):
            slots.append((f.name, record_dtype(typing.cast(type, kind))))
        elif kind in _SCALARS:
            slots.append((f.name, _SCALARS[kind]))
        else:
            raise TypeError(f"{cls.__name__}.{f.name}: no record slot for a {kind!r} field")
    return np.dtype(slots)


def _fill(target: Any, params: Any) -> None:
    for f in dataclasses.fields(params):
        if f.metadata.get("per_agent"):
            continue
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            _fill(target[f.name], value)
        else:
            target[f.name] = value


def as_record(params: Any) -> Any:
    """`params` (any parameter dataclass) as a one-element record array, the way the compiled
    laws take it (`rec[0].field`); a numpy recarray when the laws run uncompiled, so that
    `rec[0].field` reads the same in plain Python."""
    rec = np.zeros(1, dtype=record_dtype(typing.cast(type, type(params))))
    _fill(rec[0], params)
    return rec if COMPILED else rec.view(np.recarray)


def one(params: Any) -> Any:
    """`params` as one record (`rec.field`), for calling a single law directly."""
    return np.asarray(as_record(params)).view(np.recarray)[0]


_RECORDS: dict[int, tuple[Any, Any]] = {}


def record_of(params: Any) -> Any:
    """`as_record(params)`, built once per parameter object (frozen, so the same object means
    the same values; the cache keeps it alive with its record)."""
    hit = _RECORDS.get(id(params))
    if hit is None or hit[0] is not params:
        if len(_RECORDS) > 64:
            _RECORDS.clear()
        hit = _RECORDS[id(params)] = (params, as_record(params))
    return hit[1]
