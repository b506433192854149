"""Study files: the pydantic ``Study`` (extra keys forbidden, JSON Schema by `swarmd sweep
schema`) and its validation before any run, which collects every problem as one line led by
its JSON path: the study's own fields, the base mission, each axis's path (an unknown field is
named, with a suggestion when one is close), an empty axis, and every axis value and grid point
applied to the base mission and validated by the mission model."""

from __future__ import annotations

import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationError

from swarmd.errors import MissionError, StudyError
from swarmd.mission import Mission, mission_from_data
from swarmd.mission.load import problems_of
from swarmd.mission.model import show
from swarmd.sweep.fields import check_path, with_values
from swarmd.sweep.metrics import METRIC_NAMES, NUMERIC_METRICS

STEP_TOLERANCE = 1e-9
"""A {start, stop, step} range includes stop when it is within this of a step."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Linspace(_Model):
    """`num` values from `start` to `stop` inclusive, evenly spaced (numpy.linspace)."""

    start: float
    stop: float
    num: int = Field(ge=0, description="How many values (0 is an empty axis).")

    def values(self) -> list[Any]:
        """The values; integers when start, stop and every value are whole numbers."""
        if self.num == 1:
            points = [self.start]
        else:
            span = self.stop - self.start
            points = [self.start + span * i / (self.num - 1) for i in range(self.num)]
        return _whole(points, [self.start, self.stop])


class Steps(_Model):
    """`start`, `start + step`, ... up to `stop` inclusive (within 1e-9 of a step)."""

    start: float
    stop: float
    step: float = Field(description="The increment; its sign must lead from start to stop.")

    def values(self) -> list[Any]:
        """The values; integers when start, stop and step are whole numbers."""
        if self.step == 0:
            return []
        count = math.floor((self.stop - self.start) / self.step + STEP_TOLERANCE) + 1
        points = [self.start + i * self.step for i in range(max(count, 0))]
        return _whole(points, [self.start, self.stop, self.step])


def _whole(points: list[float], given: list[float]) -> list[Any]:
    """Integer-valued ranges as integers, since the mission model takes no 10.0 for a count."""
    if all(float(g).is_integer() for g in given) and all(p.is_integer() for p in points):
        return [int(p) for p in points]
    return points


Axis = list[Any] | Linspace | Steps


def axis_values(axis: Axis) -> list[Any]:
    """An axis's values, in order."""
    return list(axis) if isinstance(axis, list) else axis.values()


class Study(_Model):
    """A Monte-Carlo study of a mission: its grid of axes times its seeds (issue 13)."""

    name: Annotated[
        str, StringConstraints(min_length=1, max_length=64, pattern=r"^[a-z0-9-]+$")
    ] = Field(description="Study name, [a-z0-9-], used in file names.")
    description: str = Field(default="", description="What the study asks.")
    base: str | dict[str, Any] = Field(
        description="The base mission: a path relative to the study file, or a mission object."
    )
    seeds: int = Field(
        ge=1,
        description="Runs per grid point: mission seeds base.seed + 0 .. base.seed + seeds - 1.",
    )
    axes: dict[str, Axis] = Field(
        default_factory=dict,
        description="Mission fields by dotted path ('*': every element of a list) -> a list of "
        "values or a range {start, stop, num} / {start, stop, step}; the grid is their cartesian "
        "product, in the order given.",
    )
    metrics: list[str] = Field(
        default_factory=list, description="metrics.json keys to plot in the report."
    )
    duration: Annotated[float, Field(gt=0)] | None = Field(
        default=None, description="Override of the base mission's duration (s)."
    )


def study_json_schema() -> dict[str, Any]:
    """The JSON Schema of study files."""
    return Study.model_json_schema()


@dataclass(frozen=True)
class Plan:
    """A validated study: the base mission as data (as written, with the duration override),
    the same with every field filled in, and each axis's values."""

    study: Study
    base: dict[str, Any]
    full: dict[str, Any]
    axes: dict[str, list[Any]]

    def mission(self, values: dict[str, Any], seed: int) -> Mission:
        """The base mission with these axis values and this seed."""
        data = with_values(self.base, self.full, values)
        data["seed"] = seed
        return mission_from_data(data, "study")

    @property
    def base_seed(self) -> int:
        """The base mission's seed: the first of the study's seeds."""
        return int(self.full["seed"])


