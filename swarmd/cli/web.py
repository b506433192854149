"""The console's options (`--web`, `--web-users`, `--web-tiles`), shared by `swarmd run`,
`swarmd demo` and `swarmd replay`, and the console built from them (swarmd.web)."""

from __future__ import annotations

import argparse
import socket
import sys
from collections.abc import Callable

from swarmd.daemon.outlet import ViewFactory
from swarmd.errors import ConfigError
from swarmd.mission import Mission
from swarmd.web.auth import ENV, Gate, one_off, users_of
from swarmd.web.server import live_view

DEFAULT_HOST = "127.0.0.1"
DEMO_ADDRESS = (DEFAULT_HOST, 8080)


def web_address(text: str) -> tuple[str, int]:
    """argparse type: 'PORT' (on loopback), 'HOST:PORT' or '[IPv6]:PORT'; port 0: any free."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = DEFAULT_HOST, text
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise argparse.ArgumentTypeError(
            f"expected PORT or HOST:PORT with a port in 0..65535, got {text!r}"
        )
    return host, int(port)


def add_web_options(
    parser: argparse.ArgumentParser, default: str | None, *, switch: bool = True
) -> None:
    """--web and its companions; `default`: the address served when --web is not given
    (`switch`: and --no-web to serve none)."""
    listen = f"default {default}" if default else "default: no console"
    parser.add_argument(
        "--web",
        type=web_address,
        metavar="[HOST:]PORT",
        help=f"serve the swarm console (a browser page) there; HOST defaults to 127.0.0.1, "
        f"loopback only ({listen})",
    )
    if default and switch:
        parser.add_argument("--no-web", action="store_true", help="no console")
    parser.add_argument(
        "--web-users",
        metavar="FILE",
        help="the console's credentials, JSON "
        '{"viewer": {"user": ..., "password": ...}, "operator": {...}}, readable by its owner '
        f"only; default from ${ENV['viewer']} and ${ENV['operator']} (user:password each)",
    )
    parser.add_argument(
        "--web-tiles",
        metavar="URL",
        help="a map tile layer under the console's grid, e.g. "
        "https://tile.openstreetmap.org/{z}/{x}/{y}.png (default: the local grid only, for "
        "a swarm that flies where there is no network)",
    )


def free_web_port(address: tuple[str, int]) -> tuple[str, int]:
    """`address` if its port is free now, else the same host on any free port (0)."""
    host, port = address
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return host, 0
    return address


def console_address(
    args: argparse.Namespace, default: tuple[str, int] | None
) -> tuple[str, int] | None:
    """Where the console is served (None: not at all)."""
    if getattr(args, "no_web", False):
        if args.web is not None:
            raise ConfigError("--web and --no-web: choose one")
        return None
    return args.web if args.web is not None else default


def console_gate(args: argparse.Namespace, one_off_allowed: bool) -> tuple[Gate, str | None]:
    """The console's gate, and the one-off operator password made for it (to print) when no
    credentials were given and `one_off_allowed` (demo, replay); else ConfigError."""
    users = users_of(args.web_users)
    if users or not one_off_allowed:
        return Gate(users), None
    user, password = one_off()
    return Gate([user]), password


def announce(password: str | None) -> Callable[[str], None]:
    """What to print once the console listens: its URL, and a one-off password if made."""

    def said(url: str) -> None:
        line = f"console    {url}"
        if password is not None:
            line += f"  (user operator, password {password}: this run only)"
        print(line, file=sys.stderr, flush=True)

    return said


def console_views(
    args: argparse.Namespace,
    mission: Mission,
    default: tuple[str, int] | None,
    one_off_allowed: bool,
) -> list[ViewFactory]:
    """The daemon's views: a live console if one is asked for."""
    where = console_address(args, default)
    if where is None:
        return []
    gate, password = console_gate(args, one_off_allowed)
    return [live_view(gate, mission, *where, announce(password), args.web_tiles)]
