"""Mode codes of the automata of Figs. 2-4, as small integers stored in per-agent arrays."""

from __future__ import annotations

from enum import IntEnum


class FleetMode(IntEnum):
    """Fig. 2: a UAV's mode."""

    FORAGING = 0  # going to the target with the school
    EVADING = 1  # a predator is within 2 r_p (zones II-IV of Fig. 6)
    REUNITING = 2  # the network is split; clusters pull toward each other (eq. 14)
    PURSUING = 3  # the target is within reach: chase it or gather on it
    INACTIVE = 4  # caught by a predator (within r_down); out of the network for good


class PredatorMode(IntEnum):
    """Fig. 3."""

    IDLE = 0
    HUNTING = 1
    RETURNING = 2  # abandoned a chase that led too far from home (Remark 4), flying back


class TargetMode(IntEnum):
    """Fig. 4."""

    IDLE = 0
    FLEEING = 1


def mode_names() -> dict[str, list[str]]:
    """Each mode code's name, per actor, for outputs that must explain their integer codes."""
    return {
        "fleet": [m.name.lower() for m in FleetMode],
        "predator": [m.name.lower() for m in PredatorMode],
        "target": [m.name.lower() for m in TargetMode],
    }
