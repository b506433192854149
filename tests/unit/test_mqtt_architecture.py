"""aiomqtt has one door: only swarmd/mqtt/connection.py imports it (CONVENTIONS.md: resources
behind a facade), so the rest of swarmd speaks in LinkError and plain payloads."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOOR = ROOT / "swarmd" / "mqtt" / "connection.py"
WRAPPED = ("aiomqtt", "paho")


def imports(path: Path) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level:
            out.add(node.module or "")
    return out


def test_only_the_connection_module_imports_aiomqtt() -> None:
    importers = {
        path.relative_to(ROOT).as_posix()
        for package in ("swarmd", "sim_autopilot")
        for path in (ROOT / package).rglob("*.py")
        if any(name.split(".")[0] in WRAPPED for name in imports(path))
    }
    assert importers == {DOOR.relative_to(ROOT).as_posix()}


def test_the_mqtt_package_leaves_the_daemon_alone() -> None:
    """The daemon wires the bridge in, not the other way round: no cycle through swarmd.daemon."""
    for path in (ROOT / "swarmd" / "mqtt").rglob("*.py"):
        assert not any(name.startswith("swarmd.daemon") for name in imports(path)), path
