"""The mission file format: frozen pydantic models, one per JSON object.

Units are SI; angles in the file are degrees (fields end in ``_deg``) and become radians only in
``convert.py``. Optional fields left ``null`` take defaults that depend on other fields; the rules
live in the ``resolved_*`` properties so the validators and the conversion share them. Cross-field
rules raise one error per broken rule, each located at the field it names.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, Literal, Self, get_args

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StringConstraints,
    ValidationError,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from swarmd.mission.profiles import Profile, profile_updates

RULE_ERROR = "swarmd_rule"
"""pydantic error type of the cross-field rules; its message is the whole text after the path."""

Vec2 = tuple[float, float]
Pose = tuple[float, float, float]
Matrix2 = tuple[tuple[float, float], tuple[float, float]]
PositiveOrNull = Annotated[float, Field(gt=0)] | None
Unit = Annotated[float, Field(ge=0, le=1)]


def show(value: object) -> str:
    """Render a value the way it reads in the JSON file: 'hex', 5.0, null, true, [1, 2]."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str | int | float):
        text = repr(value)
    else:
        try:
            text = json.dumps(value)
        except (TypeError, ValueError):
            text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _rule(loc: tuple[str | int, ...], text: str, value: object) -> InitErrorDetails:
    """One broken cross-field rule at ``loc`` (relative to the model that checks it)."""
    return InitErrorDetails(
        type=PydanticCustomError(RULE_ERROR, "{text}", {"text": text}), loc=loc, input=value
    )


def _raise_if_any(title: str, errors: list[InitErrorDetails]) -> None:
    """Raise all broken rules at once; pydantic prefixes each location with the model's own."""
    if errors:
        raise ValidationError.from_exception_data(title, errors)


