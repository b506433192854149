"""Target behaviour, Algorithm 4, eq. (30): idle until a UAV comes within r_tp, then flee.

Algorithm 4 writes r_ft for the trigger while Section II names r_tp the target's sensing range;
the trigger here is r_tp, which missions default to r_ft so both readings agree by default.
"""

from __future__ import annotations

import numpy as np

from swarmd.core.modes import TargetMode
from swarmd.core.params import TargetParams
from tests.oracle.geometry import FloatArray, norm, saturate, unit


def target_velocity(
    target: FloatArray, uav_pos: FloatArray, p: TargetParams
) -> tuple[FloatArray, int]:
    """(v^f, mode): v^f = gain u(w^f - x_j)(r_tp - ||w^f - x_j||) for the nearest UAV j."""
    if not p.mobile or uav_pos.shape[0] == 0:
        return np.zeros(2), int(TargetMode.IDLE)
    off = target[None, :] - uav_pos
    d = norm(off)
    j = int(np.argmin(d))
    if d[j] >= p.r_tp:
        return np.zeros(2), int(TargetMode.IDLE)
    v = p.gain * (p.r_tp - d[j]) * unit(off[j : j + 1])
    return saturate(v, p.v_max)[0], int(TargetMode.FLEEING)
