"""ticks.jsonl: a live mission's journal, one JSON line per guidance tick, appended and flushed
as the mission flies, so that a swarmd killed mid-flight (SIGKILL, a power cut) leaves on disk
what `swarmd report` needs to rebuild metrics.json and trajectory.npz: what the fleet saw and
decided at each tick, which flight.tlog (the vehicles' frames) cannot tell.

Lines, each a JSON object with a `kind`:
- `mission` (first): the format's name and version, the mission id, the mission (its JSON);
- `start` (once the mission flies, before its first tick): the metric accumulator's
  parameters, and the (network, system id) of each fleet index;
- `tick`: mission time t, the clock's Unix stamp of the telemetry it read (flight.tlog's clock:
  the poses are the newest GLOBAL_POSITION_INT and ATTITUDE stamped at or before), the fleet's
  poses, modes, clusters, who flew in the network and who reported flight termination,
  nearest-neighbour distances, the communication links, the threat picture (predators' poses,
  which were seen, the target) and the tick's timing;
- `end`: why the mission ended (absent when swarmd died).
A last line cut short by a kill is dropped; any other bad line is an error naming the file and
line. Version 2 writes a tick's arrays as base64 of their little-endian bytes (`ARRAYS` gives
each one's type; floats stay float64, so a rebuild reads back exactly what flew): at 1,000 UAVs
with six links each, a tick as JSON lists took 13 ms of the daemon's loop and 248 kB, in version
2 0.9 ms and 180 kB (benchmarks/ticklog.py, the same run). Version 1 journals (JSON lists,
non-finite floats as JSON's NaN/Infinity extensions) are still read.

The file is created exclusively: a journal is never truncated."""

from __future__ import annotations

import base64
import binascii
import contextlib
import json
import logging
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO

import numpy as np

from swarmd.core.fleet import FleetInfo
from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.errors import ConfigError, MissionError
from swarmd.mission import Mission, mission_from_data
from swarmd.record.metrics import MetricsAccumulator

log = logging.getLogger(__name__)

NAME = "ticks.jsonl"
FORMAT = "swarmd ticks"
VERSION = 2
READS = (1, 2)
ARRAYS = {
    "pose": "<f8", "mode": "|i1", "cluster": "<i4", "active": "|b1", "terminated": "|b1",
    "nearest": "<f8", "edge_i": "<i4", "edge_j": "<i4", "edge_dist": "<f8", "pred_pose": "<f8",
    "pred_seen": "|b1", "target": "<f8",
}  # fmt: skip
"""Version 2's type of each array of a tick: mode codes fit a signed byte, cluster labels and fleet
indices 32 bits, floats are kept whole."""
MAX_LINE = 16 << 20  # characters: no tick of a fleet swarmd can hear is longer


@dataclass(frozen=True, slots=True)
class Params:
    """The metric accumulator's parameters, as the mission's start fixed them."""

    r: float
    eps: float
    r_ft: float
    dt: float
    fleet_size: int
    n_predators: int

    @staticmethod
    def of(acc: MetricsAccumulator) -> Params:
        return Params(acc.r, acc.eps, acc.r_ft, acc.dt, acc.fleet_size, acc.n_predators)

    def accumulator(self) -> MetricsAccumulator:
        return MetricsAccumulator(**asdict(self))


@dataclass(frozen=True, slots=True)
class TickRecord:
    """One tick as journalled (arrays as in the daemon)."""

    t: float
    unix: float
    pose: FloatArray  # (N, 3)
    mode: IntArray  # (N,)
    cluster: IntArray  # (N,)
    active: BoolArray  # (N,)
    terminated: BoolArray  # (N,) reported flight termination
    nearest: FloatArray  # (N,)
    edges: tuple[IntArray, IntArray, FloatArray]
    n_clusters: int
    pred_pose: FloatArray  # (P, 3)
    pred_seen: BoolArray  # (P,)
    target: FloatArray  # (2,)
    timing: tuple[float, float, float]  # latency, sending (wall s), behind (mission s)


def _packed(a: np.ndarray, field: str) -> str:
    """An array as version 2 writes it: base64 of its bytes as ARRAYS[field]."""
    return base64.b64encode(np.ascontiguousarray(a, dtype=ARRAYS[field]).tobytes()).decode()


def _unpacked(value: object, field: str, dtype: type) -> np.ndarray:
    """A version 2 array back (flat); ValueError if it is not one."""
    if not isinstance(value, str):
        raise TypeError(f"{field}: not a base64 string")
    try:
        raw = base64.b64decode(value, validate=True)
    except (binascii.Error, ValueError):
        raise ValueError(f"{field}: not base64") from None
    kind = np.dtype(ARRAYS[field])
    if len(raw) % kind.itemsize:
        raise ValueError(f"{field}: {len(raw)} bytes, not a whole number of {kind} values")
    return np.frombuffer(raw, dtype=kind).astype(dtype)


