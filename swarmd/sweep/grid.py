"""A study's grid expanded into runs, in a deterministic order: the axes' cartesian product in
the order given (the last axis fastest), each point flown with seeds base.seed + 0 ..
base.seed + seeds - 1. A run's id is a stable hash of its axis values and seed."""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Any

from swarmd.mission import Mission
from swarmd.sweep.study import Plan


def run_id(values: dict[str, Any], seed: int) -> str:
    """12 hex digits of the SHA-256 of the run's axis values and seed as canonical JSON."""
    text = json.dumps({"values": values, "seed": seed}, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Run:
    """One run of a study: its place in the run order, id, axis values, seed and mission."""

    study: str
    index: int
    run_id: str
    values: dict[str, Any]
    seed: int
    mission: Mission


def points(plan: Plan) -> list[dict[str, Any]]:
    """The grid's points (axis path -> value), in run order; one empty point without axes."""
    return [dict(zip(plan.axes, p, strict=True)) for p in itertools.product(*plan.axes.values())]


def expand(plan: Plan) -> list[Run]:
    """Every run of the study, in run order."""
    runs: list[Run] = []
    for values in points(plan):
        for k in range(plan.study.seeds):
            seed = plan.base_seed + k
            mission = plan.mission(values, seed)
            runs.append(
                Run(plan.study.name, len(runs), run_id(values, seed), values, seed, mission)
            )
    return runs
