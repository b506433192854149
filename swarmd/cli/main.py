"""The ``swarmd`` command line. Thin: parse, call library functions, print. Each subcommand is a
builder in ``COMMANDS`` that adds its parser and sets ``handler``; a handler returns the exit code.
A ``SwarmdError`` is reported as lines on stderr, without a traceback."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable

from swarmd import __version__, cache
from swarmd.cli.demo import add_demo_command
from swarmd.cli.mqtt import add_topics_command, add_upload_command
from swarmd.cli.replay import add_replay_command
from swarmd.cli.report import add_report_command
from swarmd.cli.run import add_run_command
from swarmd.cli.simulate import add_simulate_command
from swarmd.cli.sweep import add_sweep_command
from swarmd.errors import LinkError, MissionError, SwarmdError
from swarmd.mission import load_mission, mission_json_schema
from swarmd.mission.profiles import profile_lines

EXIT_OK = 0
EXIT_FAILURE = 1  # the input was fine but the run failed (e.g. a link broke)
EXIT_USAGE = 2  # bad command line, mission or settings

Handler = Callable[[argparse.Namespace], int]
Builder = Callable[["argparse._SubParsersAction[argparse.ArgumentParser]"], None]


def _plural(n: int, noun: str) -> str:
    """'1 UAV', '25 UAVs'."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _print_help(parser: argparse.ArgumentParser) -> Handler:
    """A handler for a command given without its action: show its help, exit as a usage error."""

    def handler(_args: argparse.Namespace) -> int:
        parser.print_help(sys.stderr)
        return EXIT_USAGE

    return handler


def _mission_schema(_args: argparse.Namespace) -> int:
    """``swarmd mission schema``: the JSON Schema of mission files on stdout."""
    print(json.dumps(mission_json_schema(), indent=2))
    return EXIT_OK


def _mission_validate(args: argparse.Namespace) -> int:
    """``swarmd mission validate FILE``: ok line on stdout, or problems via MissionError."""
    mission = load_mission(args.file)
    uavs = _plural(mission.fleet.count, "UAV")
    predators = _plural(len(mission.predators.agents), "predator")
    print(f"ok: {mission.name} ({uavs}, {predators})")
    lines = profile_lines(mission)
    if lines:
        print(f"profile {mission.profile}:")
        for line in lines:
            print(f"  {line}")
    return EXIT_OK


def add_mission_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd mission {schema,validate}``."""
    parser = commands.add_parser("mission", help="inspect and validate mission files")
    parser.set_defaults(handler=_print_help(parser))
    actions = parser.add_subparsers(title="actions", metavar="ACTION")
    schema = actions.add_parser("schema", help="print the JSON Schema of mission files")
    schema.set_defaults(handler=_mission_schema)
    validate = actions.add_parser("validate", help="check a mission file and report every problem")
    validate.add_argument("file", metavar="FILE", help="mission JSON file")
    validate.set_defaults(handler=_mission_validate)


COMMANDS: dict[str, Builder] = {
    "mission": add_mission_command,
    "simulate": add_simulate_command,
    "run": add_run_command,
    "demo": add_demo_command,
    "topics": add_topics_command,
    "upload": add_upload_command,
    "report": add_report_command,
    "replay": add_replay_command,
    "sweep": add_sweep_command,
}
"""Subcommand name -> builder."""


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand of ``COMMANDS``."""
    parser = argparse.ArgumentParser(
        prog="swarmd", description="MAVLink swarm mission service (bio-inspired fleet guidance)."
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.set_defaults(handler=_print_help(parser))
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")
    for build in COMMANDS.values():
        build(commands)
    return parser


def _report(error: SwarmdError) -> int:
    """Print an error's lines on stderr and return its exit code."""
    lines = error.problems if isinstance(error, MissionError) else [str(error)]
    for line in lines:
        print(line, file=sys.stderr)
    return EXIT_FAILURE if isinstance(error, LinkError) else EXIT_USAGE


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``swarmd``; returns the exit code instead of exiting."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error argparse already printed
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    handler: Handler = args.handler
    cache.enable()  # the compiled laws from the disk cache, compiled once per machine
    try:
        return handler(args)
    except SwarmdError as error:
        return _report(error)


if __name__ == "__main__":
    sys.exit(main())