class TickWriter:
    """`with TickWriter(path, mission_id, mission) as j: j.tick(acc, ...); j.end(why)`.
    Each line is flushed as written (the kernel keeps it if the process is killed)."""

    def __init__(self, path: Path, mission_id: str, mission: Mission) -> None:
        self.path = path
        self.mission_id = mission_id
        self.mission = mission
        self._file: TextIO | None = None

    def __enter__(self) -> TickWriter:
        try:
            self._file = self.path.open("x", encoding="utf-8", buffering=1)
        except FileExistsError:
            exists = f"{self.path}: already exists; a journal is never overwritten"
            raise ConfigError(exists) from None
        self._line(
            {
                "kind": "mission",
                "format": FORMAT,
                "version": VERSION,
                "mission_id": self.mission_id,
                "mission": json.loads(self.mission.model_dump_json()),
            }
        )
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def _line(self, obj: dict[str, Any]) -> None:
        """One line; a write that fails (a full disk) stops the journal, never the flight."""
        if self._file is None:
            return
        problem = ""
        try:
            self._file.write(json.dumps(obj, separators=(",", ":")) + "\n")
        except OSError as exc:
            problem = exc.strerror or type(exc).__name__
        if problem:
            log.error("%s: cannot write the tick journal (%s): no more ticks journalled",
                      self.path, problem)  # fmt: skip
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None

    def start(self, acc: MetricsAccumulator, network: IntArray, sysid: IntArray) -> None:
        """The mission flies (once, before its first tick): the accumulator it is measured
        with, and who flies it (each fleet index's MAVLink network and system id)."""
        keys = [[int(n), int(i)] for n, i in zip(network.tolist(), sysid.tolist(), strict=True)]
        self._line({"kind": "start", **asdict(Params.of(acc)), "keys": keys})

    def tick(
        self,
        t: float,
        unix: float,
        pose: FloatArray,
        mode: IntArray,
        active: BoolArray,
        terminated: BoolArray,
        info: FleetInfo,
        pred_pose: FloatArray,
        pred_seen: BoolArray,
        target: FloatArray,
        timing: tuple[float, float, float],
    ) -> None:
        """One tick (after the `start` line)."""
        self._line(
            {
                "kind": "tick",
                "t": t,
                "unix": unix,
                "pose": _packed(pose, "pose"),
                "mode": _packed(mode, "mode"),
                "cluster": _packed(info.cluster, "cluster"),
                "active": _packed(active, "active"),
                "terminated": _packed(terminated, "terminated"),
                "nearest": _packed(info.nearest, "nearest"),
                "edges": [
                    _packed(info.edge_i, "edge_i"),
                    _packed(info.edge_j, "edge_j"),
                    _packed(info.edge_dist, "edge_dist"),
                ],
                "n_clusters": int(info.n_clusters),
                "pred_pose": _packed(pred_pose, "pred_pose"),
                "pred_seen": _packed(pred_seen, "pred_seen"),
                "target": _packed(target[:2], "target"),
                "timing": list(timing),
            }
        )

    def end(self, why: str) -> None:
        self._line({"kind": "end", "ended": why})


@dataclass(slots=True)
class Journal:
    """A journal read back."""

    path: Path
    mission_id: str
    mission: Mission
    params: Params | None = None  # None: no tick was flown
    keys: list[tuple[int, int]] = field(default_factory=list)  # (network, sysid) per index
    ticks: list[TickRecord] = field(default_factory=list)
    ended: str | None = None  # None: swarmd died before the end
    cut: bool = False  # the last line was cut short (the process was killed writing it)
    version: int = VERSION


def _array(
    value: object, dtype: type, shape: tuple[int, ...], what: str, version: int = 1
) -> np.ndarray:
    if version >= 2 and what in ARRAYS:
        flat = _unpacked(value, what, dtype)
        value = flat.reshape(shape) if flat.size == math.prod(shape) else flat
    try:
        a: np.ndarray = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: not an array of {dtype.__name__}") from None
    if a.shape != shape and not (a.size == 0 and math.prod(shape) == 0):
        raise ValueError(f"{what}: shape {a.shape}, expected {shape}")
    return a.reshape(shape)


