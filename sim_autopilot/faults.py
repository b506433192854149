"""A mission's faults as a pure schedule, and the fate of one datagram on an impaired link.

The schedule answers, at a mission time: which fleet vehicles' links are silent (`silent`),
which vehicles' processes are dead (`dead`), and how each direction of a vehicle's link is
impaired (`channels`: loss, delay with jitter, duplication). `fates` draws what becomes of one
datagram on such a link: no copy (lost), one, or two (duplicated), each with its delay. The
fleet host (sim_autopilot.injection) applies the answers to the vehicles' sockets each physics
tick; the sockets (sim_autopilot.transport) draw the fates.

Mission time counts from the moment the first vehicle of the fleet enters OFFBOARD; before that
(`None`) no mission fault acts. A window is half-open, [start, end): acting from its start, over
at its end. A window that starts at -inf (`BOOT`, from sim-autopilot's command-line flags) acts
from the moment the process starts, before the mission too.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from swarmd.mission import Fault, Mission
from swarmd.mission import model as m

BOOT = -math.inf  # a window starting at process start, before the mission

To = Literal["to_vehicle", "from_vehicle"]
DIRECTIONS: tuple[To, To] = ("to_vehicle", "from_vehicle")


@dataclass(frozen=True, slots=True)
class Silence:
    """Fleet vehicle `vehicle` hears and says nothing from `start` to `end` (mission seconds;
    `end` = inf: never again)."""

    vehicle: int
    start: float
    end: float


@dataclass(frozen=True, slots=True)
class Death:
    """Fleet vehicle `vehicle`'s process is dead from `start` to `end` (inf: for good); it
    boots afresh at `end`."""

    vehicle: int
    start: float
    end: float


@dataclass(frozen=True, slots=True)
class Delay:
    """A one-way delay, s: `mean` plus 'normal' N(0, jitter) cut at 0, or 'uniform' in
    [mean - jitter, mean + jitter]."""

    mean: float
    jitter: float = 0.0
    distribution: Literal["normal", "uniform"] = "normal"

    def draw(self, rng: np.random.Generator) -> float:
        """One delay, s."""
        if self.jitter == 0.0:
            return self.mean
        if self.distribution == "uniform":
            return float(rng.uniform(self.mean - self.jitter, self.mean + self.jitter))
        return max(0.0, float(rng.normal(self.mean, self.jitter)))


NO_DELAY = Delay(0.0)


@dataclass(frozen=True, slots=True)
class Channel:
    """One impairment of one direction of a link: lose with `loss`, else delay by `delay`,
    then deliver a second copy (delayed on its own) with `duplicate`."""

    loss: float = 0.0
    delay: Delay = NO_DELAY
    duplicate: float = 0.0


@dataclass(frozen=True, slots=True)
class Impairment:
    """A Channel on vehicle `vehicle`'s link (None: every link), in `direction`s, over
    [start, end)."""

    vehicle: int | None
    start: float
    end: float
    direction: To
    channel: Channel


Scheduled = Silence | Death | Impairment


def _end(end_s: float | None) -> float:
    return math.inf if end_s is None else end_s


def _directions(direction: str) -> tuple[To, ...]:
    return DIRECTIONS if direction == "both" else (direction,)  # type: ignore[return-value]


def from_fault(fault: Fault, start: float | None = None) -> tuple[Scheduled, ...]:
    """One mission fault as scheduled windows (an impairment one per direction it acts in);
    `start` overrides its start (BOOT for the command line's)."""
    t0 = fault.start_s if start is None else start
    t1 = _end(fault.end_s)
    if isinstance(fault, m.LinkSilence):
        return (Silence(fault.vehicle, t0, t1),)
    if isinstance(fault, m.ProcessDeath):
        return (Death(fault.vehicle, t0, t1),)
    if isinstance(fault, m.PacketLoss):
        return tuple(
            Impairment(fault.vehicle, t0, t1, d, Channel(loss=p))
            for d, p in zip(DIRECTIONS, (fault.to_vehicle, fault.from_vehicle), strict=True)
            if p > 0.0
        )
    if isinstance(fault, m.Latency):
        delay = Delay(fault.mean_ms / 1e3, fault.jitter_ms / 1e3, fault.distribution)
        channel = Channel(delay=delay)
    else:
        channel = Channel(duplicate=fault.probability)
    return tuple(
        Impairment(fault.vehicle, t0, t1, d, channel) for d in _directions(fault.direction)
    )


def schedule(mission: Mission) -> tuple[Scheduled, ...]:
    """The mission's faults in file order, null ends made infinite."""
    return tuple(s for f in mission.faults for s in from_fault(f))


def acting(window: Scheduled, t: float | None) -> bool:
    if t is None:
        return window.start == BOOT
    return window.start <= t < window.end


def silent(faults: Iterable[Scheduled], t: float | None) -> frozenset[int]:
    """The fleet indices whose link is silent at mission time `t` (None: not started)."""
    return frozenset(f.vehicle for f in faults if isinstance(f, Silence) and acting(f, t))


def dead(faults: Iterable[Scheduled], t: float | None) -> frozenset[int]:
    """The fleet indices whose process is dead at mission time `t`."""
    return frozenset(f.vehicle for f in faults if isinstance(f, Death) and acting(f, t))


def channels(
    faults: Iterable[Scheduled], vehicle: int, direction: To, t: float | None
) -> tuple[Channel, ...]:
    """The impairments of `vehicle`'s link in `direction` at `t`, in schedule order: a
    datagram passes through each in turn, as through links in series."""
    return tuple(
        f.channel
        for f in faults
        if isinstance(f, Impairment)
        and f.direction == direction
        and f.vehicle in (None, vehicle)
        and acting(f, t)
    )


def fates(rng: np.random.Generator, chain: Sequence[Channel]) -> tuple[float, ...]:
    """What becomes of one datagram through `chain`: the delay (s) of each copy delivered;
    () lost. Each channel loses a copy with its loss, delays it, and doubles it with its
    duplicate probability; with no jitter every copy of every datagram has the same delay,
    so the order sent is the order delivered."""
    delays = [0.0]
    for channel in chain:
        kept: list[float] = []
        for d in delays:
            if channel.loss > 0.0 and rng.random() < channel.loss:
                continue
            copies = 2 if channel.duplicate > 0.0 and rng.random() < channel.duplicate else 1
            kept.extend(d + channel.delay.draw(rng) for _ in range(copies))
        delays = kept
    return tuple(delays)


def link_rng(seed: int, vehicle: int, direction: To) -> np.random.Generator:
    """The generator of one direction of one vehicle's link: from the mission seed, the fleet
    index and the direction, so a run's fates depend on nothing else (not on the other
    direction's traffic, nor on the fleet's size)."""
    return np.random.default_rng([seed, vehicle, DIRECTIONS.index(direction), 0x11A4])
