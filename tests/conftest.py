"""Test-wide settings and shared fixtures. Under CI (CI=true) hypothesis runs derandomized, so a
CI run is repeatable and cannot fail on an example no earlier run drew; locally it keeps
exploring new examples (and replays the failures it has found from its database)."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

from swarmd import cache

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI") == "true":
    settings.load_profile("ci")

cache.enable()  # the compiled laws, as every swarmd program sets them up: compiled once


LONG_MARKERS = ("random_long", "fuzz")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The long runs (`random_long`: many random missions; `fuzz`: long hypothesis runs of the
    inbound paths, each with a short twin in the default run) only when a -m expression names
    them, so that the default run (and CI's) stays short whatever else -m selects."""
    named = config.option.markexpr or ""
    unnamed = [m for m in LONG_MARKERS if m not in named]
    long = [item for item in items if any(item.get_closest_marker(m) for m in unnamed)]
    if long:
        config.hook.pytest_deselected(items=long)
        drop = {id(item) for item in long}
        items[:] = [item for item in items if id(item) not in drop]


# docker-compose.yml as Compose reads it, shared by tests/unit/test_compose.py and
# tests/integration/test_compose_services.py: variables interpolated as the Compose
# Specification says, and each service's argv as Docker runs it (entrypoint + command, with the
# Dockerfile's ENTRYPOINT and CMD for the services built from it).

ROOT = Path(__file__).resolve().parents[1]

_INTERPOLATION = re.compile(
    r"\$(?:(?P<escaped>\$)"
    r"|\{(?P<braced>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:?[-?+])(?P<arg>[^}]*))?\}"
    r"|(?P<named>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<invalid>))"
)


@dataclass(frozen=True)
class Variable:
    """One `${NAME...}` of the compose file: `op` is ':-', '-', ':?', '?', ':+', '+' or ''."""

    name: str
    op: str
    arg: str


def _strings(value: Any) -> Iterator[str]:
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for item in value.values():
            yield from _strings(item)
    elif isinstance(value, list):
        for item in value:
            yield from _strings(item)


def interpolate(value: Any, env: Mapping[str, str]) -> Any:
    """`value` with every string interpolated from `env`; a missing required variable raises
    KeyError with its message, a malformed `$` ValueError."""
    if isinstance(value, dict):
        return {key: interpolate(item, env) for key, item in value.items()}
    if isinstance(value, list):
        return [interpolate(item, env) for item in value]
    if not isinstance(value, str):
        return value

    def substitute(match: re.Match[str]) -> str:
        if match["escaped"]:
            return "$"
        if match["invalid"] is not None:
            raise ValueError(f"a '$' that is no variable in {value!r}")
        name = match["braced"] or match["named"]
        op, arg = match["op"] or "", match["arg"] or ""
        given = env.get(name)
        missing = given is None or (not given and op.startswith(":"))
        if op.endswith("-"):
            return arg if missing else str(given)
        if op.endswith("?"):
            if missing:
                raise KeyError(f"{name}: {arg}")
            return str(given)
        if op.endswith("+"):
            return "" if missing else arg
        return given or ""

    return _INTERPOLATION.sub(substitute, value)


@dataclass(frozen=True)
class Compose:
    """docker-compose.yml (YAML merge keys applied, not interpolated) and the Dockerfile."""

    root: Path
    doc: dict[str, Any]
    dockerfile: list[tuple[str, str]]  # (INSTRUCTION, arguments), lines joined, spaces single

    @classmethod
    def load(cls, root: Path) -> Compose:
        import yaml  # noqa: PLC0415 (here, so that a venv without it fails only these tests)

        doc = yaml.safe_load((root / "docker-compose.yml").read_text())
        text = (root / "Dockerfile").read_text().replace("\\\n", " ")
        lines = [line.strip() for line in text.splitlines()]
        instructions = [
            (word.upper(), " ".join(rest.split()))
            for word, _, rest in (line.partition(" ") for line in lines)
            if word and not word.startswith("#")
        ]
        return cls(root, doc, instructions)

    def variables(self) -> list[Variable]:
        """Every `${NAME...}` and `$NAME` in the file, in order ($$ is a literal $)."""
        found = []
        for text in _strings(self.doc):
            for match in _INTERPOLATION.finditer(text):
                name = match["braced"] or match["named"]
                if name:
                    found.append(Variable(name, match["op"] or "", match["arg"] or ""))
        return found

    def passed_through(self) -> set[str]:
        """Environment entries without a value: taken from the shell or .env if set there."""
        names = set()
        for service in self.doc["services"].values():
            env = service.get("environment", {})
            if isinstance(env, dict):
                names |= {name for name, value in env.items() if value is None}
            else:
                names |= {entry for entry in env if "=" not in entry}
        return names

    def placeholders(self) -> dict[str, str]:
        """A made-up value for every required variable (`${NAME:?...}`)."""
        return {v.name: f"test-{v.name.lower()}" for v in self.variables() if "?" in v.op}

    def resolved(self, env: Mapping[str, str] | None = None) -> dict[str, Any]:
        """The file as `docker compose config` would see it with this environment (default:
        nothing set but the required variables)."""
        return interpolate(self.doc, self.placeholders() if env is None else env)

    def image_default(self, instruction: str) -> list[str]:
        """The exec form of the Dockerfile's last ENTRYPOINT or CMD (the runtime stage's)."""
        values = [json.loads(rest) for word, rest in self.dockerfile if word == instruction]
        return list(values[-1]) if values else []

    def argv(self, resolved: dict[str, Any], service: str) -> list[str]:
        """What the service's container runs: its entrypoint, or the image's, then its command
        (an entrypoint of its own drops the image's CMD, as Docker does)."""
        spec = resolved["services"][service]
        built = {s.get("image") for s in resolved["services"].values() if "build" in s}
        ours = "build" in spec or spec.get("image") in built  # the project's image
        entrypoint = spec.get("entrypoint", self.image_default("ENTRYPOINT") if ours else None)
        default_cmd = self.image_default("CMD") if ours and "entrypoint" not in spec else []
        command = spec.get("command", default_cmd)
        if entrypoint is None:
            raise AssertionError(f"{service}: no entrypoint known for image {spec.get('image')}")
        for part in (entrypoint, command):
            assert isinstance(part, list), f"{service}: use the exec (list) form, got {part!r}"
        return [str(arg) for arg in [*entrypoint, *command]]


@pytest.fixture(scope="session")
def compose() -> Compose:
    """docker-compose.yml and the Dockerfile of the repository."""
    return Compose.load(ROOT)


# The daemon's seams, one fake each (tests/fakes.py): the in-memory MAVLink transport with a
# scripted PX4 fleet behind it, and the MQTT bridge recording what it would publish.


@pytest.fixture
def daemon_harness() -> type[Any]:
    """`daemon_harness(mission, **settings)`: a Daemon on a ScriptedFleet and a RecordingBridge,
    no socket, no broker (tests/fakes.py)."""
    from tests.fakes import Harness  # noqa: PLC0415 (the daemon's fakes, for its tests only)

    return Harness
