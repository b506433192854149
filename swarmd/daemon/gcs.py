"""What swarmd itself tells a ground station, besides the vehicles' own traffic it forwards.

Per vehicle, as a companion component of that vehicle (its system id, component 191, so
QGroundControl files the values and messages under the vehicle): NAMED_VALUE_INT `swm_mode`
(the swarm mode code, swarmd.core.modes.FleetMode) and `swm_clus` (the cluster label, -1 out of
the network) once a second, and a STATUSTEXT when its swarm mode changes (at most one a second
per vehicle, the newest) or it leaves, rejoins, is taken over or handed back. For the swarm, as
swarmd (255/191): a STATUSTEXT when the network splits or merges (at most one a second, the
newest count: a network flickering at its edge said it 7 times a second), and swarmd's
heartbeat."""

from __future__ import annotations

import math

import numpy as np

from swarmd import mavlink as mav
from swarmd.core.modes import FleetMode
from swarmd.daemon.link import COMPID

INFO, NOTICE, WARNING = 6, 5, 4  # MAV_SEVERITY
VALUES_PERIOD = 1.0  # mission seconds between a vehicle's NAMED_VALUE_INTs
MODE_TEXT_PERIOD = 1.0  # at most one mode STATUSTEXT per vehicle per this
CLUSTER_TEXT_PERIOD = 1.0  # at most one split/merge STATUSTEXT per this, saying the newest count


TEXT_CHUNK = 50  # characters in one STATUSTEXT


class Texts:
    """STATUSTEXTs of any length, as MAVLink 2 chunks them: a text of at most 50 characters is
    one message with id 0; a longer one is split into chunks sharing an id of their own (1 ..
    65535, then around again), numbered by chunk_seq, and ended by a chunk shorter than 50 (an
    empty one when the text fills its last), which is how QGroundControl puts them together."""

    def __init__(self) -> None:
        self.last_id = 0

    def __call__(self, severity: int, text: str) -> list[mav.Message]:
        if len(text) <= TEXT_CHUNK:
            return [mav.build("STATUSTEXT", severity=severity, text=text, id=0, chunk_seq=0)]
        self.last_id = self.last_id % 0xFFFF + 1
        chunks = [text[k : k + TEXT_CHUNK] for k in range(0, len(text), TEXT_CHUNK)]
        if len(chunks[-1]) == TEXT_CHUNK:
            chunks.append("")
        return [
            mav.build("STATUSTEXT", severity=severity, text=c, id=self.last_id, chunk_seq=k)
            for k, c in enumerate(chunks)
        ]


def named_int(time_boot_ms: int, name: str, value: int) -> mav.Message:
    return mav.build("NAMED_VALUE_INT", time_boot_ms=time_boot_ms, name=name[:10], value=value)


class GcsReporter:
    """Companion codecs per vehicle and what was last said, so only changes are sent."""

    def __init__(self, keys: list[tuple[int, int]], key: bytes | None) -> None:
        self.keys = keys
        self.codecs = [mav.Codec(sysid, COMPID, key=key, link_id=net) for net, sysid in keys]
        n = len(keys)
        self.mode_said = np.full(n, -1, dtype=np.int64)
        self.mode_at = np.full(n, -math.inf)
        self.values_at = -math.inf
        self.clusters_said = -1
        self.clusters_at = -math.inf
        self.texts = Texts()  # one id sequence for everything swarmd says

    def vehicle(self, index: int, msg: mav.Message) -> tuple[int, bytes]:
        """(network, frame) of `msg` from vehicle `index`'s companion component."""
        return self.keys[index][0], self.codecs[index].encode(msg)

    def tick(
        self, t: float, boot_ms: int, mode: np.ndarray, cluster: np.ndarray, n_clusters: int
    ) -> tuple[list[tuple[int, bytes]], list[mav.Message]]:
        """The frames to send after a guidance tick: per-vehicle ones (network, frame), and
        swarm-wide messages for swarmd's own codec."""
        out: list[tuple[int, bytes]] = []
        changed = np.flatnonzero((mode != self.mode_said) & (t - self.mode_at >= MODE_TEXT_PERIOD))
        for i in changed.tolist():
            name = FleetMode(int(mode[i])).name
            out.extend(self.vehicle(i, m) for m in self.texts(INFO, f"swarm: {name}"))
            self.mode_said[i], self.mode_at[i] = mode[i], t
        if t - self.values_at >= VALUES_PERIOD:
            self.values_at = t
            for i in range(len(self.keys)):
                out.append(self.vehicle(i, named_int(boot_ms, "swm_mode", int(mode[i]))))
                out.append(self.vehicle(i, named_int(boot_ms, "swm_clus", int(cluster[i]))))
        swarm: list[mav.Message] = []
        if n_clusters != self.clusters_said and t - self.clusters_at >= CLUSTER_TEXT_PERIOD:
            if self.clusters_said >= 0:
                verb = "split into" if n_clusters > self.clusters_said else "merged into"
                noun = "cluster" if n_clusters == 1 else "clusters"
                swarm.extend(self.texts(NOTICE, f"swarm network {verb} {n_clusters} {noun}"))
            self.clusters_said, self.clusters_at = n_clusters, t
        return out, swarm
