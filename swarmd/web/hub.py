"""The console's view of the daemon: a `View` (swarmd.daemon.outlet) that keeps what a page
needs on connecting (the fleet, the newest summary, the last events, the uploads and their
verdicts) and fans everything out to the connected pages.

Nothing here ever waits on a page: `publish`, `fleet` and `frame` only store and wake. Each
page has a bounded queue of text messages and one slot for the newest frame, which a newer one
replaces (a slow page skips frames, it never delays the flight or the other pages); a page whose
text queue overflows is dropped, and reconnects to a fresh snapshot. A frame is encoded once,
when the first page asks for it, not in the daemon's tick."""

from __future__ import annotations

import asyncio
import json
import math
from collections import OrderedDict, deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Literal

from swarmd.core.modes import mode_names
from swarmd.daemon.outlet import FleetView, SwarmFrame
from swarmd.mission import Mission
from swarmd.mqtt.payloads import Event, MissionState, MissionStatus, Outbound, Summary
from swarmd.web.frames import encode

EVENTS_KEPT = 200
UPLOADS_KEPT = 100
TEXT_QUEUE = 1000  # text messages a page may be behind before it is dropped


def message(kind: str, body: dict[str, Any]) -> str:
    """A text message: `type` first, then the body (NaN and infinities as null)."""
    return json.dumps({"type": kind, **_finite(body)}, allow_nan=False)


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def fleet_message(fleet: FleetView) -> str:
    """The `fleet` message (CONSOLE.md) of a mission's fleet."""
    m = fleet.mission
    o = m.origin
    return message(
        "fleet",
        {
            "mission_id": fleet.mission_id,
            "name": m.name,
            "dt": m.dt,
            "r": m.spacing.r,
            "r_ft": m.target.r_ft,
            "r_p": m.guidance.r_p,
            "R_ps": m.predators.R_ps,
            "target": list(m.target.position),
            "origin": {"lat": o.lat, "lon": o.lon, "alt": o.alt},
            "keys": [list(k) for k in fleet.keys],
            "modes": mode_names()["fleet"],
            "n_predators": len(m.predators.agents),
        },
    )


@dataclass(eq=False)
class Page:
    """One connected page: its text messages in order, and the newest frame not yet sent."""

    texts: asyncio.Queue[str] = field(default_factory=lambda: asyncio.Queue(TEXT_QUEUE))
    frame: SwarmFrame | None = None
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    dropped: bool = False

    def put(self, text: str) -> None:
        try:
            self.texts.put_nowait(text)
        except asyncio.QueueFull:
            self.dropped = True  # behind by a thousand messages: start it afresh
        self.wake.set()

    def show(self, frame: SwarmFrame) -> None:
        self.frame = frame
        self.wake.set()


class Hub:
    """What the console serves live: the newest of each kind, and the pages to tell."""

    mode: Literal["live"] = "live"

    def __init__(self) -> None:
        self.pages: set[Page] = set()
        self.fleet_text: str | None = None
        self.mission: Mission | None = None
        self.summary_text: str | None = None
        self.events: deque[str] = deque(maxlen=EVENTS_KEPT)
        self.uploads: OrderedDict[str, dict[str, Any]] = OrderedDict()  # id -> status
        self.status_text: str | None = None
        self.newest: SwarmFrame | None = None
        self._encoded: tuple[SwarmFrame, bytes] | None = None
        self.frames = 0

    # The View's side: from the daemon, never waiting --------------------------------------

    def publish(self, payload: Outbound) -> None:
        if isinstance(payload, Summary):
            self.summary_text = message("summary", payload.model_dump(mode="json"))
            self._tell(self.summary_text)
        elif isinstance(payload, Event):
            text = message("event", payload.model_dump(mode="json"))
            self.events.append(text)
            self._tell(text)
        elif isinstance(payload, MissionStatus):
            self._status(payload)
        # Vehicle states are in every frame; command statuses answer their own sender.

    def set_mission_state(
        self, mission_id: str, state: MissionState, errors: Iterable[str] = ()
    ) -> None:
        self._status(MissionStatus(id=mission_id, state=state, errors=tuple(errors)))

    def fleet(self, fleet: FleetView) -> None:
        self.mission = fleet.mission
        self.fleet_text = fleet_message(fleet)
        self._tell(self.fleet_text)

    def frame(self, frame: SwarmFrame) -> None:
        self.newest = frame
        self.frames += 1
        for page in self.pages:
            page.show(frame)

    # The pages' side -----------------------------------------------------------------------

    def snapshot(self) -> list[str]:
        """What a page is told first, oldest first."""
        kept = [self.fleet_text, self.summary_text, *self.events, self.queue_text()]
        return [t for t in (*kept, self.status_text) if t is not None]

    def join(self) -> Page:
        """A new page, told the snapshot, then everything as it comes."""
        page = Page()
        for text in self.snapshot():
            page.put(text)
        if self.newest is not None:
            page.show(self.newest)
        self.pages.add(page)
        return page

    def leave(self, page: Page) -> None:
        self.pages.discard(page)

    def handle(self, page: Page, data: dict[str, Any]) -> str | None:  # noqa: ARG002
        """Live, a page sends nothing on the socket: orders go through the API."""
        return f"message {str(data.get('type'))[:40]!r}: live, the socket only listens"

    def encoded(self, frame: SwarmFrame) -> bytes:
        """The frame's bytes, encoded once however many pages show it."""
        if self._encoded is None or self._encoded[0] is not frame:
            self._encoded = (frame, encode(frame))
        return self._encoded[1]

    def queue_text(self) -> str:
        return message("queue", {"items": list(self.uploads.values())})

    def _status(self, status: MissionStatus) -> None:
        body = status.model_dump(mode="json")
        self.status_text = message("status", body)
        if status.id is not None:
            self.uploads.pop(status.id, None)  # the newest fate last
            self.uploads[status.id] = body
            while len(self.uploads) > UPLOADS_KEPT:
                self.uploads.popitem(last=False)
        self._tell(self.status_text)
        self._tell(self.queue_text())

    def _tell(self, text: str) -> None:
        for page in self.pages:
            page.put(text)
