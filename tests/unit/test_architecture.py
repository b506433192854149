"""The shape of the house (CONVENTIONS.md), checked by walking every module's imports."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORE_ALLOWED = {
    "numpy", "numba", "scipy", "sklearn", "__future__", "dataclasses", "enum", "typing", "math",
    "functools", "collections",
}  # fmt: skip
IO_MODULES = {
    "socket", "asyncio", "time", "logging", "random", "datetime", "threading", "os", "sys",
    "pathlib", "io", "json", "subprocess", "pymavlink", "aiomqtt", "matplotlib", "tqdm",
}  # fmt: skip


def modules(package: str) -> dict[str, set[str]]:
    """Module name -> the absolute names it imports (relative imports resolved)."""
    out: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(parts)
        imported: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = parts[: len(parts) - node.level + (path.stem == "__init__")]
                    imported.add(".".join([*base, node.module or ""]).strip("."))
                else:
                    imported.add(node.module or "")
        out[name] = imported
    return out


def test_core_imports_only_numerics_and_itself() -> None:
    for name, imported in modules("swarmd/core").items():
        for dep in imported:
            top = dep.split(".")[0]
            assert dep.startswith("swarmd.core") or top in CORE_ALLOWED, (name, dep)
            assert top not in IO_MODULES, (name, dep)


def test_numba_is_reached_only_through_the_cores_one_switch() -> None:
    """Every compiled law goes through swarmd.core.jit.njit (one switch, one cache), so no law
    can be compiled by a second, differently configured decorator."""
    for package in ("swarmd", "sim_autopilot"):
        for name, imported in modules(package).items():
            if name != "swarmd.core.jit":
                assert not any(d.split(".")[0] == "numba" for d in imported), name


def test_the_rooms_import_one_way() -> None:
    """core <- record <- sim, and core <- daemon: the record (metrics, trajectory, outputs,
    figures) is shared by the simulator and the daemon and imports neither; the daemon never
    imports the offline simulator; nothing imports the command lines but the command lines,
    except their shared argparse types; the kernel twin is gone for good."""
    everything = {**modules("swarmd"), **modules("sim_autopilot")}
    assert not list((ROOT / "swarmd" / "kernel").glob("*.py"))
    for name, imported in everything.items():
        room = name.split(".")[1] if name.startswith("swarmd.") and "." in name else name
        tops = {".".join(d.split(".")[:2]) for d in imported if d.startswith("swarmd.")}
        if room == "record":
            assert tops <= {"swarmd.core", "swarmd.record"}, (name, tops)
        if room in ("daemon", "mqtt", "mission", "core", "record"):
            assert "swarmd.sim" not in tops, (name, tops)
        if room != "cli" and not name.startswith("swarmd.cli"):
            cli = {d for d in imported if d.startswith("swarmd.cli")}
            assert cli <= {"swarmd.cli.types"}, (name, cli)


def test_swarmd_never_imports_sim_autopilot() -> None:
    for name, imported in modules("swarmd").items():
        assert not any(d.split(".")[0] == "sim_autopilot" for d in imported), name


def test_no_import_cycles() -> None:
    graph = {**modules("swarmd"), **modules("sim_autopilot")}
    internal = {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for dep in internal[node]:
            # A package's __init__ re-exporting its own submodules is not a cycle.
            if node == dep.rsplit(".", 1)[0]:
                continue
            if state.get(dep) == 1:
                raise AssertionError(" -> ".join([*stack, node, dep]))
            if dep not in state:
                visit(dep, [*stack, node])
        state[node] = 2

    for module in internal:
        if module not in state:
            visit(module, [])


def test_the_console_is_a_view_the_daemon_never_imports() -> None:
    """The browser console (swarmd.web) is another view of what MQTT publishes: the daemon
    knows it only through swarmd.daemon.outlet, the command lines wire it in, and it never
    reaches into the offline simulator."""
    everything = {**modules("swarmd"), **modules("sim_autopilot")}
    for name, imported in everything.items():
        if any(d.startswith("swarmd.web") for d in imported):
            assert name.startswith(("swarmd.web", "swarmd.cli")), name
    for name, imported in modules("swarmd/web").items():
        assert not any(d.startswith("swarmd.sim") for d in imported), name
