"""A simulated fleet on loopback, for ``swarmd demo`` (swarmd.cli.demo) and the tests: free UDP
ports, and sim-autopilot started and stopped as a separate process (swarmd only speaks MAVLink
to it, never imports it)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

from swarmd.errors import LinkError

HOST = "127.0.0.1"
FIRST_PORT = 14540
SIM_LOG = "sim-autopilot.log"


def free_ports(count: int, first: int = FIRST_PORT, tries: int = 200) -> int:
    """The lowest base port >= `first` with `count` consecutive free UDP ports on loopback."""
    for base in range(first, first + tries * count, count):
        socks: list[socket.socket] = []
        try:
            for port in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((HOST, port))
        except OSError:
            continue
        else:
            return base
        finally:
            for s in socks:
                s.close()
    raise LinkError(f"no {count} consecutive free UDP ports on {HOST} from {first}")


def start_fleet(
    mission: Path,
    port: int,
    log: Path,
    *,
    ids_per_network: int,
    time_scale: float,
    signing_passphrase: str | None = None,
) -> subprocess.Popen[bytes]:
    """sim-autopilot in its own process, sending to swarmd at `port`, logging to `log`."""
    cmd = [
        sys.executable,
        "-m",
        "sim_autopilot.cli",
        "--mission",
        str(mission),
        "--connect",
        f"udp:{HOST}:{port}",
        "--ids-per-network",
        str(ids_per_network),
        "--time-scale",
        f"{time_scale:g}",
    ]
    env = None
    if signing_passphrase is not None:
        env = {**os.environ, "SIM_AUTOPILOT_SIGNING_PASSPHRASE": signing_passphrase}
    with log.open("wb") as sink:
        return subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT, env=env)


def stop_fleet(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
