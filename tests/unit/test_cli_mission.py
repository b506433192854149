"""``swarmd mission schema|validate`` and the sim-autopilot stub, run in-process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarmd.cli.main import COMMANDS, main
from swarmd.mission import load_mission, mission_json_schema

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
MISSION_FILES = sorted(MISSIONS.glob("*.json"))


def write(tmp_path: Path, data: object, name: str = "m.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
    return path


def minimal(**top: object) -> dict[str, object]:
    data: dict[str, object] = {
        "name": "tiny",
        "fleet": {"count": 1, "layout": {"kind": "poses", "poses": [[0, 0, 90]]}},
    }
    data.update(top)
    return data


@pytest.mark.parametrize("path", MISSION_FILES, ids=lambda p: p.stem)
def test_validate_shipped_missions(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "validate", str(path)]) == 0
    out, err = capsys.readouterr()
    m = load_mission(path)
    assert out == f"ok: {m.name} ({m.fleet.count} UAVs, {len(m.predators.agents)} predators)\n"
    assert err == ""


def test_validate_fig10(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "validate", str(MISSIONS / "fig10-formation.json")]) == 0
    assert capsys.readouterr().out == "ok: fig10-formation (25 UAVs, 2 predators)\n"


def test_validate_says_one_uav_and_one_predator(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, minimal(predators={"agents": [{"position": [9, 9]}]}))
    assert main(["mission", "validate", str(path)]) == 0
    assert capsys.readouterr().out == "ok: tiny (1 UAV, 1 predator)\n"


def test_validate_bad_file_prints_every_problem(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = minimal(
        fleet={"count": -3, "layout": {"kind": "hex"}},
        spacing={"eps": 5},
        predators={"agents": [], "colour": "red"},
    )
    assert main(["mission", "validate", str(write(tmp_path, data))]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.splitlines() == [
        "fleet.count: must be >= 1, got -3",
        "fleet.layout.kind: must be one of 'grid', 'clusters', 'poses', got 'hex'",
        "spacing.eps: must be < spacing.r (4.0), got 5.0",
        "predators.colour: unknown key",
    ]


def test_validate_cross_field_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, minimal(control={"A_c": [[0.5, 0], [0, -1]]}))
    assert main(["mission", "validate", str(path)]) == 2
    assert capsys.readouterr().err == (
        "control.A_c: must be Hurwitz (eigenvalues with negative real part), "
        "got eigenvalues [0.5, -1.0]\n"
    )


def test_validate_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "absent.json"
    assert main(["mission", "validate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"{path}: cannot read: No such file or directory\n"


def test_validate_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "validate", str(tmp_path)]) == 2
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith(f"{tmp_path}: cannot read: ")


def test_validate_invalid_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, '{\n  "name": "x",\n  "fleet": {"count": 4,}\n}\n')
    assert main(["mission", "validate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == (
        f"{path}: not valid JSON: Expecting property name enclosed in double quotes "
        "(line 3, column 24)\n"
    )


def test_validate_empty_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "")
    assert main(["mission", "validate", str(path)]) == 2
    assert (
        capsys.readouterr().err == f"{path}: not valid JSON: Expecting value (line 1, column 1)\n"
    )


def test_validate_needs_a_file(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "validate"]) == 2
    assert "FILE" in capsys.readouterr().err


def test_schema_prints_the_mission_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "schema"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    schema = json.loads(out)
    assert schema == mission_json_schema()
    assert out.startswith('{\n  "$schema"')  # indent 2
    assert "fleet" in schema["properties"]


def test_no_command_or_action_prints_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "mission" in capsys.readouterr().err
    assert main(["mission"]) == 2
    err = capsys.readouterr().err
    assert "schema" in err
    assert "validate" in err


def test_unknown_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fly"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_help_and_version_exit_zero(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    assert "mission" in capsys.readouterr().out
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("swarmd ")


def test_commands_are_a_registry() -> None:
    assert "mission" in COMMANDS
