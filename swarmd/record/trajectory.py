"""A run's trajectory: the state at each tick and the modes decided there, the same record for
the offline simulator and the live daemon."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmd.core.geometry import BoolArray, FloatArray, IntArray
from swarmd.core.modes import FleetMode

UNKNOWN_MODE = -1  # a mode not observed: live, the predators' and the target's (not on MAVLink)


@dataclass(frozen=True, slots=True, eq=False)
class Trajectory:
    """Per tick k (time t_k = k dt): the state at t_k and the modes decided at t_k."""

    t: FloatArray  # (T,)
    fleet_pose: FloatArray  # (T, N, 3)
    fleet_mode: IntArray  # (T, N)
    fleet_cluster: IntArray  # (T, N), -1 for inactive
    predator_pose: FloatArray  # (T, P, 3)
    predator_mode: IntArray  # (T, P)
    target_pose: FloatArray  # (T, 3)
    target_mode: IntArray  # (T,)
    # (T, 2) per tick: the largest error of a predator estimate the laws act on (NaN when no
    # UAV holds one) and of a target estimate (swarmd.record.estimation); None if not recorded.
    estimation_error: FloatArray | None = None
    # (T, N) per tick: the UAV is terminated (caught). Live, a UAV is INACTIVE whenever it is
    # out of the network (not yet flying, link or OFFBOARD lost) and this tells which are gone
    # for good; None offline, where INACTIVE means inactivated.
    fleet_terminated: BoolArray | None = None

    def terminated(self) -> BoolArray:
        """(T, N): inactivated for good, as recorded, else INACTIVE (the model's meaning)."""
        if self.fleet_terminated is not None:
            return self.fleet_terminated
        down: BoolArray = self.fleet_mode == FleetMode.INACTIVE
        return down


class Recorder:
    """Preallocated trajectory arrays, filled tick by tick."""

    def __init__(self, n_steps: int, n: int, n_pred: int) -> None:
        self.t = np.zeros(n_steps)
        self.fleet_pose = np.zeros((n_steps, n, 3))
        self.fleet_mode = np.zeros((n_steps, n), dtype=np.int64)
        self.fleet_cluster = np.zeros((n_steps, n), dtype=np.int64)
        self.predator_pose = np.zeros((n_steps, n_pred, 3))
        self.predator_mode = np.zeros((n_steps, n_pred), dtype=np.int64)
        self.target_pose = np.zeros((n_steps, 3))
        self.target_mode = np.zeros(n_steps, dtype=np.int64)

    def put(
        self,
        k: int,
        t: float,
        poses: tuple[FloatArray, FloatArray, FloatArray],
        mode: IntArray,
        cluster: IntArray,
        pred_mode: IntArray,
        target_mode: int,
    ) -> None:
        """Tick k: the (fleet, predator, target) poses it started from, the modes decided."""
        self.t[k] = t
        self.fleet_pose[k], self.predator_pose[k], self.target_pose[k] = poses
        self.fleet_mode[k] = mode
        self.fleet_cluster[k] = cluster
        self.predator_mode[k] = pred_mode
        self.target_mode[k] = target_mode

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays in Trajectory's order, to be filled in place."""
        return (
            self.t, self.fleet_pose, self.fleet_mode, self.fleet_cluster, self.predator_pose,
            self.predator_mode, self.target_pose, self.target_mode,
        )  # fmt: skip

    def done(self, estimation_error: FloatArray | None = None) -> Trajectory:
        """The trajectory, with the estimation errors per tick if given."""
        t, fleet_pose, mode, cluster, pred_pose, pred_mode, target, target_mode = self.arrays()
        return Trajectory(
            t, fleet_pose, mode, cluster, pred_pose, pred_mode, target, target_mode,
            estimation_error,
        )  # fmt: skip
