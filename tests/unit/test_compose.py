"""docker-compose.yml, the Dockerfile and deploy/mosquitto/ checked without Docker: the compose
file against the Compose Specification's JSON Schema, every service's command against the real
command lines, and the ports, hosts, paths, users and variables the services share against each
other. tests/integration/test_compose_services.py runs the same commands."""

from __future__ import annotations

import argparse
import importlib
import json
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest
import yaml
from jsonschema import Draft201909Validator

from swarmd.mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = ROOT / "tests" / "data" / "compose-spec.json"
MOSQUITTO = ROOT / "deploy" / "mosquitto"
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SCRIPTS: dict[str, str] = PYPROJECT["project"]["scripts"]  # console script -> module:function

Compose = Any  # the `compose` fixture of tests/conftest.py


# --- helpers -------------------------------------------------------------------------------


def _parser(script: str) -> argparse.ArgumentParser:
    """The argparse parser behind a console script ('swarmd.cli.main:main' -> that module's)."""
    module, _, _ = SCRIPTS[script].partition(":")
    parser: argparse.ArgumentParser = importlib.import_module(module).build_parser()
    return parser


def _parse(argv: list[str], capsys: pytest.CaptureFixture[str]) -> argparse.Namespace:
    """argv as the container's console script parses it; a usage error fails with its text."""
    try:
        return _parser(argv[0]).parse_args(argv[1:])
    except SystemExit:
        raise AssertionError(f"{argv} does not parse:\n{capsys.readouterr().err}") from None


def _published(entry: str) -> tuple[str, str, int, str]:
    """Short ports syntax '[IP:]HOST:CONTAINER[/PROTOCOL]' -> (ip, host port, container port,
    protocol)."""
    spec, _, protocol = entry.partition("/")
    parts = spec.split(":")
    ip = parts[0] if len(parts) == 3 else ""
    return ip, parts[-2], int(parts[-1]), protocol or "tcp"


def _exposed(service: dict[str, Any]) -> set[tuple[int, str]]:
    """(container port, protocol) of `expose` and of the published `ports`."""
    out = set()
    for entry in service.get("expose", []):
        port, _, protocol = str(entry).partition("/")
        out.add((int(port), protocol or "tcp"))
    for entry in service.get("ports", []):
        _, _, port, protocol = _published(entry)
        out.add((port, protocol))
    return out


def _mounts(service: dict[str, Any]) -> dict[str, str]:
    """Container path -> source (a named volume or a ./path), short syntax."""
    out = {}
    for entry in service.get("volumes", []):
        source, target, *_ = entry.split(":")
        out[target] = source
    return out


def _local(service: dict[str, Any], path: str) -> Path:
    """A container path under a bind mount of the repository, as a path in the repository."""
    for target, source in _mounts(service).items():
        if source.startswith(".") and (path == target or path.startswith(target + "/")):
            return ROOT / source / path[len(target) :].lstrip("/")
    raise AssertionError(f"{path} is under no bind mount of the repository")


def _mosquitto_conf() -> dict[str, list[str]]:
    conf: dict[str, list[str]] = {}
    for line in (MOSQUITTO / "mosquitto.conf").read_text().splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            key, _, value = line.strip().partition(" ")
            conf.setdefault(key, []).append(value.strip())
    return conf


def _acl() -> dict[str, set[tuple[str, str]]]:
    """User -> {(access, topic pattern)} of deploy/mosquitto/acl."""
    rules: dict[str, set[tuple[str, str]]] = {}
    user = None
    for line in (MOSQUITTO / "acl").read_text().splitlines():
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        if words[0] == "user":
            user = words[1]
            rules[user] = set()
        else:
            assert words[0] == "topic", line
            assert user is not None, line
            access, topic = (words[1], words[2]) if len(words) == 3 else ("readwrite", words[1])
            rules[user].add((access, topic))
    return rules


