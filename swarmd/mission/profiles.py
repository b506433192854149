"""Mission profiles: which defaults fill the fields a mission file leaves unset.

``"tuned"`` (the default) keeps the schema's defaults, chosen to reproduce the figures' behaviour
(README, "Readings of the paper"). ``"paper"`` replaces those of them where the paper is explicit
with the laws as printed, listed in ``PAPER`` with the words they come from. A field the file
sets explicitly always wins over its profile: the profile fills defaults, it does not override
(``swarmd mission validate`` prints what the profile set and what the file kept). The mission
model applies ``profile_updates`` once, when it is validated; ``under_profile`` drops the
profile's fields from a file, for a run that is the profile and nothing else (benchmarks/
reproduce.py).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel

Profile = Literal["tuned", "paper"]

COMM_RANGE = "the communication range"
"""Stands for the mission's resolved spacing.comm_range in a profile's table."""


@dataclass(frozen=True, slots=True)
class Reading:
    """One field the paper fixes: its path in the mission file, its value, and why."""

    path: tuple[str, ...]
    value: float | str | None
    source: str


PAPER: tuple[Reading, ...] = (
    Reading(
        ("spacing", "cohesion"),
        1.0,
        "eq. (16): one weight (1 - r/d) for both halves of the potential",
    ),
    Reading(
        ("spacing", "social_range"),
        COMM_RANGE,
        "eq. (16) sums over N_i, the communication neighbours of Section III-A (|x_k - x_l| <= R)",
    ),
    Reading(
        ("control", "guard_deg"),
        84.0,
        "Section VI-B1 after eq. (44): only a desired angle 90 deg from the actual one is not "
        "considered; 84 deg is the widest guard with det G = cos^2 >= 0.01 (|G^-1| <= 10)",
    ),
    Reading(
        ("control", "boundary_layer"),
        0.001,
        "eqs. (36), (47): eta sign(X~); a 1 mm layer is sign() at every distance measured",
    ),
    Reading(
        ("control", "leash"),
        None,
        "eq. (32): the reference is integrated from the desired velocity, never pulled back",
    ),
    Reading(
        ("guidance", "evasion_planner"),
        "line",
        "Sections V-A1 and VI-A2: under attack the UAV tracks the straight line of eq. (19)",
    ),
    Reading(
        ("guidance", "evasion_speed"),
        1.0,
        "eq. (19): lambda(n) = dt + (n - 1) dt = n dt, a reference advancing 1 m/s",
    ),
    Reading(
        ("guidance", "evasion_side"),
        "printed",
        "Section V-A, eq. (21): theta_p >= theta_np - 180 => theta_d = theta_p + theta_c",
    ),
    Reading(
        ("predators", "guard"),
        0.0,
        "eq. (26): the push (r_ft - |w^p - T|) acts inside r_ft, no margin outside it",
    ),
    Reading(
        ("predators", "territory"),
        None,
        "Remark 4: abandoning the chase of an outlier 'we did not consider in our work'",
    ),
    Reading(("target", "gain"), 1.0, "eq. (30): v^f = u(w^f - x_j)(r_ft - |w^f - x_j|), unscaled"),
    Reading(("duration",), 200.0, "Section VII: 'in all the coming simulations ... 200 sec'"),
)

PROFILES: dict[str, tuple[Reading, ...]] = {"tuned": (), "paper": PAPER}


def profile_updates(mission: Any) -> dict[str, Any]:
    """The mission's top-level fields its profile changes: a section rebuilt with its unset
    fields set from the profile, or a top-level value. An explicit field is left as it is."""
    comm_range = mission.spacing.resolved_comm_range
    top: dict[str, Any] = {}
    sections: dict[str, dict[str, Any]] = {}
    for reading in PROFILES[mission.profile]:
        value = comm_range if reading.value == COMM_RANGE else reading.value
        *parents, name = reading.path
        if not parents:
            if name not in mission.model_fields_set:
                top[name] = value
            continue
        (section,) = parents
        if name not in getattr(mission, section).model_fields_set:
            sections.setdefault(section, {})[name] = value
    for section, values in sections.items():
        current = getattr(mission, section)
        explicit = current.model_dump(exclude_unset=True)
        top[section] = type(current).model_validate(explicit | values)
    return top


def under_profile(data: dict[str, Any], profile: str) -> dict[str, Any]:
    """The mission data with `"profile": profile` and every field that profile governs removed,
    so that the profile's values, not the file's, are flown."""
    out = copy.deepcopy(data)
    out["profile"] = profile
    for reading in PROFILES[profile]:
        *parents, name = reading.path
        where: Any = out
        for key in parents:
            where = where.get(key) if isinstance(where, dict) else None
        if isinstance(where, dict):
            where.pop(name, None)
    return out


def _get(model: BaseModel, path: tuple[str, ...]) -> Any:
    value: Any = model
    for key in path:
        value = getattr(value, key)
    return value


def _default(model: BaseModel, path: tuple[str, ...]) -> Any:
    """The schema's own default of the field at `path` (the tuned profile's value)."""
    head, *rest = path
    value = type(model).model_fields[head].default
    for key in rest:
        value = getattr(value, key)
    return value


def profile_lines(mission: Any) -> list[str]:
    """What the mission's profile set and which of its fields the file kept, one line each:
    'spacing.cohesion = 1.0 (paper; tuned: 0.5)', 'duration = 300.0 (file; paper: 200.0)'.
    The tuned profile sets nothing and gives no lines."""
    lines: list[str] = []
    for reading in PROFILES[mission.profile]:
        dotted = ".".join(reading.path)
        paper = reading.value
        if paper == COMM_RANGE:
            paper = mission.spacing.resolved_comm_range
        value = _get(mission, reading.path)
        tuned = _default(mission, reading.path)
        if value == paper == tuned:
            lines.append(f"{dotted} = {_show(value)} ({mission.profile}, as tuned)")
        elif value == paper:
            lines.append(f"{dotted} = {_show(value)} ({mission.profile}; tuned: {_show(tuned)})")
        else:
            lines.append(f"{dotted} = {_show(value)} (file; {mission.profile}: {_show(paper)})")
    return lines


def _show(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, str):
        return repr(value)
    return str(value)
