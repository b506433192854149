"""The equality tests can fail: a product that read one parameter where it should read another
is caught, even for two parameters whose defaults are equal (where a test at the defaults could
never tell them apart).

For every pair of fields of the parameter record with equal default values (a mission that
sets nothing but its fleet: `spacing.eps` and `fleet.mu` are both 0.5, `fleet.beta` and
`fleet.r_down` both 1.0, `control.k1` and `control.leash` both 2.0, ...; also A_c against its
transpose), random parameters give the two fields different values; the product's world tick
then equals the oracle's, and the same tick fed a record with the two values exchanged (as a
law reading the wrong field would see them) does not. `random_params` is also checked to draw
every field, each on its own."""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import numpy as np
import pytest

from swarmd.core import world as product
from swarmd.core.fleet import NO_NOISE
from swarmd.core.params import as_record
from swarmd.core.plant import NO_DISTURBANCE
from swarmd.mission import world_params
from swarmd.mission.model import Mission
from tests.oracle import world as oracle
from tests.unit.oracle_cases import compare, oracle_world_of, random_params, random_world

Path = tuple[Any, ...]  # ("fleet", "beta") or ("control", "A_c", (0, 1))

DEFAULTS = world_params(
    Mission.model_validate(
        {
            "name": "defaults",
            "fleet": {"count": 3, "layout": {"kind": "grid", "center": [0, 0], "spacing": 4}},
            "predators": {"agents": [{"position": [0, 0]}]},
        }
    )
)
PARTS = ("spacing", "fleet", "predators", "target", "control")


def leaves(params: Any) -> dict[Path, Any]:
    """Every scalar of the record by its path; A_c element by element."""
    out: dict[Path, Any] = {}
    for part in PARTS:
        obj = getattr(params, part)
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if f.metadata.get("per_agent"):
                continue
            if isinstance(value, np.ndarray):
                for index in np.ndindex(value.shape):
                    out[(part, f.name, index)] = float(value[index])
            else:
                out[(part, f.name)] = value
    return out


def name(path: Path) -> str:
    return ".".join(str(x) for x in path)


def equal_default_pairs() -> list[tuple[Path, Path]]:
    values = {k: v for k, v in leaves(DEFAULTS).items() if type(v) is float}
    return [(a, b) for a, b in itertools.combinations(values, 2) if values[a] == values[b]]


PAIRS = equal_default_pairs()


def swapped(rec: Any, a: Path, b: Path) -> Any:
    """A copy of the record with the values at `a` and `b` exchanged."""
    out = rec.copy()

    def get(path: Path) -> Any:
        block = out[path[0]][path[1]]
        return block[0][path[2]] if len(path) == 3 else block[0]

    def put(path: Path, value: Any) -> None:
        block = out[path[0]][path[1]]  # a view into `out`
        if len(path) == 3:
            block[(0, *path[2])] = value
        else:
            block[0] = value

    va, vb = get(a), get(b)
    put(a, vb)
    put(b, va)
    return out


def swap_params(rng: np.random.Generator, p: int) -> Any:
    """Random parameters with every law switched on: the escape line, a fleeing target, finite
    ranges for the reunion and the predators' territory, clusters as connected components (the
    record-fed world_step)."""
    return random_params(
        rng,
        p,
        spacing={"min_samples": 1, "reunion_range": rng.uniform(10.0, 80.0)},
        fleet={"line_escape": True},
        predators={"territory": rng.uniform(10.0, 60.0)},
        target={"mobile": True},
    )


def test_the_pairs_are_the_equal_defaults() -> None:
    names = {tuple(sorted((name(a), name(b)))) for a, b in PAIRS}
    assert ("fleet.beta", "fleet.r_down") in names
    assert ("control.k1", "control.leash") in names
    assert ("fleet.mu", "spacing.eps") in names
    assert ("control.A_c.(0, 1)", "control.A_c.(1, 0)") in names
    assert len(PAIRS) >= 30


@pytest.mark.parametrize(("a", "b"), PAIRS, ids=[f"{name(a)}~{name(b)}" for a, b in PAIRS])
def test_a_product_reading_the_wrong_field_is_caught(a: Path, b: Path) -> None:
    for seed in range(60):
        rng = np.random.default_rng(seed)
        prm = swap_params(rng, 4)
        w = random_world(rng, prm, 40, 4)
        rec = as_record(prm)
        v_max = np.ascontiguousarray(prm.predators.v_max)
        ref = oracle.step(oracle_world_of(w), prm, 0.1, None)
        honest = product.world_step(w, rec[0], v_max, 0.1, NO_DISTURBANCE, NO_NOISE)
        assert not compare(honest, ref, w.fleet_memory, w.fleet_active), (
            seed
        )  # the product is right with the right record
        bad = swapped(rec, a, b)
        assert leaves_of(bad)[a] == leaves_of(rec)[b] != leaves_of(rec)[a]
        if compare(
            product.world_step(w, bad[0], v_max, 0.1, NO_DISTURBANCE, NO_NOISE),
            ref,
            w.fleet_memory,
            w.fleet_active,
        ):
            return  # caught
    pytest.fail(f"no state told {name(a)} from {name(b)}: the equality tests would miss a swap")


def leaves_of(rec: Any) -> dict[Path, float]:
    out: dict[Path, float] = {}
    for part in PARTS:
        sub = rec[part][0]
        for field in sub.dtype.names:
            value = np.asarray(sub[field])
            for index in np.ndindex(value.shape):
                key = (part, field, index) if value.shape else (part, field)
                out[key] = float(value[index])
    return out


def test_random_params_draw_every_field_on_its_own() -> None:
    """Over many draws every field of the record varies, every boolean takes both values,
    min_samples is 1 and more, A_c is Hurwitz, and within a draw no two finite fields agree."""
    draws = [leaves(random_params(np.random.default_rng(s), 2)) for s in range(200)]
    for key in draws[0]:
        values = [d[key] for d in draws]
        if type(values[0]) is bool:
            assert set(values) == {False, True}, name(key)
        elif key == ("spacing", "min_samples"):
            assert 1 in values
            assert max(values) > 1
        else:
            assert len(set(values)) > 100, name(key)
    for d in draws:
        finite = [v for k, v in d.items() if type(v) is float and math.isfinite(v)]
        assert len(finite) == len(set(finite))
    for s in range(200):
        a_c = random_params(np.random.default_rng(s), 0).control.A_c
        assert np.all(np.linalg.eigvals(a_c).real < 0)
