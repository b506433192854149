"""The mission format: shipped files, the schema, every rule's problem line, layouts, conversion."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.geometry import FloatArray
from swarmd.core.params import WorldParams
from swarmd.errors import ConfigError, LinkError, MissionError, SwarmdError
from swarmd.mission import (
    Mission,
    fleet_poses,
    load_mission,
    mission_from_data,
    mission_json_schema,
    parse_mission,
    predator_poses,
    target_pose,
    world_params,
)
from swarmd.mission.layouts import cluster_poses, grid_positions, jitter
from swarmd.mission.load import format_path

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
MISSION_FILES = sorted(MISSIONS.glob("*.json"))


def base(**top: Any) -> dict[str, Any]:
    """The smallest valid mission (4 UAVs on a grid), with top-level keys replaced."""
    data: dict[str, Any] = {
        "name": "t",
        "fleet": {"count": 4, "layout": {"kind": "grid", "center": [0, 0], "spacing": 4}},
    }
    data.update(top)
    return data


def patched(patch: dict[str, Any]) -> dict[str, Any]:
    """base() with ``{"a.b.c": value}`` set (or removed when value is ...)."""
    data = base()
    for dotted, value in patch.items():
        *parents, key = dotted.split(".")
        node = data
        for part in parents:
            node = node.setdefault(part, {})
        if value is ...:
            del node[key]
        else:
            node[key] = value
    return data


def problems(data: object) -> list[str]:
    """The problem lines a mission reports; fails if it is valid."""
    with pytest.raises(MissionError) as info:
        mission_from_data(data)
    return info.value.problems


# --- the shipped mission files ---------------------------------------------------------------


def test_the_paper_missions_are_shipped() -> None:
    names = {p.stem for p in MISSION_FILES}
    expected = {"fig10-formation", "fig11-spread", "fig12-close", "fig13-two-clusters", "attack"}
    assert expected <= names


@pytest.mark.parametrize("path", MISSION_FILES, ids=lambda p: p.stem)
def test_mission_file_validates_and_converts(path: Path) -> None:
    mission = load_mission(path)
    assert mission.name == path.stem
    assert "Fig" in mission.description
    params = world_params(mission)
    assert isinstance(params, WorldParams)
    n, p = mission.fleet.count, len(mission.predators.agents)
    assert fleet_poses(mission).shape == (n, 3)
    assert predator_poses(mission).shape == (p, 3)
    assert target_pose(mission).shape == (3,)
    assert params.predators.v_max.shape == (p,)
    assert np.isfinite(fleet_poses(mission)).all()


@pytest.mark.parametrize("path", MISSION_FILES, ids=lambda p: p.stem)
def test_mission_file_round_trips(path: Path) -> None:
    mission = load_mission(path)
    assert mission_from_data(mission.model_dump()) == mission
    assert parse_mission(mission.model_dump_json()) == mission
    assert Mission.model_validate(mission.model_dump()) == mission


def test_fig10_numbers() -> None:
    m = load_mission(MISSIONS / "fig10-formation.json")
    assert (m.fleet.count, m.spacing.r, m.spacing.eps, m.target.r_ft) == (25, 4.0, 0.5, 12.0)
    np.testing.assert_allclose(predator_poses(m)[:, :2], [[60, 65], [60, 55]])
    assert (m.duration, m.dt) == (200.0, 0.1)


# --- the schema ------------------------------------------------------------------------------


def _objects(schema: dict[str, Any]) -> Iterator[tuple[str, dict[str, Any]]]:
    yield "Mission", schema
    yield from schema["$defs"].items()


def test_schema_is_json_schema_ish() -> None:
    schema = mission_json_schema()
    json.loads(json.dumps(schema))
    assert schema["$schema"].startswith("https://json-schema.org/")
    assert schema["type"] == "object"
    assert set(schema["required"]) == {"name", "fleet"}
    defs = schema["$defs"]
    text = json.dumps(schema)
    for ref in {part.split('"')[0] for part in text.split('"$ref": "#/$defs/')[1:]}:
        assert ref in defs
    for name, obj in _objects(schema):
        assert obj["type"] == "object", name
        assert obj["additionalProperties"] is False, name
        assert obj.get("description"), name


def test_schema_every_leaf_has_a_description() -> None:
    for name, obj in _objects(mission_json_schema()):
        assert obj["properties"], name
        for key, prop in obj["properties"].items():
            assert prop.get("description", "").strip(), f"{name}.{key}"


def test_schema_layout_is_a_discriminated_union() -> None:
    layout = mission_json_schema()["$defs"]["Fleet"]["properties"]["layout"]
    assert layout["discriminator"]["propertyName"] == "kind"
    assert set(layout["discriminator"]["mapping"]) == {"grid", "clusters", "poses"}


# --- defaults and round trips ----------------------------------------------------------------


def test_the_default_sensing_range_sees_a_predator_twice_before_zone_ii() -> None:
    """Eq. (22) differences two estimates: by default a UAV measures a predator from 2 r_p plus
    what the fastest predator and a UAV at full speed close in two ticks, so a predator
    entering zone II (Fig. 6) has been measured on the tick before."""
    data = base()
    data["predators"] = {"agents": [{"position": [50.0, 0.0], "v_max": 3.0}, {"position": [0, 50]}]}
    m = mission_from_data(data)
    closing = 3.0 + m.fleet.speed_max
    assert m.resolved_sensing_range == pytest.approx(2 * m.guidance.r_p + 2 * m.dt * closing)
    data["guidance"] = {"sensing_range": 30.0}
    assert mission_from_data(data).resolved_sensing_range == 30.0


def test_minimal_mission_takes_every_default() -> None:
    m = mission_from_data(base())
    assert (m.seed, m.dt, m.duration) == (0, 0.1, 200.0)
    assert m.spacing.social_range is None
    assert m.spacing.resolved_social_range == 4.5
    assert m.spacing.resolved_comm_range == 8.0
    assert m.spacing.resolved_reunion_range == math.inf
    # 2 r_p, plus two ticks of a UAV at full speed (no predator here to close in too).
    assert m.resolved_sensing_range == pytest.approx(12.0 + 2 * 0.1 * m.fleet.speed_max)
    assert (m.estimation.mu, m.estimation.range_sd, m.estimation.bearing_sd_deg) == (1.0, 0, 0)
    assert m.estimation.memory == 0.0
    assert m.target.resolved_r_tp == 12.0
    assert m.resolved_evasion_speed == m.fleet.v_max
    assert m.resolved_pursuit_radius == m.target.r_ft
    assert m.guidance.arrival_radius == 20.0
    assert m.spacing.cohesion == 0.5
    assert m.predators.territory is None
    assert m.predators.agents == ()


def test_missions_are_frozen() -> None:
    m = mission_from_data(base())
    with pytest.raises(ValueError, match="frozen"):
        m.seed = 3  # type: ignore[misc]


@st.composite
def valid_missions(draw: st.DrawFn) -> dict[str, Any]:
    """Valid mission data over the three layouts and the optional fields."""
    count = draw(st.integers(1, 30))
    coord = st.floats(-500, 500, allow_nan=False)
    heading = st.floats(-360, 360, allow_nan=False)
    kind = draw(st.sampled_from(["grid", "clusters", "poses"]))
    layout: dict[str, Any]
    if kind == "grid":
        layout = {"kind": "grid", "center": [draw(coord), draw(coord)], "spacing": 2.5}
    elif kind == "clusters":
        split = draw(st.integers(0, count - 1)) if count > 1 else 0
        sizes = [s for s in (count - split, split) if s > 0]
        layout = {
            "kind": "clusters",
            "clusters": [{"count": s, "center": [draw(coord), 0.0], "spacing": 1.0} for s in sizes],
            "jitter": draw(st.floats(0, 2)),
        }
    else:
        layout = {"kind": "poses", "poses": [[draw(coord), draw(coord), draw(heading)]] * count}
    r = draw(st.floats(0.5, 20))
    spacing: dict[str, Any] = {"r": r, "eps": r * draw(st.floats(0.01, 0.99))}
    if draw(st.booleans()):
        spacing["social_range"] = r * 1.5
        spacing["comm_range"] = r * 3.0
    return {
        "name": draw(st.from_regex(r"[A-Za-z0-9._-]{1,64}", fullmatch=True)),
        "seed": draw(st.integers(0, 2**32)),
        "fleet": {"count": count, "layout": layout, "v_max": draw(st.floats(0.1, 2.5))},
        "spacing": spacing,
        "guidance": {"evasion_planner": draw(st.sampled_from(["line", "radial"]))},
        "predators": {
            "agents": [{"position": [draw(coord), draw(coord)]}] * draw(st.integers(0, 3))
        },
    }


@settings(max_examples=60, deadline=None)
@given(valid_missions())
def test_round_trip_for_all_valid_missions(data: dict[str, Any]) -> None:
    m = mission_from_data(data)
    assert mission_from_data(m.model_dump()) == m
    assert parse_mission(m.model_dump_json()) == m
    assert fleet_poses(m).shape == (m.fleet.count, 3)


# --- cross-field rules: each broken rule gives exactly its line -------------------------------

RULES = [
    ({"spacing": {"eps": 5}}, "spacing.eps: must be < spacing.r (4.0), got 5.0"),
    ({"spacing": {"eps": 4}}, "spacing.eps: must be < spacing.r (4.0), got 4.0"),
    ({"spacing": {"social_range": 3}}, "spacing.social_range: must be >= spacing.r (4.0), got 3.0"),
    (
        {"spacing": {"social_range": 6, "comm_range": 5}},
        "spacing.comm_range: must be >= spacing.social_range (6.0), got 5.0",
    ),
    (
        {"spacing": {"social_range": 11}},
        "spacing.comm_range: must be >= spacing.social_range (11.0), got 8.0 (null: 2 * spacing.r)",
    ),
    ({"predators": {"r_down": 6}}, "predators.r_down: must be < guidance.r_p (6.0), got 6.0"),
    (
        {"guidance": {"sensing_range": 5}},
        "guidance.sensing_range: must be >= guidance.r_p (6.0), got 5.0",
    ),
    (
        {"fleet": {**base()["fleet"], "v_max": 3}},
        "fleet.v_max: must be <= fleet.speed_max (2.5), got 3.0",
    ),
    (
        {"guidance": {"evasion_speed": 2.6}},
        "guidance.evasion_speed: must be <= fleet.speed_max (2.5), got 2.6",
    ),
    (
        {"control": {"eta": 0.05}},
        "control.eta: must be > disturbance.bound (0.05) for Theorem 1, got 0.05",
    ),
    (
        {"control": {"eta": 0.2}, "disturbance": {"bound": 0.3}},
        "control.eta: must be > disturbance.bound (0.3) for Theorem 1, got 0.2",
    ),
    (
        {"control": {"A_c": [[0.5, 0], [0, -1]]}},
        "control.A_c: must be Hurwitz (eigenvalues with negative real part), "
        "got eigenvalues [0.5, -1.0]",
    ),
    (
        {"control": {"A_c": [[0, 1], [-1, 0]]}},
        "control.A_c: must be Hurwitz (eigenvalues with negative real part), "
        "got eigenvalues [0+1j, 0-1j]",
    ),
    ({"dt": 0.5, "duration": 0.25}, "dt: must be <= duration (0.25), got 0.5"),
    (
        {"duration": 1e9},
        "duration: must be at most 1000000 ticks of dt (0.1 s: <= 100000 s), got 1000000000.0 "
        "(1e+10 ticks)",
    ),
    (
        {
            "fleet": {
                "count": 4,
                "layout": {
                    "kind": "clusters",
                    "clusters": [{"count": 2, "center": [0, 0], "spacing": 1}],
                },
            }
        },
        "fleet.layout.clusters: cluster counts must sum to fleet.count (4), got 2",
    ),
    (
        {"fleet": {"count": 4, "layout": {"kind": "poses", "poses": [[0, 0, 0]]}}},
        "fleet.layout.poses: must have fleet.count (4) poses, got 1",
    ),
]


@pytest.mark.parametrize(("top", "line"), RULES, ids=[line.split(":")[0] for _, line in RULES])
def test_each_cross_field_rule_gives_exactly_its_line(top: dict[str, Any], line: str) -> None:
    assert problems(base(**top)) == [line]


def test_valid_boundaries_of_the_rules() -> None:
    mission_from_data(
        base(
            spacing={"r": 4, "eps": 3.99, "social_range": 4, "comm_range": 4},
            guidance={"sensing_range": 6, "evasion_speed": 2.5},
            predators={"r_down": 5.99},
            control={"eta": 0.051, "A_c": [[-1e-6, 5], [0, -2]]},
            dt=0.5,
            duration=0.5,
        )
    )


def test_null_evasion_speed_is_not_reported_twice() -> None:
    fleet = {**base()["fleet"], "v_max": 3}
    assert problems(base(fleet=fleet)) == ["fleet.v_max: must be <= fleet.speed_max (2.5), got 3.0"]


def test_predators_may_start_inside_the_no_go_zone() -> None:
    m = mission_from_data(base(predators={"agents": [{"position": [60, 65]}]}))
    assert np.hypot(*(predator_poses(m)[0, :2] - target_pose(m)[:2])) < m.target.r_ft


def test_every_broken_rule_is_reported() -> None:
    data = base(
        dt=0.5,
        duration=0.25,
        guidance={"evasion_speed": 3},
        control={"eta": 0.01},
        predators={"r_down": 7},
    )
    assert problems(data) == [
        "dt: must be <= duration (0.25), got 0.5",
        "guidance.evasion_speed: must be <= fleet.speed_max (2.5), got 3.0",
        "control.eta: must be > disturbance.bound (0.05) for Theorem 1, got 0.01",
        "predators.r_down: must be < guidance.r_p (6.0), got 7.0",
    ]


# --- structural problems: unknown keys, wrong types, bad enums, missing keys ------------------

STRUCTURE = [
    ({"spacing.colour": 1}, "spacing.colour: unknown key"),
    ({"colour": 1}, "colour: unknown key"),
    ({"fleet.layout.radius": 3}, "fleet.layout.radius: unknown key"),
    (
        {"predators.agents": [{"position": [0, 0], "speed": 1}]},
        "predators.agents[0].speed: unknown key",
    ),
    ({"fleet.count": -3}, "fleet.count: must be >= 1, got -3"),
    ({"fleet.count": 0}, "fleet.count: must be >= 1, got 0"),
    ({"fleet.count": 4.5}, "fleet.count: must be an integer, got 4.5"),
    ({"fleet.count": "4"}, "fleet.count: must be an integer, got '4'"),
    ({"fleet.count": ...}, "fleet: required key 'count' is missing"),
    ({"fleet": ...}, "mission: required key 'fleet' is missing"),
    ({"name": ...}, "mission: required key 'name' is missing"),
    (
        {"fleet.layout.kind": "hex"},
        "fleet.layout.kind: must be one of 'grid', 'clusters', 'poses', got 'hex'",
    ),
    ({"fleet.layout.kind": ...}, "fleet.layout: required key 'kind' is missing"),
    ({"fleet.layout.spacing": 0}, "fleet.layout.spacing: must be > 0.0, got 0"),
    ({"fleet.layout.spacing": ...}, "fleet.layout: required key 'spacing' is missing"),
    ({"fleet.layout.center": [0]}, "fleet.layout.center: item [1] is missing"),
    ({"fleet.layout.center": [0, 0, 0]}, "fleet.layout.center: must have at most 2 items, got 3"),
    ({"fleet.layout.center": "origin"}, "fleet.layout.center: must be an array, got 'origin'"),
    ({"fleet.layout.jitter": -1}, "fleet.layout.jitter: must be >= 0.0, got -1"),
    ({"fleet.layout": "grid"}, "fleet.layout: must be an object, got 'grid'"),
    ({"spacing.r": "four"}, "spacing.r: must be a number, got 'four'"),
    ({"spacing.r": "4"}, "spacing.r: must be a number, got '4'"),
    ({"spacing.r": True}, "spacing.r: must be a number, got true"),
    ({"spacing.r": None}, "spacing.r: must be a number, got null"),
    ({"spacing.social_range": -1}, "spacing.social_range: must be > 0.0, got -1"),
    ({"spacing": 4}, "spacing: must be an object, got 4"),
    ({"guidance.lam": 1.5}, "guidance.lam: must be <= 1.0, got 1.5"),
    ({"guidance.evasion_angle_deg": 0}, "guidance.evasion_angle_deg: must be > 0.0, got 0"),
    ({"guidance.evasion_angle_deg": 91}, "guidance.evasion_angle_deg: must be <= 90.0, got 91"),
    (
        {"guidance.evasion_planner": "zigzag"},
        "guidance.evasion_planner: must be one of 'line', 'radial', got 'zigzag'",
    ),
    ({"control.guard_deg": 90}, "control.guard_deg: must be < 90.0, got 90"),
    ({"control.A_c": [[1, 0]]}, "control.A_c: item [1] is missing"),
    ({"target.mobile": "yes"}, "target.mobile: must be true or false, got 'yes'"),
    ({"target.mobile": 1}, "target.mobile: must be true or false, got 1"),
    ({"predators.agents": [{}]}, "predators.agents[0]: required key 'position' is missing"),
    (
        {"predators.agents": [{"position": [0, 0], "v_max": 0}]},
        "predators.agents[0].v_max: must be > 0.0, got 0",
    ),
    ({"origin.lat": 91}, "origin.lat: must be <= 90.0, got 91"),
    ({"seed": -1}, "seed: must be >= 0, got -1"),
    ({"dt": 2}, "dt: must be <= 0.5, got 2"),
    ({"dt": 1e-9}, "dt: must be >= 0.01, got 1e-09"),
    ({"name": ""}, "name: must have at least 1 character, got ''"),
    ({"name": "a b"}, "name: must match the pattern '^[A-Za-z0-9._-]+$', got 'a b'"),
    ({"description": 3}, "description: must be a string, got 3"),
]


@pytest.mark.parametrize(("patch", "line"), STRUCTURE, ids=[line for _, line in STRUCTURE])
def test_structural_problem_line(patch: dict[str, Any], line: str) -> None:
    assert problems(patched(patch)) == [line]


def test_not_an_object() -> None:
    assert problems([1, 2]) == ["mission: must be an object, got [1, 2]"]


def test_errors_inside_a_layout_kind_do_not_show_the_tag() -> None:
    layout = {"kind": "clusters", "clusters": [{"count": 0, "center": [0, 0], "spacing": 1}]}
    assert problems(base(fleet={"count": 4, "layout": layout})) == [
        "fleet.layout.clusters[0].count: must be >= 1, got 0"
    ]
    poses: dict[str, Any] = {"kind": "poses", "poses": [[0, 0, "north"]]}
    assert problems(base(fleet={"count": 1, "layout": poses})) == [
        "fleet.layout.poses[0][2]: must be a number, got 'north'"
    ]


def test_every_problem_of_a_multi_error_file_is_reported() -> None:
    data = {
        "name": "bad name!",
        "fleet": {"count": -3, "layout": {"kind": "hex"}, "v_max": 0},
        "spacing": {"eps": 5},
        "guidance": {"colour": "red", "evasion_planner": "zigzag"},
        "control": {"A_c": [[0.5, 0], [0, -1]]},
        "predators": {"agents": [{"position": [0, "y"]}]},
    }
    assert problems(data) == [
        "name: must match the pattern '^[A-Za-z0-9._-]+$', got 'bad name!'",
        "fleet.count: must be >= 1, got -3",
        "fleet.layout.kind: must be one of 'grid', 'clusters', 'poses', got 'hex'",
        "fleet.v_max: must be > 0.0, got 0",
        "spacing.eps: must be < spacing.r (4.0), got 5.0",
        "guidance.evasion_planner: must be one of 'line', 'radial', got 'zigzag'",
        "guidance.colour: unknown key",
        "control.A_c: must be Hurwitz (eigenvalues with negative real part), "
        "got eigenvalues [0.5, -1.0]",
        "predators.agents[0].position[1]: must be a number, got 'y'",
    ]


def test_a_sections_rules_wait_for_its_structure() -> None:
    # pydantic runs a model's validators only once its fields are valid: the eps rule is not
    # reported while spacing has an unknown key, nor the cross-section rules while any section
    # is broken. Fixing the reported lines then reveals the rest.
    data = base(spacing={"colour": "red", "eps": 5}, predators={"r_down": 7})
    assert problems(data) == ["spacing.colour: unknown key"]
    del data["spacing"]["colour"]
    assert problems(data) == ["spacing.eps: must be < spacing.r (4.0), got 5.0"]
    data["spacing"]["eps"] = 0.5
    assert problems(data) == ["predators.r_down: must be < guidance.r_p (6.0), got 7.0"]


@given(st.integers(max_value=0))
def test_any_non_positive_count_names_its_value(n: int) -> None:
    assert problems(patched({"fleet.count": n})) == [f"fleet.count: must be >= 1, got {n}"]


KINDS = st.text(st.characters(codec="ascii", categories=["L", "N", "P", "Zs"]), max_size=20)


@given(KINDS.filter(lambda s: s not in ("grid", "clusters", "poses")))
def test_any_unknown_layout_kind_names_its_value(kind: str) -> None:
    assert problems(patched({"fleet.layout.kind": kind})) == [
        f"fleet.layout.kind: must be one of 'grid', 'clusters', 'poses', got {kind!r}"
    ]


def test_an_integer_is_a_valid_float_and_infinities_are_not() -> None:
    assert mission_from_data(patched({"spacing.r": 5})).spacing.r == 5.0
    [line] = problems(patched({"duration": math.inf}))
    assert line.startswith("<data>: not representable as JSON: ")
    with pytest.raises(MissionError) as info:
        parse_mission(json.dumps(patched({"duration": math.inf})))
    assert info.value.problems == ["duration: must be a finite number, got inf"]


def test_long_values_are_cut_short() -> None:
    [line] = problems(patched({"fleet.layout.kind": "x" * 500}))
    assert (
        line == f"fleet.layout.kind: must be one of 'grid', 'clusters', 'poses', got '{'x' * 56}..."
    )


def test_format_path() -> None:
    assert format_path(("predators", "agents", 0, "v_max")) == "predators.agents[0].v_max"
    assert format_path(("fleet", "layout", "poses", 2, 1)) == "fleet.layout.poses[2][1]"
    assert format_path(()) == "mission"


# --- reading text and files ------------------------------------------------------------------


def test_invalid_json_names_the_source_line_and_column() -> None:
    with pytest.raises(MissionError) as info:
        parse_mission('{\n  "name": ,\n}', "m.json")
    assert info.value.problems == ["m.json: not valid JSON: Expecting value (line 2, column 11)"]
    assert info.value.source == "m.json"


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.json"
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert info.value.problems == [f"{path}: cannot read: No such file or directory"]


def test_not_utf8_file(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    path.write_bytes(b'{"name": "\xff"}')
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert info.value.problems == [f"{path}: not UTF-8 text: invalid start byte at byte 10"]


def test_file_with_byte_order_mark(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    path.write_text(json.dumps(base()), encoding="utf-8-sig")
    assert load_mission(path).name == "t"


def test_error_tree_and_message() -> None:
    assert issubclass(MissionError, SwarmdError)
    assert issubclass(LinkError, SwarmdError)
    assert issubclass(ConfigError, SwarmdError)
    error = MissionError(["a: x", "b: y"], "m.json")
    assert str(error) == "invalid mission m.json: 2 problems\n  a: x\n  b: y"
    assert error.problems == ["a: x", "b: y"]


# --- layouts ---------------------------------------------------------------------------------


def _neighbour_gaps(points: FloatArray) -> FloatArray:
    """Distance from each point to its nearest other point."""
    d: FloatArray = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    gaps: FloatArray = d.min(axis=1)
    return gaps


@given(
    count=st.integers(1, 150),
    spacing=st.floats(0.1, 20),
    cx=st.floats(-1e3, 1e3),
    cy=st.floats(-1e3, 1e3),
)
def test_grid_has_count_points_centred_at_spacing(
    count: int, spacing: float, cx: float, cy: float
) -> None:
    points = grid_positions(count, (cx, cy), spacing)
    assert points.shape == (count, 2)
    np.testing.assert_allclose(points.mean(axis=0), [cx, cy], atol=1e-9 * (1 + abs(cx) + abs(cy)))
    columns = math.ceil(math.sqrt(count))
    rows = math.ceil(count / columns)
    assert rows <= columns
    if count > 1:
        np.testing.assert_allclose(_neighbour_gaps(points), spacing, rtol=1e-9, atol=1e-9)
    # row-major: the first `columns` points share y and step by `spacing` in x
    first = points[: min(count, columns)]
    np.testing.assert_allclose(first[:, 1], first[0, 1])
    np.testing.assert_allclose(np.diff(first[:, 0]), spacing, rtol=1e-9)


def test_grid_shape_for_25_is_5_by_5() -> None:
    points = grid_positions(25, (10, 10), 4)
    assert len(set(np.round(points[:, 0], 9))) == 5
    assert len(set(np.round(points[:, 1], 9))) == 5
    np.testing.assert_allclose(points.min(axis=0), [2, 2])
    np.testing.assert_allclose(points.max(axis=0), [18, 18])


@given(
    st.lists(
        st.tuples(st.integers(1, 20), st.floats(-100, 100), st.floats(0.5, 5)),
        min_size=1,
        max_size=4,
    )
)
def test_clusters_are_centred_on_their_centers(groups: list[tuple[int, float, float]]) -> None:
    clusters = [(count, (x, -x), spacing) for count, x, spacing in groups]
    poses = cluster_poses(clusters, 0.3)
    assert poses.shape == (sum(c for c, _, _ in clusters), 3)
    np.testing.assert_allclose(poses[:, 2], 0.3)
    start = 0
    for count, center, _ in clusters:
        np.testing.assert_allclose(poses[start : start + count, :2].mean(axis=0), center, atol=1e-9)
        start += count


def test_fleet_poses_of_a_clusters_mission() -> None:
    m = load_mission(MISSIONS / "fig13-two-clusters.json")
    poses = fleet_poses(m)
    np.testing.assert_allclose(poses[:13, :2].mean(axis=0), [5, 25], atol=1e-9)
    np.testing.assert_allclose(poses[13:, :2].mean(axis=0), [25, 5], atol=1e-9)
    np.testing.assert_allclose(poses[:, 2], math.radians(45))


@given(seed=st.integers(0, 2**32), amount=st.floats(0.01, 3))
def test_jitter_is_seeded_and_bounded(seed: int, amount: float) -> None:
    layout = {"kind": "grid", "center": [0, 0], "spacing": 4, "jitter": amount}
    m = mission_from_data(base(seed=seed, fleet={"count": 9, "layout": layout}))
    a, b = fleet_poses(m), fleet_poses(m)
    np.testing.assert_array_equal(a, b)
    plain = grid_positions(9, (0, 0), 4)
    offsets = a[:, :2] - plain
    assert np.all(np.abs(offsets) <= amount + 1e-12)
    np.testing.assert_allclose(a[:, 2], math.radians(45))


def test_jitter_differs_with_the_seed_and_matches_default_rng() -> None:
    layout = {"kind": "grid", "center": [0, 0], "spacing": 4, "jitter": 1.0}
    one = fleet_poses(mission_from_data(base(seed=1, fleet={"count": 9, "layout": layout})))
    two = fleet_poses(mission_from_data(base(seed=2, fleet={"count": 9, "layout": layout})))
    assert not np.allclose(one, two)
    expected = jitter(
        np.hstack((grid_positions(9, (0, 0), 4), np.zeros((9, 1)))), 1.0, np.random.default_rng(1)
    )
    np.testing.assert_allclose(one[:, :2], expected[:, :2])


@given(
    st.lists(
        st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-720, 720)),
        min_size=1,
        max_size=10,
    )
)
def test_poses_pass_through_with_degrees_converted(rows: list[tuple[float, float, float]]) -> None:
    fleet = {"count": len(rows), "layout": {"kind": "poses", "poses": [list(r) for r in rows]}}
    poses = fleet_poses(mission_from_data(base(fleet=fleet)))
    expected = np.array(rows, dtype=np.float64)
    np.testing.assert_array_equal(poses[:, :2], expected[:, :2])
    np.testing.assert_allclose(poses[:, 2], np.radians(expected[:, 2]))


# --- conversion ------------------------------------------------------------------------------


def test_convert_gives_radians_and_resolved_defaults() -> None:
    m = mission_from_data(base())
    p = world_params(m)
    assert p.spacing.social_range == 4.5
    assert p.spacing.comm_range == 8.0
    assert p.spacing.reunion_range == math.inf
    assert p.spacing.min_samples == 1
    assert p.fleet.sensing_range == m.resolved_sensing_range == 12.5  # 2 r_p + 2 dt speed_max
    assert p.fleet.evasion_speed == 2.0
    assert p.fleet.pursuit_radius == 12.0
    assert p.fleet.arrival_radius == 20.0
    assert p.spacing.cohesion == 0.5
    assert p.predators.territory == math.inf
    assert p.fleet.r_down == 1.0
    assert p.fleet.line_escape is True  # evasion_planner "line"
    assert p.target.r_tp == 12.0
    assert p.predators.r_ft == 12.0
    assert math.isclose(p.fleet.evasion_angle, math.pi / 4)
    assert math.isclose(p.fleet.yaw_rate_max, math.pi / 2)
    assert math.isclose(p.target.yaw_rate_max, math.pi / 2)
    assert math.isclose(p.predators.yaw_rate_max, math.radians(120))
    assert math.isclose(p.control.cos_min, math.cos(math.radians(8)))
    assert p.control.A_c.dtype == np.float64
    np.testing.assert_array_equal(p.control.A_c, [[-0.8, 0.0], [0.0, -0.8]])
    assert p.predators.v_max.shape == (0,)
    assert p.predators.v_max.dtype == np.float64


def test_prey_choice_reaches_the_predators_law() -> None:
    """predators.prey_choice: the paper's nearest prey by default, or Section VIII's priority."""
    assert world_params(mission_from_data(base())).predators.prey_to_target is False
    chosen = mission_from_data(base(predators={"prey_choice": "closest_to_target"}))
    assert chosen.predators.prey_choice == "closest_to_target"
    assert world_params(chosen).predators.prey_to_target is True
    bad = problems(base(predators={"prey_choice": "fattest"}))
    assert len(bad) == 1
    assert bad[0].startswith("predators.prey_choice:")


def test_convert_keeps_explicit_values() -> None:
    m = mission_from_data(
        base(
            spacing={
                "r": 3,
                "eps": 0.5,
                "social_range": 4.5,
                "comm_range": 7.5,
                "reunion_range": 30,
            },
            guidance={
                "sensing_range": 20,
                "evasion_speed": 1.5,
                "pursuit_radius": 9,
                "arrival_radius": 2,
                "evasion_angle_deg": 30,
                "evasion_planner": "radial",
            },
            target={"r_ft": 10, "r_tp": 7, "mobile": True, "position": [1, 2], "heading_deg": 90},
            control={"A_c": [[-1, 0.5], [0, -2]], "guard_deg": 60},
            predators={
                "agents": [
                    {"position": [5, 6], "heading_deg": 180, "v_max": 2.2},
                    {"position": [7, 8], "v_max": 3},
                ]
            },
        )
    )
    p = world_params(m)
    assert (p.spacing.social_range, p.spacing.comm_range, p.spacing.reunion_range) == (4.5, 7.5, 30)
    assert (p.fleet.sensing_range, p.fleet.evasion_speed) == (20, 1.5)
    assert (p.fleet.pursuit_radius, p.fleet.arrival_radius) == (9, 2)
    assert math.isclose(p.fleet.evasion_angle, math.pi / 6)
    assert p.fleet.line_escape is False  # evasion_planner "radial"
    assert (p.target.r_tp, p.target.mobile, p.predators.r_ft) == (7, True, 10)
    np.testing.assert_array_equal(p.control.A_c, [[-1, 0.5], [0, -2]])
    assert math.isclose(p.control.cos_min, 0.5)
    np.testing.assert_array_equal(p.predators.v_max, [2.2, 3.0])
    np.testing.assert_allclose(predator_poses(m), [[5.0, 6.0, math.pi], [7.0, 8.0, 0.0]])
    np.testing.assert_allclose(target_pose(m), [1, 2, math.pi / 2])


def test_conversion_does_not_share_state_with_the_mission() -> None:
    m = mission_from_data(base())
    p = world_params(m)
    p.control.A_c[0, 0] = 99.0
    assert world_params(m).control.A_c[0, 0] == -0.8
    assert m.control.A_c[0][0] == -0.8


def test_mission_from_data_does_not_touch_its_input() -> None:
    data = base()
    before = copy.deepcopy(data)
    mission_from_data(data)
    assert data == before