def _env_example() -> dict[str, tuple[str, bool]]:
    """Name -> (value, commented out) of every `NAME=value` or `# NAME=value` line."""
    out = {}
    for line in (ROOT / ".env.example").read_text().splitlines():
        match = re.fullmatch(r"(#\s*)?([A-Z][A-Z0-9_]*)=(.*)", line.strip())
        if match:
            out[match[2]] = (match[3], match[1] is not None)
    return out


def _runtime_stage(compose: Compose) -> list[tuple[str, str]]:
    """The Dockerfile's instructions from its last FROM on: the image that runs."""
    words = [word for word, _ in compose.dockerfile]
    last = len(words) - 1 - words[::-1].index("FROM")
    return list(compose.dockerfile[last:])


def _healthy_udp_port(service: dict[str, Any]) -> int:
    """The port a `grep ... /proc/net/udp` healthcheck looks for (hex in the kernel's table)."""
    test = service["healthcheck"]["test"]
    match = re.search(r" 00000000:([0-9A-F]{4}) ", " ".join(test))
    assert match, test
    return int(match[1], 16)


# --- the file itself -----------------------------------------------------------------------


def test_the_compose_file_follows_the_compose_specification(compose: Compose) -> None:
    schema = json.loads(SCHEMA.read_text())
    Draft201909Validator.check_schema(schema)
    validator = Draft201909Validator(schema)
    for doc in (compose.doc, compose.resolved()):  # as written, and once interpolated
        errors = [f"{e.json_path}: {e.message}" for e in validator.iter_errors(doc)]
        assert not errors, "\n".join(errors)


def test_the_schema_is_strict_enough_to_catch_a_typo(compose: Compose) -> None:
    validator = Draft201909Validator(json.loads(SCHEMA.read_text()))
    doc = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    doc["services"]["swarmd"]["depends_on"]["mosquitto"]["condition"] = "service_ready"
    doc["services"]["fleet"]["comand"] = doc["services"]["fleet"].pop("command")
    assert len(list(validator.iter_errors(doc))) == 2


def test_the_services_are_the_broker_the_fleet_and_swarmd(compose: Compose) -> None:
    services = compose.doc["services"]
    assert set(services) == {"mosquitto", "fleet", "swarmd"}
    assert services["mosquitto"]["image"] == "eclipse-mosquitto:2"


def test_the_project_image_is_built_once_and_run_by_both_services(compose: Compose) -> None:
    """One `build:` (two would build the same image twice); the other service runs that image
    and never pulls it (there is none to pull)."""
    for doc in (compose.doc, compose.resolved()):
        services = doc["services"]
        assert [name for name, spec in services.items() if "build" in spec] == ["swarmd"]
        assert services["swarmd"]["build"] == "."
        assert services["fleet"]["image"] == services["swarmd"]["image"]
        assert services["fleet"]["pull_policy"] == "never"


def test_every_dependency_exists_and_health_conditions_have_a_healthcheck(
    compose: Compose,
) -> None:
    services = compose.doc["services"]
    assert services["swarmd"]["depends_on"] == {
        "mosquitto": {"condition": "service_healthy"},
        "fleet": {"condition": "service_started"},
    }
    assert "depends_on" not in services["fleet"]
    for spec in services.values():
        for name, dependency in spec.get("depends_on", {}).items():
            assert name in services
            if dependency["condition"] == "service_healthy":
                assert "test" in services[name]["healthcheck"], name


def _stop_order(services: dict[str, Any]) -> list[str]:
    """The order `docker compose down` stops the services in: a service before every service
    it depends on (reverse dependency order), ties by name."""
    left = dict(services)
    order: list[str] = []
    while left:
        needed = {d for spec in left.values() for d in spec.get("depends_on", {})}
        ready = sorted(name for name in left if name not in needed)
        assert ready, f"a dependency cycle among {sorted(left)}"
        order += ready
        for name in ready:
            del left[name]
    return order


