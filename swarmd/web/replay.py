"""A recorded flight served to the console as if it flew again: `load(DIR)` reads what
`swarmd simulate` or `swarmd run` left there, `Replay` is the console's feed of it.

What DIR may hold, tried in this order:
- `ticks.jsonl` (a live run's tick journal, which names its mission and its vehicles);
- `trajectory.npz` with `mission.json` (what `swarmd simulate` writes) or `--mission`;
- `flight.tlog` with `--mission` (any live run: the poses rebuilt from the vehicles' frames,
  their modes from swarmd's own reports).

Each page plays the flight on its own (play, pause, speed, seek), from the first tick, paused;
it gets, per shown tick, the frame, a summary (modes, clusters, survivors, in the network) and
the tick's events (splits, merges, inactivations) derived from the recording. At high speed,
ticks are skipped so that a page is sent at most MAX_FPS frames a second."""

from __future__ import annotations

import asyncio
import contextlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeGuard

import numpy as np

from swarmd.core.modes import FleetMode
from swarmd.daemon.outlet import FleetView, SwarmFrame
from swarmd.daemon.publish import mode_counts
from swarmd.daemon.rebuild import from_journal, from_tlog
from swarmd.daemon.ticklog import NAME as TICKS
from swarmd.daemon.ticklog import read
from swarmd.errors import ConfigError
from swarmd.mission import Mission, load_mission
from swarmd.record.trajectory import Trajectory
from swarmd.web.frames import encode
from swarmd.web.hub import Page, fleet_message, message

TLOG = "flight.tlog"
NPZ = "trajectory.npz"
MISSION = "mission.json"
MAX_FPS = 30.0
SPEEDS = (0.1, 100.0)


@dataclass(frozen=True)
class Recording:
    """A flight read back: its mission, the (network, sysid) of each index, its trajectory."""

    mission_id: str
    mission: Mission
    keys: list[tuple[int, int]]
    traj: Trajectory
    source: Path


def _npz(path: Path) -> Trajectory:
    try:
        with np.load(path, allow_pickle=False) as z:
            a = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: cannot read: {exc}") from None
    need = ("t", "fleet_pose", "fleet_mode", "fleet_cluster", "predator_pose", "target_pose")
    missing = [k for k in need if k not in a]
    if missing:
        raise ConfigError(f"{path}: not a swarmd trajectory (no {', '.join(missing)})")
    t_len = a["t"].shape[0]
    return Trajectory(
        a["t"], a["fleet_pose"], a["fleet_mode"], a["fleet_cluster"], a["predator_pose"],
        a.get("predator_mode", np.zeros(a["predator_pose"].shape[:2], dtype=np.int64)),
        a["target_pose"], a.get("target_mode", np.zeros(t_len, dtype=np.int64)),
        fleet_terminated=a.get("fleet_terminated"),
    )  # fmt: skip


def load(folder: Path, mission_path: str | None = None) -> Recording:
    """The flight recorded in `folder` (see the module's docstring); ConfigError saying what
    is missing."""
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such folder")
    given = None if mission_path is None else load_mission(mission_path)
    if (folder / TICKS).is_file():
        journal = read(folder / TICKS)
        if journal.params is None:
            raise ConfigError(f"{folder / TICKS}: the mission never flew a tick: nothing to show")
        _, traj = from_journal(journal)
        return Recording(journal.mission_id, journal.mission, journal.keys, traj, folder / TICKS)
    if (folder / NPZ).is_file():
        mission = given
        if mission is None and (folder / MISSION).is_file():
            mission = load_mission(folder / MISSION)
        if mission is None:
            raise ConfigError(
                f"{folder} has {NPZ} but no {MISSION}: say which mission with --mission"
            )
        traj = _npz(folder / NPZ)
        keys = [(0, i + 1) for i in range(traj.fleet_pose.shape[1])]
        return Recording(mission.name, mission, keys, traj, folder / NPZ)
    if (folder / TLOG).is_file():
        if given is None:
            raise ConfigError(
                f"{folder} has only {TLOG}: say which mission was flown with --mission"
            )
        _, traj = from_tlog(folder / TLOG, given)
        keys = [(0, i + 1) for i in range(traj.fleet_pose.shape[1])]
        return Recording(given.name, given, keys, traj, folder / TLOG)
    raise ConfigError(f"{folder}: neither {TICKS}, {NPZ} nor {TLOG} in it: nothing to replay")


def _clusters(traj: Trajectory) -> list[int]:
    """Per tick, how many clusters the network had."""
    return [int(np.unique(c[c >= 0]).size) for c in traj.fleet_cluster]


def _events(
    traj: Trajectory, keys: list[tuple[int, int]], clusters: list[int]
) -> list[list[dict[str, Any]]]:
    """Per tick, the events the recording shows there: splits, merges, inactivations."""
    out: list[list[dict[str, Any]]] = [[] for _ in traj.t]
    down = traj.terminated()
    for k in range(1, traj.t.size):
        t = float(traj.t[k])
        if clusters[k] != clusters[k - 1]:
            kind = "cluster_split" if clusters[k] > clusters[k - 1] else "cluster_merge"
            detail = f"{clusters[k - 1]} -> {clusters[k]} clusters"
            out[k].append({"kind": kind, "t": t, "vehicle": None, "sysid": None,
                           "network": None, "detail": detail})  # fmt: skip
        for i in np.flatnonzero(down[k] & ~down[k - 1]).tolist():
            network, sysid = keys[i]
            out[k].append({"kind": "inactivated", "t": t, "vehicle": i, "sysid": sysid,
                           "network": network, "detail": "caught by a predator"})  # fmt: skip
    return out


