"""Target behaviour, Algorithm 4, eq. (30): idle until a UAV comes within r_tp, then flee.

Algorithm 4 writes r_ft for the trigger while Section II names r_tp the target's sensing range;
the trigger here is r_tp, which missions default to r_ft so both readings agree by default.
`p` is the target's record (swarmd.core.params.TargetParams).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmd.core.geometry import FloatArray, saturate2, unit2
from swarmd.core.jit import njit
from swarmd.core.modes import TargetMode

IDLE, FLEEING = int(TargetMode.IDLE), int(TargetMode.FLEEING)


@njit
def target_velocity(target: FloatArray, uav_pos: FloatArray, p: Any) -> tuple[FloatArray, int]:
    """(v^f, mode): v^f = gain u(w^f - x_j)(r_tp - ||w^f - x_j||) for the nearest UAV j."""
    v = np.zeros(2)
    if not p.mobile or uav_pos.shape[0] == 0:
        return v, IDLE
    best, bd = 0, np.inf
    for q in range(uav_pos.shape[0]):
        ox, oy = target[0] - uav_pos[q, 0], target[1] - uav_pos[q, 1]
        d = np.sqrt(ox * ox + oy * oy)
        if d < bd:
            best, bd = q, d
    if bd >= p.r_tp:
        return v, IDLE
    ux, uy = unit2(target[0] - uav_pos[best, 0], target[1] - uav_pos[best, 1])
    v[0], v[1] = saturate2(p.gain * (p.r_tp - bd) * ux, p.gain * (p.r_tp - bd) * uy, p.v_max)
    return v, FLEEING
