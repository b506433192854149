"""A paper mission flown live under faults: what loss, latency and lost vehicles cost.

For each case a fresh sim-autopilot (its own process, the link impaired by its transport: the
`--loss`, `--latency-ms`/`--jitter-ms` flags, or a mission `process_death` fault) and a fresh
`swarmd run` (another process) fly the mission over UDP on 127.0.0.1, as in the field, at
`--time-scale` (both processes). Two cases lose a process of the service instead, mid-flight,
PROCESS_AT mission seconds after swarmd says "mission starts":
- broker-lost: swarmd runs with `--mqtt` to a real mosquitto (tests/integration/mosquitto.py),
  which is killed (SIGKILL) then and started again, empty, OUTAGE_S later on the same port; a
  client of its own then waits for swarmd's retained summary to come back, and after the run
  reads the retained mission/status the broker holds (what swarmd sent it after its restart);
- swarmd-restarted: swarmd is killed (SIGKILL) then and started again at once on the same fleet
  with the same --out DIR; it takes the fleet back from the air and flies the mission in
  DIR/run-2 (the first run's files untouched), which is the row; the note gives the wall time
  from the restart to its "mission starts" and that event's stamp (swarmd's clock since start).
The table gives, from swarmd's metrics.json: how the mission ended and its verdict (done,
aborted or held; the reasons of an aborted one on the line below), survivors, spacing
compliance, minimum separation, time to target (mission s), swarmd's late ticks, and the
vehicles that left the network (fell out of OFFBOARD, or lost the link or arming: swarmd's
events; leave events / distinct vehicles); and the datagrams the faults dropped (sim-autopilot's
stats). Numbers depend on the machine's load: on a shared machine (other processes on the cores)
late ticks and bring-up times are noisy.

Run: `nice .venv/bin/python benchmarks/faults.py [--mission missions/fig11-spread.json]
[--time-scale 2] [--cases clean loss-20 ...]`.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import aiomqtt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # tests.integration.mosquitto, the broker and its watcher

from swarmd.daemon.demo import free_ports, stop_fleet  # noqa: E402
from swarmd.mission import load_mission  # noqa: E402
from tests.integration.mosquitto import Broker, Watcher, mosquitto_binary  # noqa: E402

MISSION = ROOT / "missions" / "fig11-spread.json"
DEATH_AT = 10.0  # mission s: the lost vehicles' processes die (and never come back)
PROCESS_AT = 10.0  # mission s after "mission starts": the broker or swarmd is killed
OUTAGE_S = 10.0  # mission s the broker stays down
SWARM_ID = "faults"
BACK_WAIT_S = 30.0  # wall s to wait for swarmd's summary on the restarted broker
TIMEOUT = 300.0  # wall s for one case


@dataclass(frozen=True)
class Case:
    """One fault: sim-autopilot flags, a share of the fleet whose processes die, or a process
    of the service (the broker, swarmd) killed mid-flight."""

    name: str
    flags: tuple[str, ...] = ()
    lost_share: float = 0.0
    faults: list[dict[str, Any]] = field(default_factory=list)
    killed: str | None = None  # "broker" or "swarmd"


CASES = [
    Case("clean"),
    Case("loss-5", ("--loss", "0.05")),
    Case("loss-20", ("--loss", "0.2")),
    Case("loss-40", ("--loss", "0.4")),
    Case("latency-50", ("--latency-ms", "50", "--jitter-ms", "25")),
    Case("latency-100", ("--latency-ms", "100", "--jitter-ms", "50")),
    Case("latency-300", ("--latency-ms", "300", "--jitter-ms", "100")),
    Case("lost-10%", lost_share=0.1),
    Case("broker-lost", killed="broker"),
    Case("swarmd-restarted", killed="swarmd"),
]


def mission_data(path: Path, case: Case) -> dict[str, Any]:
    """The mission, with process deaths for the case's share of the fleet (rounded up)."""
    data = load_mission(path).model_dump(mode="json")
    n = data["fleet"]["count"]
    lost = math.ceil(case.lost_share * n)
    # The last indices of the grid: the far corner from the target, so they die mid-flight.
    data["faults"] = list(data["faults"]) + [
        {"kind": "process_death", "vehicle": i, "start_s": DEATH_AT, "end_s": None}
        for i in range(n - lost, n)
    ]
    return data