def _seconds(duration: str) -> float:
    """A compose duration ('1m30s', '45s', '500ms') in seconds."""
    units = {"h": 3600.0, "m": 60.0, "s": 1.0, "ms": 1e-3, "us": 1e-6}
    parts = re.findall(r"(\d+(?:\.\d+)?)(ms|us|h|m|s)", duration)
    assert "".join(n + u for n, u in parts) == duration, duration
    return sum(float(n) * units[u] for n, u in parts)


def test_down_stops_swarmd_while_the_fleet_still_flies(compose: Compose) -> None:
    """swarmd's SIGTERM holds every vehicle in the air: that holds something only if the fleet
    is still up, so swarmd stops first, and is given the time to hold and write its outputs
    (compose's default grace is 10 s, then SIGKILL)."""
    services = compose.doc["services"]
    order = _stop_order(services)
    assert order.index("swarmd") < order.index("fleet")
    assert order.index("swarmd") < order.index("mosquitto")  # its last MQTT status goes out
    assert _seconds(services["swarmd"]["stop_grace_period"]) >= 30.0
    assert _stop_order({"a": {"depends_on": {"b": {}}}, "b": {}}) == ["a", "b"]
    assert _seconds("1m30s") == 90.0


# --- variables -----------------------------------------------------------------------------


def test_every_variable_has_a_default_or_is_required(compose: Compose) -> None:
    bare = [v.name for v in compose.variables() if v.op not in (":-", ":?")]
    assert not bare, f"without ':-default' or ':?message', unset is silently empty: {bare}"
    assert {v.name for v in compose.variables() if v.op == ":?"} == {
        "MQTT_SWARMD_PASSWORD",
        "MQTT_OPERATOR_PASSWORD",
        "MAVLINK_SIGNING_PASSPHRASE",
        "CONSOLE_OPERATOR_PASSWORD",
        "CONSOLE_VIEWER_PASSWORD",
    }
    with pytest.raises(KeyError, match="MQTT_SWARMD_PASSWORD"):
        compose.resolved({})


def test_one_default_per_variable(compose: Compose) -> None:
    defaults: dict[str, set[str]] = {}
    for v in compose.variables():
        if v.op == ":-":
            defaults.setdefault(v.name, set()).add(v.arg)
    assert {name: d for name, d in defaults.items() if len(d) > 1} == {}


def test_env_example_documents_every_variable_at_its_default(compose: Compose) -> None:
    documented = _env_example()
    used = {v.name: v for v in compose.variables()}
    names = set(used) | compose.passed_through()
    assert sorted(names - set(documented)) == [], "missing from .env.example"
    assert sorted(set(documented) - names) == [], "in .env.example but unused"
    for name, (value, commented) in documented.items():
        v = used.get(name)
        if v is None:  # passed through to the container: off unless set
            assert (value, commented) == ("", True), name
        elif v.op == ":?":  # required: a line to fill in, no value committed
            assert (value, commented) == ("", False), name
        else:  # a comment at the compose file's default
            assert (value, commented) == (v.arg, True), name


def test_the_env_file_it_asks_for_is_ignored_by_git() -> None:
    assert ".env" in (ROOT / ".gitignore").read_text().splitlines()
    assert "cp .env.example .env" in (ROOT / "docker-compose.yml").read_text()


# --- commands ------------------------------------------------------------------------------


@pytest.mark.parametrize("service", ["swarmd", "fleet"])
def test_each_command_parses_with_the_real_command_line(
    compose: Compose, service: str, capsys: pytest.CaptureFixture[str]
) -> None:
    resolved = compose.resolved()
    argv = compose.argv(resolved, service)
    assert argv[0] in SCRIPTS, f"{argv[0]} is no console script of pyproject.toml"
    args = _parse(argv, capsys)
    # The mission is one of missions/, which the image holds at /app/missions.
    mission = Path(args.mission)
    assert mission.parent == Path("/app/missions")
    load_mission(ROOT / "missions" / mission.name)


