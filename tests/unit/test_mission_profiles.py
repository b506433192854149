"""The mission profiles: "paper" fills every unset field it governs with the paper's value, a
field set in the file wins, "tuned" changes nothing, and the core receives the paper's laws."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from swarmd.cli.main import main
from swarmd.errors import MissionError
from swarmd.mission import Mission, mission_from_data, world_params
from swarmd.mission.model import Fleet, Spacing
from swarmd.mission.profiles import COMM_RANGE, PAPER, profile_lines, under_profile

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def tiny(**extra: Any) -> dict[str, Any]:
    """A small valid mission as file data."""
    return {
        "name": "tiny",
        "fleet": {"count": 4, "layout": {"kind": "grid", "center": [0.0, 0.0], "spacing": 4.0}},
        "predators": {"agents": [{"position": [30.0, 30.0]}]},
        **extra,
    }


def value_at(m: Mission, path: tuple[str, ...]) -> Any:
    value: Any = m
    for key in path:
        value = getattr(value, key)
    return value


def paper_value(m: Mission, reading_value: Any) -> Any:
    return m.spacing.resolved_comm_range if reading_value == COMM_RANGE else reading_value


def test_the_paper_profile_gives_the_papers_value_for_every_field_it_governs() -> None:
    tuned = mission_from_data(tiny())
    paper = mission_from_data(tiny(profile="paper"))
    differ = 0
    for reading in PAPER:
        assert value_at(paper, reading.path) == paper_value(paper, reading.value), reading.path
        differ += value_at(tuned, reading.path) != value_at(paper, reading.path)
    # Most of the paper's values are not the tuned defaults (else the profile would be idle).
    assert differ >= 9
    # Fields the profile does not govern keep the tuned defaults.
    assert paper.guidance.alpha == tuned.guidance.alpha
    assert paper.spacing.r == tuned.spacing.r
    assert paper.control.k1 == tuned.control.k1


def test_the_core_receives_the_papers_laws() -> None:
    prm = world_params(mission_from_data(tiny(profile="paper")))
    assert prm.spacing.cohesion == 1.0
    assert prm.spacing.social_range == prm.spacing.comm_range
    assert prm.control.cos_min == pytest.approx(math.cos(math.radians(84.0)))
    assert prm.control.cos_min**2 >= 0.01  # det G = cos^2 th~ kept >= 0.01
    assert prm.control.leash == math.inf
    assert prm.control.boundary_layer == 0.001
    assert prm.fleet.line_escape
    assert prm.fleet.printed_side
    assert prm.fleet.evasion_speed == 1.0  # eq. (19): lambda(n) = n dt
    assert prm.predators.guard == 0.0
    assert prm.predators.territory == math.inf
    assert prm.target.gain == 1.0
    tuned = world_params(mission_from_data(tiny()))
    assert not tuned.fleet.printed_side
    assert tuned.spacing.cohesion == 0.5


@pytest.mark.parametrize("reading", PAPER, ids=lambda r: ".".join(r.path))
def test_a_field_set_in_the_file_wins_over_the_profile(reading: Any) -> None:
    """Every governed field, set in the file to a value that is neither the paper's nor the
    tuned default, keeps the file's value under the paper profile."""
    explicit: dict[tuple[str, ...], Any] = {
        ("spacing", "cohesion"): 0.7,
        ("spacing", "social_range"): 4.25,
        ("control", "guard_deg"): 30.0,
        ("control", "boundary_layer"): 0.2,
        ("control", "leash"): 3.0,
        ("guidance", "evasion_planner"): "radial",
        ("guidance", "evasion_speed"): 1.5,
        ("guidance", "evasion_side"): "away",
        ("predators", "guard"): 2.5,
        ("predators", "territory"): 25.0,
        ("target", "gain"): 0.3,
        ("duration",): 120.0,
    }
    assert set(explicit) == {r.path for r in PAPER}
    value = explicit[reading.path]
    data = tiny(profile="paper")
    *parents, name = reading.path
    where = data
    for key in parents:
        where = where.setdefault(key, {})
    where[name] = value
    m = mission_from_data(data)
    assert value_at(m, reading.path) == value
    dotted = ".".join(reading.path)
    assert any(line.startswith(f"{dotted} = ") and "(file;" in line for line in profile_lines(m))
    # The other fields still take the paper's values.
    for other in PAPER:
        if other.path != reading.path:
            assert value_at(m, other.path) == paper_value(m, other.value), other.path


def test_python_construction_applies_the_profile_like_a_file() -> None:
    fleet = Fleet(count=2, layout={"kind": "grid", "center": (0.0, 0.0), "spacing": 4.0})
    m = Mission(name="py", profile="paper", fleet=fleet, spacing=Spacing(r=3.0, cohesion=0.7))
    assert m.spacing.cohesion == 0.7  # explicit
    assert m.spacing.social_range == 6.0  # the communication range, 2 r
    assert m.control.guard_deg == 84.0
    assert Mission.model_validate(m.model_dump()) == m


def test_the_tuned_profile_is_the_schemas_defaults() -> None:
    assert mission_from_data(tiny(profile="tuned")) == mission_from_data(tiny())
    assert profile_lines(mission_from_data(tiny())) == []


def test_an_unknown_profile_is_an_error_naming_the_field() -> None:
    with pytest.raises(MissionError) as info:
        mission_from_data(tiny(profile="literal"))
    assert any(p.startswith("profile:") for p in info.value.problems)


def test_under_profile_drops_the_files_values_so_the_profile_is_flown() -> None:
    with (MISSIONS / "attack.json").open() as fh:
        data = json.load(fh)
    kept = mission_from_data({**data, "profile": "paper"})
    assert kept.duration == 300.0  # the file wins
    assert kept.predators.territory == 18.0
    flown = mission_from_data(under_profile(data, "paper"))
    for reading in PAPER:
        assert value_at(flown, reading.path) == paper_value(flown, reading.value), reading.path
    assert flown.predators.agents == kept.predators.agents
    assert data["duration"] == 300.0  # the caller's data is left as it was


def test_validate_prints_what_the_profile_set_and_what_the_file_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "m.json"
    path.write_text(json.dumps(tiny(profile="paper", duration=50.0)))
    assert main(["mission", "validate", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "ok: tiny (4 UAVs, 1 predator)"
    assert out[1] == "profile paper:"
    assert "  spacing.cohesion = 1.0 (paper; tuned: 0.5)" in out
    assert "  duration = 50.0 (file; paper: 200.0)" in out