def stats_of(stderr: str) -> dict[str, str]:
    """sim-autopilot's last stats line as a dict."""
    lines = [ln for ln in stderr.splitlines() if ln.startswith("sim-autopilot stats: ")]
    if not lines:
        return {}
    return dict(kv.split("=", 1) for kv in lines[-1].split(": ", 1)[1].split(", "))


def left(events: list[str]) -> tuple[int, int]:
    """Leave events other than termination, and the distinct vehicles that left."""
    leaving = [e for e in events if "left the network" in e and "flight terminated" not in e]
    who = {e.split("left the network")[0].split("s  ", 1)[-1].strip() for e in leaving}
    return len(leaving), len(who)


def stamp_of(events: list[str], text: str) -> float | None:
    """The stamp (`t=   3.2 s  ...`) of the first event containing `text`."""
    for event in events:
        if text in event and event.startswith("t="):
            return float(event[2:].split("s", 1)[0])
    return None


class Swarmd:
    """A `swarmd run` process, its stderr read as it comes: when it said "mission starts"."""

    def __init__(self, cmd: list[str]) -> None:
        self.launched = time.monotonic()
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        self.lines: list[str] = []
        self.started_at: float | None = None  # wall (monotonic) of "mission starts"
        self._started = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line)
            if self.started_at is None and "mission starts" in line:
                self.started_at = time.monotonic()
                self._started.set()
        self._started.set()  # it exited: no mission start to wait for

    def wait_started(self, timeout: float) -> bool:
        return self._started.wait(timeout)

    def wait(self, timeout: float) -> int:
        """Its exit status (killed if it outlives `timeout`)."""
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(10)
        return int(self.proc.returncode)

    def kill(self) -> None:
        """SIGKILL: no handler, no flush."""
        self.proc.kill()
        self.wait(30)


def _sleep_until(wall: float) -> None:
    time.sleep(max(0.0, wall - time.monotonic()))


async def _summary_back(broker: Broker, deadline: float) -> float | None:
    """The wall time swarmd's summary arrives on the broker (a client of our own), or None."""
    topic = f"swarmd/{SWARM_ID}/summary"
    while time.monotonic() < deadline:
        try:
            async with Watcher(broker, f"swarmd/{SWARM_ID}/#") as w:
                await w.until(lambda seen: seen.topic == topic, "summary")
                return time.monotonic()
        except (AssertionError, aiomqtt.MqttError):  # not within the watcher's bound: wait on
            continue
    return None


async def _retained(broker: Broker, suffix: str) -> dict[str, Any] | None:
    """The retained message the broker holds on `suffix`, or None."""
    try:
        async with Watcher(broker, f"swarmd/{SWARM_ID}/{suffix}") as w:
            seen = await w.until(lambda s: s.retained, f"retained {suffix}")
    except (AssertionError, aiomqtt.MqttError):
        return None
    payload: dict[str, Any] = seen.json()
    return payload