@dataclass(eq=False)
class _Play:
    """One page's playback."""

    k: int = 0
    playing: bool = False
    speed: float = 1.0
    moved: asyncio.Event = field(default_factory=asyncio.Event)
    task: asyncio.Task[None] | None = None


class Replay:
    """The console's feed of a Recording."""

    mode: Literal["replay"] = "replay"

    def __init__(self, rec: Recording) -> None:
        self.rec = rec
        traj = rec.traj
        self.t = traj.t
        self.dt = float(np.median(np.diff(traj.t))) if traj.t.size > 1 else rec.mission.dt
        self.mission = rec.mission
        self.fleet_text = fleet_message(FleetView(rec.mission_id, rec.mission, rec.keys))
        self.clusters = _clusters(traj)
        self.events = _events(traj, rec.keys, self.clusters)
        self.down = traj.terminated()
        self.plays: dict[Page, _Play] = {}

    def frame_at(self, k: int) -> SwarmFrame:
        traj = self.rec.traj
        mode = traj.fleet_mode[k]
        return SwarmFrame(
            float(traj.t[k]), traj.fleet_pose[k], np.zeros(mode.size), mode,
            traj.fleet_cluster[k], mode != FleetMode.INACTIVE, self.down[k],
            traj.predator_pose[k], np.ones(traj.predator_pose.shape[1], dtype=bool),
            traj.target_pose[k, :2],
        )  # fmt: skip

    def summary_at(self, k: int) -> str:
        traj = self.rec.traj
        mode = traj.fleet_mode[k]
        modes = mode_counts(mode)
        active = mode != FleetMode.INACTIVE
        centroid = traj.fleet_pose[k, active, :2].mean(axis=0) if active.any() else None
        last = k == self.t.size - 1
        return message(
            "summary",
            {
                "t": float(traj.t[k]),
                "mission_id": self.rec.mission_id,
                "mission_state": "done" if last else "flying",
                "modes": modes,
                "clusters": self.clusters[k],
                "survivors": int((~self.down[k]).sum()),
                "fleet": int(mode.size),
                "in_network": int(active.sum()),
                "min_separation": None,
                "spacing_compliance": None,
                "centroid": None if centroid is None else [float(c) for c in centroid],
            },
        )

    def state_text(self, p: _Play) -> str:
        return message(
            "replay",
            {"t0": float(self.t[0]), "t1": float(self.t[-1]), "t": float(self.t[p.k]),
             "playing": p.playing, "speed": p.speed},
        )  # fmt: skip

    def _show(self, page: Page, p: _Play, events_from: int | None = None) -> None:
        """Tick p.k to the page: the events since `events_from` (exclusive), summary, frame."""
        if events_from is not None:
            for k in range(events_from + 1, p.k + 1):
                for e in self.events[k]:
                    page.put(message("event", e))
        page.put(self.summary_at(p.k))
        page.show(self.frame_at(p.k))

    # The Feed --------------------------------------------------------------------------------

    def join(self) -> Page:
        page = Page()
        p = _Play()
        self.plays[page] = p
        page.put(self.fleet_text)
        page.put(self.state_text(p))
        self._show(page, p)
        p.task = asyncio.get_running_loop().create_task(self._play(page, p))
        return page

    def leave(self, page: Page) -> None:
        p = self.plays.pop(page, None)
        if p is not None and p.task is not None:
            p.task.cancel()

    def encoded(self, frame: SwarmFrame) -> bytes:
        return encode(frame)

    def handle(self, page: Page, data: dict[str, Any]) -> str | None:
        p = self.plays.get(page)
        if p is None:
            return "replay: this page has left"
        kind = data.get("type")
        if kind in ("play", "pause"):
            if set(data) != {"type"}:
                return f"{kind}: takes no other key"
            p.playing = kind == "play" and p.k < self.t.size - 1
        elif kind == "speed":
            v = data.get("speed")
            if set(data) != {"type", "speed"} or not _number(v) or not SPEEDS[0] <= v <= SPEEDS[1]:
                return f"speed: must be a number in [{SPEEDS[0]:g}, {SPEEDS[1]:g}], got {_show(v)}"
            p.speed = float(v)
        elif kind == "seek":
            t = data.get("t")
            if set(data) != {"type", "t"} or not _number(t):
                return f"seek: 't' must be a number of seconds, got {_show(t)}"
            p.k = int(np.clip(np.searchsorted(self.t, float(t) - 1e-9), 0, self.t.size - 1))
            self._show(page, p)
        else:
            return f"message {_show(kind)}: expected play, pause, speed or seek"
        page.put(self.state_text(p))
        p.moved.set()
        return None

    async def _play(self, page: Page, p: _Play) -> None:
        """Advance the page's playback while it plays, in (scaled) recorded time."""
        while True:
            if not p.playing:
                p.moved.clear()
                await p.moved.wait()
                continue
            k0, skip = p.k, _skip(p.speed, self.dt)
            p.moved.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(p.moved.wait(), self.dt * skip / p.speed)
                continue  # a seek, speed or pause came first: go on from there
            p.k = min(k0 + skip, self.t.size - 1)
            if p.k == self.t.size - 1:
                p.playing = False
            self._show(page, p, events_from=k0)
            if not p.playing or p.k // skip % 10 == 0:
                page.put(self.state_text(p))


def _skip(speed: float, dt: float) -> int:
    """Ticks to advance per frame sent: as many as keep the page at MAX_FPS or below."""
    return max(1, math.ceil(speed / (dt * MAX_FPS)))


def _number(v: object) -> TypeGuard[float]:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _show(v: object) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."