class _Model(BaseModel):
    """Base of every mission object: unknown keys are errors, instances are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Origin(_Model):
    """Geodetic origin of the local frame (x east, y north), for MAVLink."""

    lat: float = Field(
        default=47.397742, ge=-90, le=90, description="Latitude of the origin, degrees (WGS84)."
    )
    lon: float = Field(
        default=8.545594, ge=-180, le=180, description="Longitude of the origin, degrees (WGS84)."
    )
    alt: float = Field(default=488.0, description="Altitude of the origin, m above mean sea level.")


_HEADING = "Initial heading θ, degrees counter-clockwise from east (x), eq. (1)."
_JITTER = (
    "Maximum uniform offset added to each coordinate of each UAV, m, drawn from numpy "
    "default_rng(seed); >= 0."
)


class GridLayout(_Model):
    """fleet.count UAVs on a near-square grid: ceil(sqrt(count)) columns, row-major."""

    kind: Literal["grid"] = Field(description="Layout kind: 'grid'.")
    center: Vec2 = Field(description="[x, y] centroid of the grid, m (x east, y north).")
    spacing: float = Field(gt=0, description="Distance between row and column neighbours, m.")
    heading_deg: float = Field(default=45.0, description=_HEADING)
    jitter: float = Field(default=0.0, ge=0, description=_JITTER)


class Cluster(_Model):
    """One group of a clusters layout, itself a near-square grid."""

    count: int = Field(ge=1, description="Number of UAVs in this cluster.")
    center: Vec2 = Field(description="[x, y] centroid of the cluster, m.")
    spacing: float = Field(gt=0, description="Distance between row and column neighbours, m.")


class ClustersLayout(_Model):
    """Several grids (the split network of Fig. 13); their counts sum to fleet.count."""

    kind: Literal["clusters"] = Field(description="Layout kind: 'clusters'.")
    clusters: tuple[Cluster, ...] = Field(
        min_length=1, description="The clusters; their counts must sum to fleet.count."
    )
    heading_deg: float = Field(default=45.0, description=_HEADING)
    jitter: float = Field(default=0.0, ge=0, description=_JITTER)


class PosesLayout(_Model):
    """Explicit initial poses, one per UAV."""

    kind: Literal["poses"] = Field(description="Layout kind: 'poses'.")
    poses: tuple[Pose, ...] = Field(
        min_length=1,
        description=(
            "[x, y, heading_deg] per UAV: position in m, heading θ in degrees counter-clockwise "
            "from east; exactly fleet.count entries."
        ),
    )


Layout = Annotated[GridLayout | ClustersLayout | PosesLayout, Field(discriminator="kind")]

LAYOUT_KINDS: tuple[str, ...] = tuple(
    get_args(cls.model_fields["kind"].annotation)[0]
    for cls in (GridLayout, ClustersLayout, PosesLayout)
)
"""Tags of the fleet layout union (pydantic puts the tag into error locations)."""


class Fleet(_Model):
    """The prey fleet: N unicycle UAVs, eq. (1)."""

    count: int = Field(ge=1, description="Number of UAVs N.")
    altitude: float = Field(
        default=20.0, gt=0, description="Flight altitude above the origin, m (the model is planar)."
    )
    layout: Layout = Field(
        description="Initial poses of the fleet, chosen by 'kind': 'grid', 'clusters' or 'poses'."
    )
    v_max: float = Field(
        default=2.0,
        gt=0,
        description="Saturation v_max of the combined velocity, m/s, eq. (18); <= speed_max.",
    )
    speed_max: float = Field(
        default=2.5, gt=0, description="Vehicle limit on the forward speed u1 of eq. (1), m/s."
    )
    yaw_rate_max_deg_s: float = Field(
        default=90.0, gt=0, description="Vehicle limit on the turn rate |u2| of eq. (1), deg/s."
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        """v_max within the vehicle limit; the layout places exactly count UAVs."""
        errors: list[InitErrorDetails] = []
        if self.v_max > self.speed_max:
            text = f"must be <= fleet.speed_max ({self.speed_max!r}), got {show(self.v_max)}"
            errors.append(_rule(("v_max",), text, self.v_max))
        layout = self.layout
        if isinstance(layout, ClustersLayout):
            total = sum(c.count for c in layout.clusters)
            if total != self.count:
                text = f"cluster counts must sum to fleet.count ({self.count}), got {total}"
                errors.append(_rule(("layout", "clusters"), text, total))
        elif isinstance(layout, PosesLayout) and len(layout.poses) != self.count:
            text = f"must have fleet.count ({self.count}) poses, got {len(layout.poses)}"
            errors.append(_rule(("layout", "poses"), text, len(layout.poses)))
        _raise_if_any("Fleet", errors)
        return self


class Spacing(_Model):
    """Coherent motion and the network: eqs. (15)-(17) and the clustering of Section IV."""

    r: float = Field(
        default=4.0, gt=0, description="Safe distance r between neighbours, m, eq. (15)."
    )
    eps: float = Field(
        default=0.5,
        gt=0,
        description="Tolerance ε of the goal r - ε <= |x_k - x_l| <= r + ε, m, eq. (15); < r.",
    )
    social_range: PositiveOrNull = Field(
        default=None,
        description=(
            "Radius of the neighbourhood N_i of the potential δ, m, eq. (16); >= r; null = r + ε "
            "(a wider one ties each UAV to its lattice diagonals and compresses the lattice)."
        ),
    )
    comm_range: PositiveOrNull = Field(
        default=None,
        description=(
            "Communication range, m: diffusion neighbours (eq. 17) and the DBSCAN eps "
            "(Section IV); >= social_range; null = 2 r."
        ),
    )
    min_samples: int = Field(
        default=1,
        ge=1,
        description="DBSCAN minPts (Section IV); 1 makes clusters the connected components.",
    )
    reunion_range: PositiveOrNull = Field(
        default=None,
        description=(
            "How far an edge UAV sees another cluster, m, eqs. (13)-(14); null = unlimited."
        ),
    )
    cohesion: float = Field(
        default=0.5,
        gt=0,
        le=1,
        description=(
            "Weight of the attractive half (d > r) of the springs of eq. (16), in (0, 1]; 1 is the "
            "paper. Below 1, irregular packings (after a merge) settle within r - ε."
        ),
    )

    @property
    def resolved_social_range(self) -> float:
        """social_range, or r + ε: eq. (16) sees the lattice neighbours, not the diagonals."""
        return self.social_range if self.social_range is not None else self.r + self.eps

    @property
    def resolved_comm_range(self) -> float:
        """comm_range, or 2 r."""
        return self.comm_range if self.comm_range is not None else 2.0 * self.r

    @property
    def resolved_reunion_range(self) -> float:
        """reunion_range, or infinity (an edge UAV sees every other cluster)."""
        return self.reunion_range if self.reunion_range is not None else math.inf

    @model_validator(mode="after")
    def _check(self) -> Self:
        """ε < r, r <= social range <= communication range."""
        errors: list[InitErrorDetails] = []
        if self.eps >= self.r:
            text = f"must be < spacing.r ({self.r!r}), got {show(self.eps)}"
            errors.append(_rule(("eps",), text, self.eps))
        social = self.resolved_social_range
        if social < self.r:
            text = f"must be >= spacing.r ({self.r!r}), got {show(social)}"
            errors.append(_rule(("social_range",), text, social))
        comm = self.resolved_comm_range
        if comm < social and (self.social_range is not None or self.eps < self.r):
            got = show(comm) if self.comm_range is not None else f"{comm!r} (null: 2 * spacing.r)"
            text = f"must be >= spacing.social_range ({social!r}), got {got}"
            errors.append(_rule(("comm_range",), text, self.comm_range))
        _raise_if_any("Spacing", errors)
        return self


class Guidance(_Model):
    """Fleet guidance: Algorithm 1 and eqs. (8)-(10), (17)-(21)."""

    alpha: float = Field(
        default=1.5, ge=0, description="Weight α of the target/evasion velocity v^a, eq. (18)."
    )
    beta: float = Field(
        default=1.0, ge=0, description="Weight β of the reunion velocity v^b, eq. (18)."
    )
    gamma: float = Field(
        default=3.0, ge=0, description="Weight γ of the spacing potential δ, eq. (18)."
    )
    lam: Unit = Field(
        default=0.25,
        description="λ of eq. (18), in [0, 1]: weight of the individual velocity against v^g.",
    )
    mu: Unit = Field(default=0.5, description="Diffusion step μ^v of eq. (17), in [0, 1].")
    r_p: float = Field(
        default=6.0,
        gt=0,
        description="Predator safe-zone radius r_p, m: the zones of Fig. 6, eqs. (8)-(10).",
    )
    sensing_range: PositiveOrNull = Field(
        default=None,
        description=(
            "How far a UAV's sensor measures a predator, m; >= r_p; null = 2 r_p (the outer edge "
            "of Fig. 6's zone II) plus the distance a predator and a UAV close in two ticks at "
            "full speed, so that a predator entering zone II has been measured twice and its "
            "velocity is known (eq. 22 differences two estimates)."
        ),
    )
    evasion_angle_deg: float = Field(
        default=45.0, gt=0, le=90, description="Escape angle θ_c of eq. (21), degrees, in (0, 90]."
    )
    evasion_speed: PositiveOrNull = Field(
        default=None,
        description=(
            "Speed along the escape line of eq. (19), m/s; <= fleet.speed_max; null = fleet.v_max."
        ),
    )
    evasion_planner: Literal["line", "radial"] = Field(
        default="line",
        description=(
            "'line': track the straight escape line of Section V-A, eqs. (19)-(21); "
            "'radial': flee radially, eq. (10), inside eq. (18)."
        ),
    )
    evasion_side: Literal["away", "printed"] = Field(
        default="away",
        description=(
            "Side of the escape line, eq. (21): 'away': Table 2 reconstructed, th_p + th_c when "
            "the UAV is left of the predator's course, so it never crosses it; 'printed': the "
            "one case Section V-A prints, th_p + th_c when th_p >= th_np - 180 deg, taken "
            "literally (the opposite side unless the two angles straddle +/-180 deg)."
        ),
    )
    pursuit_radius: PositiveOrNull = Field(
        default=None,
        description="Distance to the target below which a UAV is pursuing, m; null = target.r_ft.",
    )
    arrival_radius: float = Field(
        default=20.0,
        gt=0,
        description=(
            "Distance over which the pull to the target (eq. 8) tapers linearly to zero, m: "
            "a cluster slows as its farthest UAV nears the disc its gathered lattice needs "
            "(see gather_area)."
        ),
    )
    gather_area: float = Field(
        default=1.0,
        ge=0,
        description=(
            "Area each UAV takes in the gathered lattice, in units of r^2 (1: the square "
            "lattice; sqrt(3)/2: hexagonal). A cluster of N_c UAVs has arrived once its "
            "farthest UAV is inside the disc of radius r sqrt(gather_area N_c / pi) around the "
            "target; inside that disc (or pursuit_radius) a UAV is pursuing (Fig. 2)."
        ),
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        """A UAV must sense a predator before it is inside r_p."""
        errors: list[InitErrorDetails] = []
        sensing = self.sensing_range
        if sensing is not None and sensing < self.r_p:
            text = f"must be >= guidance.r_p ({self.r_p!r}), got {show(sensing)}"
            errors.append(_rule(("sensing_range",), text, sensing))
        _raise_if_any("Guidance", errors)
        return self


class Estimation(_Model):
    """Each UAV's estimate of the predators and the target, Section V-B: a range-and-bearing
    measurement, the LMS adapt step of eq. (4), the combine over its neighbours (eq. 3).

    The noise is zero by default: the paper gives none (its positions come "using a GPS") and
    its figures show none, and with zero noise every UAV's estimate of what it senses is the
    truth, so the scenarios fly as with perfect knowledge."""

    mu: float = Field(
        default=1.0,
        gt=0,
        le=1,
        description=(
            "LMS step size μ_k of eq. (4), in (0, 1]: 1 takes each measurement as it is; smaller "
            "values average noise over ticks and lag a moving contact."
        ),
    )
    range_sd: float = Field(
        default=0.0, ge=0, description="Standard deviation of a measured range, m; >= 0."
    )
    bearing_sd_deg: float = Field(
        default=0.0,
        ge=0,
        le=90,
        description="Standard deviation of a measured bearing, degrees, in [0, 90].",
    )
    memory: float = Field(
        default=0.0,
        ge=0,
        description=(
            "How long a predator estimate no UAV has refreshed still counts as a threat, s; 0 = "
            "only what was measured this tick (by the UAV or a neighbour)."
        ),
    )


def _eigen_text(value: complex) -> str:
    """An eigenvalue as 0.5, -1.0 or -0.5+1.2j."""
    if abs(value.imag) < 1e-12:
        return repr(round(value.real, 9))
    return f"{value.real:g}{value.imag:+g}j"


class Control(_Model):
    """Robust feedback-linearising tracking controller, Theorem 1 and eqs. (33)-(47)."""

    k1: float = Field(
        default=2.0, gt=0, description="Heading gain k1 of u2 = -k1 (θ - θ_d) + θ_d', eq. (35)."
    )
    A_c: Matrix2 = Field(
        default=((-0.8, 0.0), (0.0, -0.8)),
        description="2x2 matrix A_c of the tracking error dynamics, eq. (46), as rows; Hurwitz.",
    )
    eta: float = Field(
        default=0.15,
        gt=0,
        description="Robust gain η of eq. (47), m/s; must exceed disturbance.bound (Theorem 1).",
    )
    boundary_layer: float = Field(
        default=0.3,
        gt=0,
        description="Width φ of sat(X~/φ), which replaces sign(X~) in eq. (47) against chatter, m.",
    )
    guard_deg: float = Field(
        default=8.0,
        gt=0,
        lt=90,
        description=(
            "Guard on G of eq. (37), degrees in (0, 90): det G = cos²θ~ is kept >= "
            "cos²(guard_deg); past the guard u1 tapers with cos θ~. Small values fly the "
            "projection law (turn, then go), which holds spacing far better at low speed."
        ),
    )
    leash: PositiveOrNull = Field(
        default=2.0,
        description=(
            "The reference point of eq. (32) is kept within this distance of the UAV, m; "
            "null = never pulled back (eq. 32 as printed)."
        ),
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        """A_c must be Hurwitz for the error dynamics of eq. (46) to converge."""
        eig = np.linalg.eigvals(np.asarray(self.A_c, dtype=np.float64))
        errors: list[InitErrorDetails] = []
        if not bool(np.all(eig.real < 0)):
            values = ", ".join(_eigen_text(complex(e)) for e in eig)
            text = (
                f"must be Hurwitz (eigenvalues with negative real part), got eigenvalues [{values}]"
            )
            errors.append(_rule(("A_c",), text, self.A_c))
        _raise_if_any("Control", errors)
        return self


class Target(_Model):
    """The target: stationary, or fleeing the nearest UAV (Algorithm 4, eq. 30)."""

    position: Vec2 = Field(default=(60.0, 60.0), description="[x, y] initial position, m.")
    heading_deg: float = Field(default=0.0, description=_HEADING)
    mobile: bool = Field(
        default=False,
        description="true: the target flees (Algorithm 4); false: it stays and the fleet gathers.",
    )
    v_max: float = Field(default=1.0, ge=0, description="Speed limit of the target, m/s.")
    gain: float = Field(default=0.5, ge=0, description="Scale of the flight velocity of eq. (30).")
    r_ft: float = Field(
        default=12.0,
        gt=0,
        description="No-go radius r_ft around the target, m: an obstacle to predators, eq. (26).",
    )
    r_tp: PositiveOrNull = Field(
        default=None,
        description="The target flees a UAV closer than this, m (Algorithm 4); null = r_ft.",
    )
    yaw_rate_max_deg_s: float = Field(
        default=90.0, gt=0, description="Turn-rate limit of the target, deg/s."
    )

    @property
    def resolved_r_tp(self) -> float:
        """r_tp, or r_ft as in Algorithm 4."""
        return self.r_tp if self.r_tp is not None else self.r_ft


class PredatorAgent(_Model):
    """One predator, a unicycle driven by Algorithm 3."""

    position: Vec2 = Field(description="[x, y] initial position, m.")
    heading_deg: float = Field(default=0.0, description=_HEADING)
    v_max: float = Field(
        default=2.2, gt=0, description="Speed limit of this predator, m/s (saturates eq. 29)."
    )


class Predators(_Model):
    """The threats and the shared parameters of Algorithm 3, eqs. (24)-(29)."""

    agents: tuple[PredatorAgent, ...] = Field(
        default=(), description="The predators; empty for a mission without threats."
    )
    R_ps: float = Field(
        default=15.0,
        gt=0,
        description="Sensing range R_ps, m: a predator idles until a prey is this close.",
    )
    r_pp: float = Field(
        default=6.0, gt=0, description="Distance r_pp predators keep from each other, m, eq. (25)."
    )
    r_down: float = Field(
        default=1.0,
        gt=0,
        description="Inactivation distance, m: a UAV this close to a predator is down (Fig. 2).",
    )
    guard: float = Field(
        default=1.5,
        ge=0,
        description="Margin outside r_ft where the no-go zone of eq. (26) already repels, m.",
    )
    gamma3: float = Field(
        default=1.0,
        gt=0,
        description=(
            "Weight γ3 of the attack direction v_h^p (eq. 28) in eq. (29); the weights are "
            "dimensionless and scaled by each predator's v_max."
        ),
    )
    gamma4: float = Field(
        default=1.0, gt=0, description="Weight γ4 of the separation δ^p (eq. 25) in eq. (29)."
    )
    gamma5: float = Field(
        default=2.0, gt=0, description="Weight γ5 of the no-go push δ^T (eq. 26) in eq. (29)."
    )
    yaw_rate_max_deg_s: float = Field(
        default=120.0, gt=0, description="Turn-rate limit of the predators, deg/s."
    )
    territory: PositiveOrNull = Field(
        default=None,
        description=(
            "Chase abandonment (Remark 4): a predator farther than this from its start gives up "
            "and flies back, m; null = never (the paper)."
        ),
    )
    prey_choice: Literal["nearest", "closest_to_target"] = Field(
        default="nearest",
        description=(
            "Which free prey within R_ps a predator attacks (eq. 27): the nearest to it (the "
            "paper), or the one closest to the target (Section VIII's prey priority); a "
            "predator keeps its prey either way."
        ),
    )


class Disturbance(_Model):
    """The bounded disturbance Δ of eq. (38) added to each vehicle's velocity."""

    bound: float = Field(
        default=0.05, ge=0, description="Bound of |Δ| in eq. (38), m/s; must be < control.eta."
    )