def _base_data(study: Study, folder: Path) -> tuple[dict[str, Any] | None, list[str]]:
    """The base mission's JSON data, or the problems found reading it."""
    if isinstance(study.base, dict):
        data, source = dict(study.base), None
    else:
        path = folder / study.base
        try:
            loaded = json.loads(path.read_bytes().decode("utf-8-sig"))
        except OSError as exc:
            return None, [f"base: cannot read {str(path)!r}: {exc.strerror or type(exc).__name__}"]
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            return None, [f"base: {str(path)!r} is not JSON: {exc}"]
        if not isinstance(loaded, dict):
            return None, [f"base: {str(path)!r} must hold a mission object"]
        data, source = loaded, str(path)
    if study.duration is not None:
        data["duration"] = study.duration
    try:
        mission_from_data(data, "base")
    except MissionError as exc:
        lead = "base" if source is None else f"base ({source})"
        return None, [f"{lead}: {line}" for line in exc.problems]
    return data, []


def _value_problems(plan: Plan, *, combine: bool) -> list[str]:
    """Every axis value, alone and (if `combine` and each is fine alone) in each grid point,
    applied to the base mission and checked by the mission model."""
    lines: list[str] = []
    for path, values in plan.axes.items():
        for i, value in enumerate(values):
            try:
                plan.mission({path: value}, plan.base_seed)
            except MissionError as exc:
                lines += [
                    f"axes.{path}[{i}]: the mission rejects {show(value)}: {p}"
                    for p in exc.problems
                ]
    if lines or not combine or len(plan.axes) < 2:
        return lines
    for point in itertools.product(*plan.axes.values()):
        combined = dict(zip(plan.axes, point, strict=True))
        try:
            plan.mission(combined, plan.base_seed)
        except MissionError as exc:
            lead = f"axes: the grid point {show(combined)} is rejected"
            lines += [f"{lead}: {p}" for p in exc.problems]
    return list(dict.fromkeys(lines))


def plan_study(study: Study, folder: Path) -> Plan:
    """Validate a parsed study against its base mission; raise StudyError with every problem."""
    lines: list[str] = []
    base, base_lines = _base_data(study, folder)
    lines += base_lines
    full = mission_from_data(base).model_dump(mode="json") if base is not None else None
    axes: dict[str, list[Any]] = {}
    for path, axis in study.axes.items():
        values = axis_values(axis)
        if not values:
            lines.append(f"axes.{path}: an empty axis: give at least one value")
        if path == "seed" or path.startswith("seed."):
            lines.append(f"axes.{path}: the seed is not an axis: the study's 'seeds' sets it")
            continue
        reason = check_path(full, path) if full is not None else None
        if reason is not None:
            lines.append(f"axes.{path}: unknown field path: {reason}")
            continue
        axes[path] = values
    for i, name in enumerate(study.metrics):
        if name not in METRIC_NAMES:
            lines.append(f"metrics[{i}]: {name!r} is not a metric swarmd simulate writes")
        elif name not in NUMERIC_METRICS:
            lines.append(f"metrics[{i}]: {name!r} is not a number, it cannot be plotted")
    if base is None or full is None:
        raise StudyError(lines, None)
    plan = Plan(study, base, full, axes)
    lines += _value_problems(plan, combine=not lines)
    if lines:
        raise StudyError(lines, None)
    return plan


def parse_study(text: str, source: str = "<text>", folder: Path | None = None) -> Plan:
    """Validate study JSON text; raise StudyError naming `source`, one line per problem."""
    try:
        json.loads(text)
    except json.JSONDecodeError as exc:
        problem = f"{source}: not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        raise StudyError([problem], source) from None
    try:
        study = Study.model_validate_json(text, strict=True)
    except ValidationError as exc:
        lines = [line.replace("mission", "study", 1) if line.startswith("mission") else line
                 for line in problems_of(exc)]  # fmt: skip
        raise StudyError(lines, source) from None
    try:
        return plan_study(study, folder if folder is not None else Path())
    except StudyError as exc:
        raise StudyError(exc.problems, source) from None


def load_study(path: str | os.PathLike[str]) -> Plan:
    """Read and validate a study file (UTF-8); its base path is relative to its folder."""
    name = os.fspath(path)
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise StudyError(
            [f"{name}: cannot read: {exc.strerror or type(exc).__name__}"], name
        ) from None
    except UnicodeDecodeError as exc:
        raise StudyError(
            [f"{name}: not UTF-8 text: {exc.reason} at byte {exc.start}"], name
        ) from None
    return parse_study(text, name, Path(path).parent)