def test_swarmd_runs_the_mission_with_mqtt_and_a_ground_station(
    compose: Compose, capsys: pytest.CaptureFixture[str]
) -> None:
    mqtt = pytest.importorskip("swarmd.mqtt.settings")
    resolved = compose.resolved()
    args = _parse(compose.argv(resolved, "swarmd"), capsys)
    assert compose.argv(resolved, "swarmd")[:2] == ["swarmd", "run"]
    settings = mqtt.mqtt_settings(args)  # the URL, user and swarm id as swarmd checks them
    assert settings is not None
    assert (settings.url.host, settings.url.port) == ("mosquitto", 1883)
    assert settings.username == "swarmd"
    assert settings.swarm_id == "swarm1"
    assert args.gcs == [("host.docker.internal", 14550)]
    assert not args.no_gcs


def test_swarmd_and_the_fleet_sign_every_frame_with_one_key_from_env(
    compose: Compose, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 11: signing is on in compose, its passphrase a required variable of .env, the
    same for swarmd and the fleet; so learning ground stations is safe to allow there (only
    a signed heartbeat is heard)."""
    resolved = compose.resolved()
    services = resolved["services"]
    key = services["swarmd"]["environment"]["SWARMD_SIGNING_PASSPHRASE"]
    assert key == compose.placeholders()["MAVLINK_SIGNING_PASSPHRASE"]
    assert services["fleet"]["environment"]["SIM_AUTOPILOT_SIGNING_PASSPHRASE"] == key
    assert "SWARMD_SIGNING_PASSPHRASE" not in compose.passed_through()
    args = _parse(compose.argv(resolved, "swarmd"), capsys)
    assert args.learn_gcs
    assert "--signing-passphrase" not in compose.argv(resolved, "swarmd")  # never in argv


def test_the_fleet_and_swarmd_fly_the_same_mission_at_the_same_scale(
    compose: Compose, capsys: pytest.CaptureFixture[str]
) -> None:
    env = {**compose.placeholders(), "SWARMD_MISSION": "fig12-close.json"}
    env["SWARMD_TIME_SCALE"] = "10"
    resolved = compose.resolved(env)
    fleet = _parse(compose.argv(resolved, "fleet"), capsys)
    swarmd = _parse(compose.argv(resolved, "swarmd"), capsys)
    assert fleet.mission == swarmd.mission == "/app/missions/fig12-close.json"
    assert fleet.time_scale == swarmd.time_scale == 10.0


# --- ports, hosts, paths -------------------------------------------------------------------


def test_the_fleet_sends_where_swarmd_listens(
    compose: Compose, capsys: pytest.CaptureFixture[str]
) -> None:
    resolved = compose.resolved()
    services = resolved["services"]
    fleet = _parse(compose.argv(resolved, "fleet"), capsys)
    swarmd = _parse(compose.argv(resolved, "swarmd"), capsys)
    host, port = fleet.connect
    assert host == "swarmd"
    assert host in services
    # swarmd listens on every interface of its container, on the port the fleet sends to.
    assert swarmd.listen == ("0.0.0.0", port)
    assert (port, "udp") in _exposed(services["swarmd"])
    assert f"{port}/udp" in services["swarmd"]["expose"]
    assert _healthy_udp_port(services["swarmd"]) == port
    # One MAVLink network for the default mission (a fleet of more than 254 uses port + k).
    fleet_size = load_mission(ROOT / "missions" / Path(swarmd.mission).name).fleet.count
    assert fleet_size <= swarmd.ids_per_network


def test_swarmd_reaches_the_broker_on_its_listener(
    compose: Compose, capsys: pytest.CaptureFixture[str]
) -> None:
    mqtt = pytest.importorskip("swarmd.mqtt.settings")
    resolved = compose.resolved()
    services = resolved["services"]
    settings = mqtt.mqtt_settings(_parse(compose.argv(resolved, "swarmd"), capsys))
    assert settings.url.host in services
    assert _mosquitto_conf()["listener"] == [str(settings.url.port)]
    assert (settings.url.port, "tcp") in _exposed(services[settings.url.host])
    assert f"-p {settings.url.port} " in services["mosquitto"]["healthcheck"]["test"][1]


def test_the_ground_station_host_resolves_in_the_container(
    compose: Compose, capsys: pytest.CaptureFixture[str]
) -> None:
    resolved = compose.resolved()
    spec = resolved["services"]["swarmd"]
    args = _parse(compose.argv(resolved, "swarmd"), capsys)
    known = {entry.partition(":")[0] for entry in spec.get("extra_hosts", [])}
    for host, _ in args.gcs:
        assert host in known or host in resolved["services"], host
    assert "host.docker.internal:host-gateway" in spec["extra_hosts"]


def test_the_host_sees_mqtt_and_swarmd_on_loopback_by_default(compose: Compose) -> None:
    services = compose.resolved()["services"]
    assert [_published(p) for p in services["mosquitto"]["ports"]] == [
        ("127.0.0.1", "1883", 1883, "tcp")
    ]
    assert [_published(p) for p in services["swarmd"]["ports"]] == [
        ("127.0.0.1", "14540", 14540, "udp"),
        ("127.0.0.1", "8080", 8080, "tcp"),
    ]


def test_swarmd_writes_its_outputs_to_the_named_volume(
    compose: Compose, capsys: pytest.CaptureFixture[str]
) -> None:
    resolved = compose.resolved()
    args = _parse(compose.argv(resolved, "swarmd"), capsys)
    mounts = _mounts(resolved["services"]["swarmd"])
    assert args.out == "/data/swarm1"
    assert mounts["/data"] == "swarmd-out"
    assert "swarmd-out" in resolved["volumes"]
    # The image makes /data, owned by its user, for a new volume to take that ownership.
    runs = [rest for word, rest in _runtime_stage(compose) if word == "RUN"]
    assert any("install -d -o swarmd -g swarmd /data" in rest for rest in runs)


# --- the broker ----------------------------------------------------------------------------


def test_the_broker_requires_a_login_and_applies_the_acl() -> None:
    conf = _mosquitto_conf()
    assert conf["allow_anonymous"] == ["false"]
    assert conf["listener"] == ["1883"]
    assert _acl() == {
        "swarmd": {("readwrite", "swarmd/#")},
        "operator": {
            ("read", "swarmd/#"),
            ("write", "swarmd/+/mission"),
            ("write", "swarmd/+/command"),
        },
    }


def test_the_broker_config_files_are_where_the_container_reads_them(compose: Compose) -> None:
    services = compose.resolved()["services"]
    spec = services["mosquitto"]
    conf = _mosquitto_conf()
    assert _mounts(spec)["/mosquitto/config"] == "./deploy/mosquitto"
    assert spec["volumes"][0].endswith(":ro")
    argv = compose.argv(compose.resolved(), "mosquitto")
    assert argv[:2] == ["/bin/sh", "/mosquitto/config/entrypoint.sh"]
    assert _local(spec, argv[1]) == MOSQUITTO / "entrypoint.sh"
    assert argv[2:4] == ["mosquitto", "-c"]
    assert _local(spec, argv[4]) == MOSQUITTO / "mosquitto.conf"
    (acl_file,) = conf["acl_file"]
    assert _local(spec, acl_file) == MOSQUITTO / "acl"
    (data,) = conf["persistence_location"]
    assert _mounts(spec)[data.rstrip("/")] == "mosquitto-data"


def test_the_password_file_is_made_at_start_from_the_environment(compose: Compose) -> None:
    spec = compose.resolved()["services"]["mosquitto"]
    (password_file,) = _mosquitto_conf()["password_file"]
    # Not in the read-only config mount, and nothing committed there.
    assert not password_file.startswith("/mosquitto/config/")
    assert sorted(p.name for p in MOSQUITTO.iterdir()) == [
        "acl",
        "entrypoint.sh",
        "mosquitto.conf",
    ]
    script = (MOSQUITTO / "entrypoint.sh").read_text()
    assert f'passwd_file="${{MOSQUITTO_PASSWORD_FILE:-{password_file}}}"' in script
    users = re.findall(r'mosquitto_passwd -b "\$passwd_file" (\w+) "\$(\w+)"', script)
    assert {user for user, _ in users} == set(_acl())
    # Every password the script needs is set in the service, from a required variable.
    for _, variable in users:
        assert f"${{{variable}:?" in script
        assert spec["environment"][variable] == f"test-{variable.lower()}"


def test_swarmd_logs_in_as_a_broker_user_with_that_users_password(
    compose: Compose, capsys: pytest.CaptureFixture[str]
) -> None:
    resolved = compose.resolved()
    services = resolved["services"]
    args = _parse(compose.argv(resolved, "swarmd"), capsys)
    assert args.mqtt_username in _acl()
    assert "--mqtt-password" not in compose.argv(resolved, "swarmd")  # never in argv
    # swarmd reads $SWARMD_MQTT_PASSWORD; the broker hashes $MQTT_SWARMD_PASSWORD.
    password = services["swarmd"]["environment"]["SWARMD_MQTT_PASSWORD"]
    assert password == services["mosquitto"]["environment"]["MQTT_SWARMD_PASSWORD"]


# --- the image -----------------------------------------------------------------------------


def test_the_image_is_python_slim_and_runs_as_a_user(compose: Compose) -> None:
    instructions = compose.dockerfile
    args = dict(rest.split("=", 1) for word, rest in instructions if word == "ARG")
    assert args["PYTHON_IMAGE"] == "python:3.11-slim"
    stages = [rest for word, rest in instructions if word == "FROM"]
    assert stages == ["${PYTHON_IMAGE} AS build", "${PYTHON_IMAGE}"]
    users = [rest for word, rest in _runtime_stage(compose) if word == "USER"]
    assert users == ["swarmd"]


def test_the_image_installs_the_project_without_its_dev_extra(compose: Compose) -> None:
    runs = " ".join(rest for word, rest in compose.dockerfile if word == "RUN")
    assert "pip install ." in runs
    assert "[dev]" not in runs
    assert '["project"]["dependencies"]' in runs  # the dependency layer: runtime ones only


def test_the_image_entrypoints_are_console_scripts(compose: Compose) -> None:
    assert compose.image_default("ENTRYPOINT") == ["swarmd"]
    entrypoints = {
        name: compose.argv(compose.resolved(), name)[0]
        for name, spec in compose.doc["services"].items()
        if spec.get("image") == compose.doc["services"]["swarmd"]["image"]
    }
    assert entrypoints == {"swarmd": "swarmd", "fleet": "sim-autopilot"}
    assert set(entrypoints.values()) <= set(SCRIPTS)


def test_the_image_holds_the_missions_where_the_commands_look(compose: Compose) -> None:
    assert ("COPY", "missions /app/missions") in _runtime_stage(compose)


def test_the_build_context_holds_what_the_dockerfile_copies_and_no_secrets(
    compose: Compose,
) -> None:
    ignore = [line for line in (ROOT / ".dockerignore").read_text().splitlines() if line]
    patterns = [line for line in ignore if not line.startswith("#")]
    assert patterns[0] == "*"  # everything out (.venv, .git, out/, .env) but what is let in
    allowed = {p.removeprefix("!").rstrip("/") for p in patterns if p.startswith("!")}
    copied = {
        rest.split()[0]
        for word, rest in compose.dockerfile
        if word == "COPY" and not rest.startswith("--from")
    }
    assert copied <= allowed
    assert all((ROOT / path).exists() for path in copied)
