"""argparse types that swarmd's and sim-autopilot's command lines share."""

from __future__ import annotations

import argparse
import socket
import time
from collections.abc import Callable

from swarmd.errors import ConfigError

Addr = tuple[str, int]


UDP_SCHEMES = ("udp", "udpin")  # pymavlink names a listening UDP socket 'udpin:'


def udp_address(text: str) -> Addr:
    """argparse type: 'udp:HOST:PORT', 'udpin:HOST:PORT' or 'HOST:PORT' -> (host, port). Any
    other scheme (tcp:, serial ports, udpout:) is a usage error naming the accepted forms:
    swarmd and sim-autopilot speak MAVLink over UDP only."""
    scheme, sep, rest = text.partition(":")
    if sep and scheme.isalpha() and not rest.isdigit():  # a scheme, not HOST:PORT
        if scheme not in UDP_SCHEMES:
            raise argparse.ArgumentTypeError(
                f"expected udp:HOST:PORT, udpin:HOST:PORT or HOST:PORT (MAVLink over UDP "
                f"only), got {text!r}"
            )
        body = rest
    else:
        body = text
    host, sep, port = body.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(
            f"expected udp:HOST:PORT with a port in 1..65535, got {text!r}"
        )
    return host, int(port)


IDS_PER_NETWORK = (
    254  # system ids 1..254 per MAVLink network: a system id is one byte, 255 is the GCS's
)


def ids_per_network(text: str) -> int:
    """argparse type for --ids-per-network: an integer in 1..254."""
    if not text.isdigit() or not 1 <= int(text) <= IDS_PER_NETWORK:
        raise argparse.ArgumentTypeError(
            f"must be an integer in 1..{IDS_PER_NETWORK}, got {text!r}"
        )
    return int(text)


def resolve(host: str, flag: str, wait: float = 0.0) -> str:
    """The IPv4 address of a host name (e.g. a compose service's), looked up once at start:
    sending to a name costs a lookup per datagram, and replies arrive from the address. With
    `wait` > 0, a name that does not resolve yet (a container not started) is looked up again
    every second for that many seconds."""
    deadline = time.monotonic() + wait
    while True:
        try:
            return str(socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)[0][4][0])
        except (OSError, UnicodeError) as exc:
            if time.monotonic() >= deadline:
                raise ConfigError(f"{flag}: cannot resolve host {host!r}: {exc}") from None
        time.sleep(min(1.0, max(0.0, deadline - time.monotonic())))


def number_in(low: float, high: float, unit: str = "") -> Callable[[str], float]:
    """argparse type: a number in (low, high], `unit` naming it in the messages. NaN is out."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            what = f"of {unit}" if unit else f"> {low:g}"
            raise argparse.ArgumentTypeError(f"must be a number {what}, got {text!r}") from None
        if not low < value <= high:  # NaN fails this too
            where = f" {unit}" if unit else ""
            raise argparse.ArgumentTypeError(
                f"must be in ({low:g}, {high:g}]{where}, got {value:g}"
            )
        return value

    return parse
