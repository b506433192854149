"""A simulated fleet on loopback, for ``swarmd demo`` (swarmd.cli.demo) and the tests: free UDP
ports, and sim-autopilot started, waited for (until its laws are compiled and its vehicles
served) and stopped as a separate process (swarmd only speaks MAVLink to it, never imports
it)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

from swarmd.errors import LinkError

HOST = "127.0.0.1"
FIRST_PORT = 14540
SIM_LOG = "sim-autopilot.log"
# What sim-autopilot logs once its laws are compiled and its vehicles' sockets are open: the
# demo starts swarmd's discovery after it (a first compile outlasts the discovery timeout).
FLEET_READY = "the simulated fleet is served"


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


READY_TIMEOUT = 600.0  # wall s for sim-autopilot to compile its laws (~40 s) and serve
POLL = 0.1  # wall s between looks at its log


def wait_fleet(proc: subprocess.Popen[bytes], log: Path, timeout: float = READY_TIMEOUT) -> None:
    """Return once sim-autopilot says its fleet is served (FLEET_READY in `log`); a LinkError
    naming the log if it exits first or does not say so within `timeout` wall seconds."""
    deadline = time.monotonic() + timeout
    while FLEET_READY.encode() not in log.read_bytes():
        code = proc.poll()
        if code is not None:
            raise LinkError(
                f"sim-autopilot exited with code {code} before serving its fleet: {log}"
            )
        if time.monotonic() > deadline:
            raise LinkError(f"sim-autopilot did not serve its fleet within {timeout:g} s: {log}")
        time.sleep(POLL)


def stop_fleet(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