def lose_broker(run: Swarmd, broker: Broker, scale: float) -> list[str]:
    """Kill the broker PROCESS_AT into the mission, start it again OUTAGE_S later; how long
    swarmd's summary took to come back (the run is then left to finish)."""
    if not run.wait_started(TIMEOUT) or run.started_at is None:
        return ["the mission never started: the broker was not killed"]
    _sleep_until(run.started_at + PROCESS_AT / scale)
    assert broker.process is not None
    broker.process.kill()  # SIGKILL: the broker is lost, not stopped
    broker.process.wait()
    broker.process = None
    _sleep_until(run.started_at + (PROCESS_AT + OUTAGE_S) / scale)
    broker.start()  # empty: persistence off, the retained store is lost with the process
    restarted = time.monotonic()
    back = asyncio.run(_summary_back(broker, restarted + BACK_WAIT_S))
    when = f"killed at {PROCESS_AT:g} s, back at {PROCESS_AT + OUTAGE_S:g} s (mission s)"
    if back is None:
        return [f"broker {when}; swarmd's summary NOT back within {BACK_WAIT_S:g} wall s"]
    return [f"broker {when}; swarmd's summary back {back - restarted:.1f} wall s after"]


def restart_swarmd(run: Swarmd, cmd: list[str], scale: float) -> tuple[Swarmd, list[str]]:
    """Kill swarmd PROCESS_AT into the mission and start it again at once, same fleet, same
    --out: the second run, and what the first left."""
    if not run.wait_started(TIMEOUT) or run.started_at is None:
        return run, ["the mission never started: swarmd was not killed"]
    _sleep_until(run.started_at + PROCESS_AT / scale)
    run.kill()
    again = Swarmd(cmd)
    return again, [f"swarmd SIGKILLed at {PROCESS_AT:g} s (mission s; exit {run.proc.returncode})"]