def _tick(obj: dict[str, Any], n: int, p: int, version: int) -> TickRecord:
    edges = obj["edges"]
    if not isinstance(edges, list) or len(edges) != 3:
        raise ValueError("edges: expected [i, j, dist]")
    if version >= 2:
        flat = [_unpacked(v, f, t) for v, f, t in zip(
            edges, ("edge_i", "edge_j", "edge_dist"), (np.int64, np.int64, np.float64),
            strict=True,
        )]  # fmt: skip
        e = flat[0].size
        if any(a.size != e for a in flat):
            raise ValueError("edges: i, j and dist of different lengths")
        edges = flat
    else:
        e = len(edges[0]) if isinstance(edges[0], list) else -1
    ei = _array(edges[0], np.int64, (e,), "edges")
    ej = _array(edges[1], np.int64, (e,), "edges")
    if e and (ei.min() < 0 or ej.min() < 0 or ei.max() >= n or ej.max() >= n):
        raise ValueError(f"edges: a vehicle index outside 0..{n - 1}")
    timing = _array(obj["timing"], np.float64, (3,), "timing")
    return TickRecord(
        t=float(obj["t"]),
        unix=float(obj["unix"]),
        pose=_array(obj["pose"], np.float64, (n, 3), "pose", version),
        mode=_array(obj["mode"], np.int64, (n,), "mode", version),
        cluster=_array(obj["cluster"], np.int64, (n,), "cluster", version),
        active=_array(obj["active"], np.bool_, (n,), "active", version),
        terminated=_array(obj["terminated"], np.bool_, (n,), "terminated", version),
        nearest=_array(obj["nearest"], np.float64, (n,), "nearest", version),
        edges=(ei, ej, _array(edges[2], np.float64, (e,), "edges")),
        n_clusters=int(obj["n_clusters"]),
        pred_pose=_array(obj["pred_pose"], np.float64, (p, 3), "pred_pose", version),
        pred_seen=_array(obj["pred_seen"], np.bool_, (p,), "pred_seen", version),
        target=_array(obj["target"], np.float64, (2,), "target", version),
        timing=(float(timing[0]), float(timing[1]), float(timing[2])),
    )


def read(path: Path) -> Journal:
    """Read a journal; ConfigError naming the file, the line and the problem if it is not one
    (a last line cut short by a kill is dropped and noted in `cut`)."""
    try:
        lines = path.read_text(encoding="utf-8").split("\n")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the tick journal: {exc}") from None
    complete = lines[:-1]  # every complete line ends with a newline; the rest was cut short
    journal: Journal | None = None
    for number, line in enumerate(complete, start=1):
        where = f"{path}, line {number}"
        try:
            journal = _fold(journal, _object(line), path, where)
        except MissionError as exc:
            raise ConfigError(f"{where}: the mission: {'; '.join(exc.problems)}") from None
        except (ValueError, KeyError, TypeError, OverflowError) as exc:
            raise ConfigError(f"{where}: {type(exc).__name__}: {exc}") from None
    if journal is None:
        raise ConfigError(f"{path}: not a tick journal: no complete mission line")
    journal.cut = lines[-1] != ""
    return journal


def _object(line: str) -> dict[str, Any]:
    if len(line) > MAX_LINE:
        raise ValueError(f"longer than {MAX_LINE} characters")
    obj = json.loads(line)
    if not isinstance(obj, dict):
        raise TypeError("not a JSON object")
    return obj


def _fold(journal: Journal | None, obj: dict[str, Any], path: Path, where: str) -> Journal:
    kind = obj.get("kind")
    if journal is None:
        if kind != "mission" or obj.get("format") != FORMAT:
            raise ValueError(f"not a tick journal (the first line is not a {FORMAT!r} line)")
        if obj.get("version") not in READS:
            raise ValueError(f"version {obj.get('version')!r}, this swarmd reads {READS}")
        mission_id = obj["mission_id"]
        if not isinstance(mission_id, str):
            raise ValueError("mission_id: not a string")
        version = int(obj["version"])
        return Journal(path, mission_id, mission_from_data(obj["mission"], where), version=version)
    if kind == "start" and journal.params is None:
        n, n_pred = obj["fleet_size"], obj["n_predators"]
        if not all(isinstance(v, int) and 0 <= v <= 1 << 16 for v in (n, n_pred)):
            raise ValueError("fleet_size, n_predators: not counts")
        r, eps, r_ft, dt = (float(obj[k]) for k in ("r", "eps", "r_ft", "dt"))
        journal.params = Params(r, eps, r_ft, dt, n, n_pred)
        keys = _array(obj["keys"], np.int64, (n, 2), "keys")
        journal.keys = [(int(a), int(b)) for a, b in keys.tolist()]
    elif kind == "tick" and journal.params is not None and journal.ended is None:
        p = journal.params
        journal.ticks.append(_tick(obj, p.fleet_size, p.n_predators, journal.version))
    elif kind == "end" and journal.ended is None:
        journal.ended = str(obj["ended"])
    else:
        raise ValueError(f"unexpected {kind!r} line here")
    return journal
