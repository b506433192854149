"""``swarmd topics schema`` and ``swarmd upload FILE --mqtt URL``."""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from collections.abc import Callable
from pathlib import Path

from swarmd.cli.types import number_in
from swarmd.errors import ConfigError
from swarmd.mission import load_mission
from swarmd.mqtt.payloads import MISSION_ID_RULE, is_mission_id
from swarmd.mqtt.settings import MqttSettings, add_mqtt_options, mqtt_settings
from swarmd.mqtt.topics import topics_json_schema
from swarmd.mqtt.upload import Verdict, default_id, upload

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2
DEFAULT_TIMEOUT_S = 10.0


def _topics_schema(_args: argparse.Namespace) -> int:
    """``swarmd topics schema``: topic pattern -> JSON Schema of its payload, on stdout."""
    print(json.dumps(topics_json_schema(), indent=2))
    return EXIT_OK


def _print_help(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """A handler for a command given without its action: show its help, exit as a usage error."""

    def handler(_args: argparse.Namespace) -> int:
        parser.print_help(sys.stderr)
        return EXIT_USAGE

    return handler


def add_topics_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd topics {schema}``."""
    parser = commands.add_parser("topics", help="the MQTT topic tree and its payloads")
    parser.set_defaults(handler=_print_help(parser))
    actions = parser.add_subparsers(title="actions", metavar="ACTION")
    schema = actions.add_parser(
        "schema", help="print the JSON Schema of every topic's payload (topic pattern -> schema)"
    )
    schema.set_defaults(handler=_topics_schema)


def print_verdict(verdict: Verdict, mission_id: str, settings: MqttSettings, timeout: float) -> int:
    """The verdict as lines (one per error when rejected); the exit code."""
    status = verdict.status
    if status is None:
        seen = {
            None: f"nothing on swarmd/{settings.swarm_id}/status: no swarmd has been there",
            "offline": "its status is offline",
            "online": "its status is online",
        }[verdict.swarm]
        print(
            f"no answer to upload {mission_id!r} from swarm {settings.swarm_id!r} at "
            f"{settings.url} within {timeout:g} s ({seen})",
            file=sys.stderr,
        )
        return EXIT_FAILURE
    if status.state == "rejected":
        count = len(status.errors)
        print(f"rejected: {mission_id} ({count} problem{'s' if count != 1 else ''})")
        for line in status.errors:
            print(f"  {line}")
        return EXIT_USAGE
    what = {
        "queued": "accepted, queued: it flies when the current mission ends, or on start",
        "flying": "accepted, flying",
        "duplicate": "uploaded before: flown once, not again",
    }[status.state]
    print(f"{status.state}: {mission_id} {what}")
    return EXIT_OK


def _upload(args: argparse.Namespace) -> int:
    """``swarmd upload FILE``: validate locally, publish, print swarmd's verdict."""
    path = Path(args.file)
    load_mission(path)  # the same problems as `swarmd mission validate`, exit 2
    settings = mqtt_settings(args)
    if settings is None:  # argparse requires --mqtt; this is for callers that build args
        raise ConfigError("--mqtt: required by swarmd upload")
    content = path.read_bytes()
    data = json.loads(content.decode("utf-8-sig"))
    mission_id = default_id(path, content) if args.id is None else args.id
    if not is_mission_id(mission_id):
        raise ConfigError(f"--id: must be {MISSION_ID_RULE}, got {mission_id!r}")
    verdict = asyncio.run(upload(settings, mission_id, data, args.timeout))
    return print_verdict(verdict, mission_id, settings, args.timeout)


def add_upload_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd upload FILE --mqtt URL [--swarm-id ID] [--id ID] [--timeout S]``."""
    parser = commands.add_parser(
        "upload", help="send a mission to a running swarmd over MQTT and print its verdict"
    )
    parser.add_argument("file", metavar="FILE", help="mission JSON file")
    parser.add_argument(
        "--id",
        metavar="ID",
        help="the upload's id; the same id is flown once (default: the file's stem and a "
        "short hash of its content)",
    )
    parser.add_argument(
        "--timeout",
        type=number_in(0.0, 3600.0, "seconds"),
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help=f"seconds to wait for the verdict (default {DEFAULT_TIMEOUT_S:g})",
    )
    add_mqtt_options(parser, required=True)
    parser.set_defaults(handler=_upload)