def one(path: Path, case: Case, scale: float) -> dict[str, Any]:
    """Fly one case; the row of the table."""
    port = free_ports(1, 19540)
    notes: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        mission = Path(tmp) / path.name
        mission.write_text(json.dumps(mission_data(path, case)))
        out = Path(tmp) / "out"
        broker = None
        if case.killed == "broker":
            binary = mosquitto_binary()
            if binary is None:
                return {"case": case.name, "exit": None, "error": "no mosquitto binary"}
            broker = Broker(binary, Path(tmp))
            broker.start()
        cmd = [sys.executable, "-m", "swarmd.cli", "run", "--mission", str(mission),
               "--listen", f"udp:127.0.0.1:{port}", "--out", str(out),
               "--time-scale", f"{scale:g}", "--no-figures"]  # fmt: skip
        if broker is not None:
            cmd += ["--mqtt", broker.url, "--swarm-id", SWARM_ID]
        sim = subprocess.Popen(
            [sys.executable, "-m", "sim_autopilot.cli", "--mission", str(mission),
             "--connect", f"udp:127.0.0.1:{port}", "--time-scale", f"{scale:g}", *case.flags],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        # Read sim-autopilot's stderr as it comes, so that a long run cannot fill the pipe.
        sim_lines: list[str] = []
        assert sim.stderr is not None
        sim_reader = threading.Thread(target=lambda: sim_lines.extend(sim.stderr or ()))
        sim_reader.start()
        wall0 = time.monotonic()
        run = Swarmd(cmd)
        try:
            if broker is not None:
                notes += lose_broker(run, broker, scale)
            elif case.killed == "swarmd":
                run, said = restart_swarmd(run, cmd, scale)
                notes += said
                flown = (out / "flight.tlog").read_bytes()  # the first run's, as it was killed
            returncode = run.wait(TIMEOUT)
            if broker is not None and broker.process is not None:
                status = asyncio.run(_retained(broker, "mission/status"))
                notes.append(f"retained mission/status after the run: {status}")
        finally:
            run.wait(0.1)  # killed if it still runs
            stop_fleet(sim)  # type: ignore[arg-type]
            if broker is not None:
                broker.stop()
        wall = time.monotonic() - wall0
        sim.wait(timeout=30)
        sim_reader.join(30)
        sim_err = "".join(sim_lines)
        run_out = out / "run-2" if case.killed == "swarmd" else out
        metrics_path = run_out / "metrics.json"
        if not metrics_path.exists():
            tail = "".join(run.lines).strip().splitlines()[-3:]
            tail += [f"sim-autopilot: {ln}" for ln in sim_err.strip().splitlines()[-3:]]
            return {"case": case.name, "exit": returncode, "error": " | ".join(tail)}
        metrics = json.loads(metrics_path.read_text())
        if case.killed == "swarmd" and run.started_at is not None:
            kept = (out / "flight.tlog").read_bytes() == flown
            stamp = stamp_of(metrics.get("events", []), "mission starts")
            notes.append(
                f"restarted: mission starts {run.started_at - run.launched:.1f} wall s after the "
                f"restart (event t={stamp} mission s); "
                f"the first run's flight.tlog {'untouched' if kept else 'CHANGED'}, "
                f"the second run's in DIR/run-2"
            )
    events = metrics.get("events", [])
    leaves, leavers = left(events)
    stats = stats_of(sim_err)
    return {
        "case": case.name,
        "exit": returncode,
        "ended": metrics.get("ended"),
        "verdict": metrics.get("verdict"),
        "reasons": metrics.get("reasons") or [],
        "survivors": metrics.get("survivors"),
        "fleet": metrics.get("fleet_size"),
        "flown": metrics.get("vehicles_flown"),
        "compliance": metrics.get("spacing_compliance"),
        "min_sep": metrics.get("min_separation"),
        "t_target": metrics.get("time_to_target_s"),
        "late": metrics.get("late_tick_fraction"),
        "leaves": leaves,
        "leavers": leavers,
        "dropped": int(stats.get("fault_dropped", 0)),
        "deaths": int(stats.get("deaths", 0)),
        "wall_s": wall,
        "failures": metrics.get("bring_up_failures") or {},
        "notes": notes,
    }


def _num(value: Any, fmt: str, width: int) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:{width}{fmt}}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", type=Path, default=MISSION, help="mission JSON file")
    parser.add_argument(
        "--time-scale", type=float, default=2.0, help="both processes' scale (default 2x)"
    )
    parser.add_argument(
        "--cases", nargs="+", choices=[c.name for c in CASES], help="a subset, by name"
    )
    args = parser.parse_args()
    cases = [c for c in CASES if not args.cases or c.name in args.cases]
    m = load_mission(args.mission)
    print(f"# {m.name}: {m.fleet.count} vehicles, live over UDP on 127.0.0.1, sim-autopilot and "
          f"swarmd run as separate processes at {args.time_scale:g}x; r = {m.spacing.r:g} m, "
          f"r/2 = {m.spacing.r / 2:g} m")  # fmt: skip
    header = (
        f"{'case':<16} {'ended':<24} {'verdict':<8} {'surv':>5} {'compl':>6} {'min sep':>8} "
        f"{'t target':>9} {'late %':>7} {'left (veh)':>11} {'dropped':>8} {'wall s':>7}"
    )
    print(header)
    print("-" * len(header))
    for case in cases:
        r = one(args.mission, case, args.time_scale)
        if "error" in r:
            print(f"{r['case']:<16} swarmd exited {r['exit']} without metrics: {r['error']}")
            continue
        late = None if r["late"] is None else 100.0 * r["late"]
        print(
            f"{r['case']:<16} {str(r['ended'])[:24]:<24} {r['verdict']!s:<8} "
            f"{r['survivors']:>2}/{r['fleet']:<2} "
            f"{_num(r['compliance'], '.3f', 6)} {_num(r['min_sep'], '.2f', 8)} "
            f"{_num(r['t_target'], '.1f', 9)} {_num(late, '.2f', 7)} "
            f"{r['leaves']:>6} ({r['leavers']:>2}) {r['dropped']:>8} {r['wall_s']:7.1f}",
            flush=True,
        )
        if r["reasons"]:
            print(f"{'':<16} reasons: {'; '.join(r['reasons'])}")
        if r["failures"]:
            print(f"{'':<16} not flown: {r['failures']}")
        for note in r["notes"]:
            print(f"{'':<16} {note}", flush=True)


if __name__ == "__main__":
    main()
