"""Network addresses as the command lines write them."""

from __future__ import annotations

import argparse

Addr = tuple[str, int]


def udp_address(text: str) -> Addr:
    """argparse type: 'udp:HOST:PORT' (or 'HOST:PORT') -> (host, port)."""
    body = text.removeprefix("udp:")
    host, sep, port = body.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(
            f"expected udp:HOST:PORT with a port in 1..65535, got {text!r}"
        )
    return host, int(port)
