"""Plain, frozen parameter objects for the laws. Missions (pydantic) convert into these once;
the core never sees pydantic. Symbols follow the paper; units are metres, seconds, radians."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarmd.core.geometry import FloatArray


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
    evasion_planner: str  # "line" (Section V-A) or "radial" (eq. 10 inside eq. 18)
    pursuit_radius: float  # distance to the target below which a UAV is pursuing
    arrival_radius: float  # a stationary target is approached with speed tapering inside this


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
    v_max: FloatArray = field(default_factory=lambda: np.zeros(0))  # (P,) speed limits
    yaw_rate_max: float = 1.5
    territory: float = float("inf")  # a chase farther than this from home is abandoned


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
    A_c: FloatArray  # (2, 2) Hurwitz error dynamics, eq. (46)
    eta: float  # robust gain, eq. (47); must exceed the disturbance bound
    boundary_layer: float  # width phi of sat(X~/phi) replacing sign(X~)
    cos_min: float  # guard on det G = cos^2 th~ near 90 degrees
    leash: float  # the reference point is kept within this of the vehicle, eq. (32)


@dataclass(frozen=True, slots=True)
class WorldParams:
    spacing: SpacingParams
    fleet: FleetParams
    predators: PredatorParams
    target: TargetParams
    control: ControlParams