_MISSION_TIME = (
    "mission seconds, counted from the moment the first vehicle of the fleet enters OFFBOARD "
    "(the live mission's start)"
)


class LinkSilence(_Model):
    """A link fault: one vehicle's MAVLink link carries nothing, either way, for a while.

    Applied by sim-autopilot to the vehicle's UDP socket (its physics go on, so PX4's
    offboard-loss failsafe takes over once its setpoints stop arriving); the offline simulator
    has no links and ignores it."""

    kind: Literal["link_silence"] = Field(description="Fault kind: 'link_silence'.")
    vehicle: int = Field(ge=0, description="Fleet index of the vehicle, >= 0; < fleet.count.")
    start_s: float = Field(ge=0, description=f"When the link falls silent, {_MISSION_TIME}; >= 0.")
    end_s: float | None = Field(
        description=(
            f"When traffic resumes both ways, {_MISSION_TIME}; > start_s; null = the link never "
            "comes back."
        ),
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        """The link comes back after it falls silent, if it does."""
        errors: list[InitErrorDetails] = []
        if self.end_s is not None and self.end_s <= self.start_s:
            text = f"must be > start_s ({self.start_s!r}), got {show(self.end_s)}"
            errors.append(_rule(("end_s",), text, self.end_s))
        _raise_if_any("LinkSilence", errors)
        return self


_VEHICLE_OR_ALL = (
    "Fleet index of the vehicle whose link is impaired, >= 0, < fleet.count; null = all links."
)
_FROM = f"When the impairment starts, {_MISSION_TIME}; >= 0 (default 0)."
_UNTIL = f"When it ends, {_MISSION_TIME}; > start_s; null (default) = never."
Direction = Literal["both", "to_vehicle", "from_vehicle"]
_DIRECTION = (
    "Which way the impairment acts: 'to_vehicle' (what swarmd or a ground station sends), "
    "'from_vehicle' (what the vehicle sends) or 'both' (default; each direction drawn apart)."
)
MAX_LATENCY_MS = 10_000.0  # beyond 10 s no MAVLink link or PX4 timeout is meaningful


class _Window(_Model):
    """A fault's half-open window [start_s, end_s) in mission seconds."""

    start_s: float = Field(default=0.0, ge=0, description=_FROM)
    end_s: float | None = Field(default=None, description=_UNTIL)

    @model_validator(mode="after")
    def _check_window(self) -> Self:
        """The fault ends after it starts, if it does."""
        errors: list[InitErrorDetails] = []
        if self.end_s is not None and self.end_s <= self.start_s:
            text = f"must be > start_s ({self.start_s!r}), got {show(self.end_s)}"
            errors.append(_rule(("end_s",), text, self.end_s))
        _raise_if_any(type(self).__name__, errors)
        return self


class PacketLoss(_Window):
    """Datagrams dropped at random on one vehicle's link or all links, a probability per
    direction (sim-autopilot's transport; the offline simulator ignores it)."""

    kind: Literal["packet_loss"] = Field(description="Fault kind: 'packet_loss'.")
    vehicle: int | None = Field(default=None, ge=0, description=_VEHICLE_OR_ALL)
    to_vehicle: Unit = Field(
        default=0.0, description="Probability that a datagram to the vehicle is lost, in [0, 1]."
    )
    from_vehicle: Unit = Field(
        default=0.0,
        description="Probability that a datagram from the vehicle is lost, in [0, 1].",
    )


class Latency(_Window):
    """Each datagram delayed by a random time: 'normal' draws mean_ms + N(0, jitter_ms), cut
    at 0; 'uniform' draws from [mean_ms - jitter_ms, mean_ms + jitter_ms]. With jitter,
    datagrams overtake each other (reordering) as on a real network."""

    kind: Literal["latency"] = Field(description="Fault kind: 'latency'.")
    vehicle: int | None = Field(default=None, ge=0, description=_VEHICLE_OR_ALL)
    mean_ms: float = Field(
        ge=0, le=MAX_LATENCY_MS, description=f"Mean one-way delay, ms, in [0, {MAX_LATENCY_MS:g}]."
    )
    jitter_ms: float = Field(
        default=0.0,
        ge=0,
        le=MAX_LATENCY_MS,
        description="Standard deviation ('normal') or half-width ('uniform') of the delay, ms.",
    )
    distribution: Literal["normal", "uniform"] = Field(
        default="normal", description="How the delay is drawn: 'normal' (default) or 'uniform'."
    )
    direction: Direction = Field(default="both", description=_DIRECTION)

    @model_validator(mode="after")
    def _check(self) -> Self:
        """A uniform delay never goes below zero."""
        errors: list[InitErrorDetails] = []
        if self.distribution == "uniform" and self.jitter_ms > self.mean_ms:
            text = (
                f"must be <= mean_ms ({self.mean_ms!r}) for a uniform delay, "
                f"got {show(self.jitter_ms)}"
            )
            errors.append(_rule(("jitter_ms",), text, self.jitter_ms))
        _raise_if_any("Latency", errors)
        return self


class Duplication(_Window):
    """Each datagram delivered twice with a probability (each copy delayed on its own)."""

    kind: Literal["duplication"] = Field(description="Fault kind: 'duplication'.")
    vehicle: int | None = Field(default=None, ge=0, description=_VEHICLE_OR_ALL)
    probability: Unit = Field(description="Probability that a datagram is duplicated, in [0, 1].")
    direction: Direction = Field(default="both", description=_DIRECTION)


class ProcessDeath(_Window):
    """One vehicle's autopilot process dies at start_s (its socket closed: nothing sent or
    received) and, unless end_s is null, is restarted at end_s as PX4 SITL restarts: booted
    afresh, disarmed on the ground at its home, parameters at their defaults. While dead its
    body drops out of the world (no collisions, no predator hunts it); a vehicle that died in the
    air is lost there, and the one that boots is a new vehicle at home."""

    kind: Literal["process_death"] = Field(description="Fault kind: 'process_death'.")
    vehicle: int = Field(ge=0, description="Fleet index of the vehicle, >= 0; < fleet.count.")


Fault = Annotated[
    LinkSilence | PacketLoss | Latency | Duplication | ProcessDeath,
    Field(discriminator="kind"),
]
FAULT_KINDS: tuple[str, ...] = tuple(
    get_args(m.model_fields["kind"].annotation)[0] for m in get_args(get_args(Fault)[0])
)


MIN_DT = 0.01  # s: the fastest tick the live daemon keeps
MAX_DT = 0.5  # s: PX4's OFFBOARD needs setpoints at 2 Hz or more
MAX_TICKS = 1_000_000  # duration / dt: a day and more at the paper's dt, within memory to record


class Mission(_Model):
    """A swarmd mission: the fleet, its target, the predators and every gain of the paper."""

    name: Annotated[
        str, StringConstraints(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9._-]+$")
    ] = Field(description="Mission name, 1-64 characters of [A-Za-z0-9._-]; the file stem.")
    description: str = Field(default="", description="What the mission shows (e.g. which figure).")
    profile: Profile = Field(
        default="tuned",
        description=(
            "Which defaults fill the fields this file leaves unset. 'tuned': the schema's "
            "defaults, chosen to reproduce the figures. 'paper': the laws as printed wherever "
            "the paper is explicit: spacing.cohesion 1 and spacing.social_range = comm_range "
            "(eq. 16), control.guard_deg 84 (det G >= 0.01; Section VI-B1 discards only headings "
            "near 90 deg), control.boundary_layer 0.001 (sign(), eq. 47), control.leash null "
            "(eq. 32), guidance.evasion_planner 'line', evasion_speed 1 (eq. 19) and "
            "evasion_side 'printed' (eq. 21), predators.guard 0 (eq. 26), predators.territory "
            "null (Remark 4), target.gain 1 (eq. 30), duration 200 (Section VII). A field set in "
            "the file wins over its profile; `swarmd mission validate` lists what the profile "
            "set and what the file kept."
        ),
    )
    seed: int = Field(
        default=0, ge=0, description="Seed of numpy default_rng for every random draw (jitter, Δ)."
    )
    dt: float = Field(
        default=0.1,
        ge=MIN_DT,
        le=MAX_DT,
        description=(
            f"Time step Δt, s, in [{MIN_DT}, {MAX_DT}]; the paper uses 0.1 s. Live, swarmd flies a "
            "tick every dt: below 10 ms the tick's own work and the OS timer cannot keep up, and "
            "above 0.5 s PX4 leaves OFFBOARD (it needs setpoints at 2 Hz at least)."
        ),
    )
    duration: float = Field(
        default=200.0, gt=0, description="Simulated time, s; the paper's runs last 200 s."
    )
    origin: Origin = Field(
        default=Origin(), description="Geodetic origin of the local x-east, y-north frame."
    )
    fleet: Fleet = Field(description="The N UAVs: count, initial layout and vehicle limits.")
    spacing: Spacing = Field(
        default=Spacing(), description="Spacing goal r, ε and the ranges of the network."
    )
    guidance: Guidance = Field(
        default=Guidance(), description="Weights and radii of the fleet's guidance laws."
    )
    control: Control = Field(
        default=Control(), description="Gains of the tracking controller of Theorem 1."
    )
    target: Target = Field(default=Target(), description="The target the fleet forages for.")
    predators: Predators = Field(
        default=Predators(), description="The predators and their shared parameters."
    )
    disturbance: Disturbance = Field(
        default=Disturbance(), description="The bounded disturbance Δ of eq. (38)."
    )
    estimation: Estimation = Field(
        default=Estimation(),
        description="Sensor noise and the diffusion of the adversaries' estimates (Section V-B).",
    )
    faults: tuple[Fault, ...] = Field(
        default=(),
        description=(
            "Faults sim-autopilot applies to the live mission (times in mission seconds from "
            "the first vehicle entering OFFBOARD): link silence, packet loss, latency, "
            "duplication, a vehicle process that dies (and restarts); the offline simulator "
            "ignores them."
        ),
    )

    @property
    def resolved_evasion_speed(self) -> float:
        """guidance.evasion_speed, or fleet.v_max."""
        speed = self.guidance.evasion_speed
        return speed if speed is not None else self.fleet.v_max

    @property
    def resolved_sensing_range(self) -> float:
        """guidance.sensing_range, or 2 r_p plus two ticks of the fastest predator and a UAV
        closing at full speed (see Guidance.sensing_range)."""
        sensing = self.guidance.sensing_range
        if sensing is not None:
            return sensing
        fastest = max((p.v_max for p in self.predators.agents), default=0.0)
        return 2.0 * self.guidance.r_p + 2.0 * self.dt * (fastest + self.fleet.speed_max)

    @property
    def resolved_pursuit_radius(self) -> float:
        """guidance.pursuit_radius, or target.r_ft."""
        radius = self.guidance.pursuit_radius
        return radius if radius is not None else self.target.r_ft

    @model_validator(mode="after")
    def _check(self) -> Self:
        """The profile's defaults (swarmd.mission.profiles), then the rules across sections;
        they run only once every section is valid."""
        if self.profile != "tuned":
            # Frozen: the unset fields are filled once, here, before anything reads them.
            for name, value in profile_updates(self).items():
                object.__setattr__(self, name, value)
        errors: list[InitErrorDetails] = []
        if self.dt > self.duration:
            text = f"must be <= duration ({self.duration!r}), got {show(self.dt)}"
            errors.append(_rule(("dt",), text, self.dt))
        elif self.duration / self.dt > MAX_TICKS:
            text = (
                f"must be at most {MAX_TICKS} ticks of dt ({self.dt!r} s: <= "
                f"{MAX_TICKS * self.dt:g} s), got {show(self.duration)} "
                f"({self.duration / self.dt:.3g} ticks)"
            )
            errors.append(_rule(("duration",), text, self.duration))
        # A null evasion_speed is fleet.v_max, already held to speed_max by the fleet's own rule.
        speed = self.guidance.evasion_speed
        if speed is not None and speed > self.fleet.speed_max:
            text = f"must be <= fleet.speed_max ({self.fleet.speed_max!r}), got {show(speed)}"
            errors.append(_rule(("guidance", "evasion_speed"), text, speed))
        if self.control.eta <= self.disturbance.bound:
            text = (
                f"must be > disturbance.bound ({self.disturbance.bound!r}) for Theorem 1, "
                f"got {show(self.control.eta)}"
            )
            errors.append(_rule(("control", "eta"), text, self.control.eta))
        if self.predators.r_down >= self.guidance.r_p:
            text = (
                f"must be < guidance.r_p ({self.guidance.r_p!r}), got {show(self.predators.r_down)}"
            )
            errors.append(_rule(("predators", "r_down"), text, self.predators.r_down))
        count = self.fleet.count
        for i, fault in enumerate(self.faults):
            if fault.vehicle is not None and fault.vehicle >= count:
                text = f"must be < fleet.count ({count}), got {fault.vehicle}"
                errors.append(_rule(("faults", i, "vehicle"), text, fault.vehicle))
        _raise_if_any("Mission", errors)
        return self


def mission_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a mission file."""
    schema: dict[str, Any] = {"$schema": "https://json-schema.org/draft/2020-12/schema"}
    schema.update(Mission.model_json_schema())
    return schema
