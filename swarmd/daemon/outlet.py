"""Where the daemon's story goes: outlets. An outlet takes the MQTT payloads (summary, vehicle
states, events, mission statuses) as the MQTT bridge does; a view (the browser console) takes
them too, and also the fleet of each mission and a `SwarmFrame` of every tick. The daemon knows
only these two shapes and a `Fanout` of them, never what is behind them (MQTT, a web server),
so that every view is another view of what MQTT publishes, fed from the same place
(publish.py). Nothing here may block or raise into the flight."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from contextlib import AbstractAsyncContextManager
from dataclasses import dataclass
from typing import Protocol

from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.mission import Mission
from swarmd.mqtt.bridge import OnCommand, OnUpload
from swarmd.mqtt.payloads import MissionState, Outbound

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, eq=False)
class SwarmFrame:
    """The swarm at mission time t, for a view: per vehicle (n,) and per predator (m,), in the
    world frame (x east, y north, metres; headings in radians counter-clockwise from east)."""

    t: float
    pose: FloatArray  # (n, 3): x, y, heading
    age: FloatArray  # (n,) s since the vehicle's newest position (0 offline)
    mode: IntArray  # (n,) FleetMode codes
    cluster: IntArray  # (n,) -1 outside the network
    active: BoolArray  # (n,) in the network
    terminated: BoolArray  # (n,)
    pred_pose: FloatArray  # (m, 3); NaN for a predator never reported
    pred_seen: BoolArray  # (m,) seen by the swarm now
    target: FloatArray  # (2,)


@dataclass(frozen=True, slots=True)
class FleetView:
    """A mission's fleet as it starts: its id, the mission, (network, sysid) per fleet index."""

    mission_id: str
    mission: Mission
    keys: list[tuple[int, int]]


class Outlet(Protocol):
    """Takes what MQTT publishes (swarmd.mqtt.bridge.MqttBridge is one)."""

    def publish(self, payload: Outbound) -> None: ...

    def set_mission_state(
        self, mission_id: str, state: MissionState, errors: Iterable[str] = ()
    ) -> None: ...


class View(Outlet, Protocol):
    """An outlet that draws the swarm: it also takes each mission's fleet and every tick."""

    def fleet(self, fleet: FleetView) -> None: ...

    def frame(self, frame: SwarmFrame) -> None: ...


class Fanout:
    """Every outlet and view at once, each shielded from the others: one that raises is logged
    (once per outlet) and the rest still get the message."""

    def __init__(self, outlets: Iterable[Outlet] = (), views: Iterable[View] = ()) -> None:
        self.views = list(views)
        self.outlets: list[Outlet] = [*outlets, *self.views]
        self._failed: set[int] = set()

    def __bool__(self) -> bool:
        return bool(self.outlets)

    def _guard(self, who: object, what: str, exc: Exception) -> None:
        if id(who) not in self._failed:
            self._failed.add(id(who))
            log.error("%s failed on %s: %r (further failures not logged)", who, what, exc)

    def publish(self, payload: Outbound) -> None:
        for o in self.outlets:
            try:
                o.publish(payload)
            except Exception as exc:  # a view's bug must not stop the flight
                self._guard(o, "publish", exc)

    def set_mission_state(
        self, mission_id: str, state: MissionState, errors: Iterable[str] = ()
    ) -> None:
        said = tuple(errors)
        for o in self.outlets:
            try:
                o.set_mission_state(mission_id, state, said)
            except Exception as exc:
                self._guard(o, "set_mission_state", exc)

    def fleet(self, fleet: FleetView) -> None:
        for v in self.views:
            try:
                v.fleet(fleet)
            except Exception as exc:
                self._guard(v, "fleet", exc)

    def frame(self, frame: SwarmFrame) -> None:
        for v in self.views:
            try:
                v.frame(frame)
            except Exception as exc:
                self._guard(v, "frame", exc)


@dataclass(frozen=True, slots=True)
class Control:
    """What a view that takes orders (the console's operator) is handed: the same two
    callbacks as the MQTT bridge (orders.py), and `say`, which publishes an answer (an upload's
    verdict) to every outlet, so that MQTT hears of the console's uploads and the console of
    MQTT's."""

    on_upload: OnUpload
    on_command: OnCommand
    say: Callable[[Outbound], None]


ViewFactory = Callable[[Control], AbstractAsyncContextManager[View]]
"""Builds a view, given what it may order; entered for the daemon's life."""
