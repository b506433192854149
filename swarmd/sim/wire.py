"""The offline run through the wire: the model flown with what MAVLink keeps of the world
between the vehicles and swarmd, so that it is a lockstep live flight (sim-autopilot and swarmd
run --lockstep) tick for tick, and shows what the wire alone does to a result.

- The fleet's poses and its measurements of the contacts, as swarmd reads them: positions
  through WGS-84 and integers of 1e-7 degree (GLOBAL_POSITION_INT, ADSB_VEHICLE: 1.1 cm north
  and 0.75 cm east at the missions' origin), headings through a float32 NED yaw (ATTITUDE);
  written and read back with swarmd.geodesy, as the vehicles write them and swarmd reads them.
- The commands as the vehicles fly them: float32 (SET_POSITION_TARGET_LOCAL_NED's forward speed
  and yaw rate), then held to the vehicle's limits, MPC_XY_VEL_MAX and MC_YAWRATE_MAX. The
  latter is in degrees a second, so the limit flown is the mission's yaw_rate_max_deg_s read
  back in radians, which may differ from the model's in the last bit: a saturated turn is
  float32's rounding of it, held to that.
- The fleet's memory starts from the poses read (swarmd starts it from its roster's).

What a real-time flight adds besides (reports late, bunched or lost, the altitude, the
bring-up) is not modelled: lockstep takes it away, and this is the lockstep flight's run. The
sensors' noise (the mission's estimation.range_sd and bearing_sd_deg) is the model's and is
flown: the simulated vehicles report contacts exactly, so a noisy mission's run through the wire
is not its live flight."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarmd.core.fleet import FleetMemory, FleetObservation
from swarmd.core.geometry import FloatArray
from swarmd.core.world import World
from swarmd.geodesy import Geodesy, from_e7, heading_of_yaw, to_e7, yaw_of
from swarmd.mission import Mission, world_params


@dataclass(frozen=True)
class Wire:
    """MAVLink between the model's world and its guidance (a swarmd.core.world.Link)."""

    geodesy: Geodesy
    speed_max: float  # m/s, MPC_XY_VEL_MAX
    yaw_rate_max: float  # rad/s, MC_YAWRATE_MAX read back

    @staticmethod
    def of(mission: Mission) -> Wire:
        fleet = world_params(mission).fleet
        yaw_rate = math.radians(math.degrees(fleet.yaw_rate_max))  # the parameter's degrees
        return Wire(Geodesy.of(mission), fleet.speed_max, yaw_rate)

    def positions(self, xy: FloatArray) -> FloatArray:
        """(n, 2) world points as swarmd reads them from a vehicle's report of them."""
        lat, lon = self.geodesy.geodetic(xy[:, 0], xy[:, 1])
        lat_read = np.array([from_e7(to_e7(float(v))) for v in lat])
        lon_read = np.array([from_e7(to_e7(float(v))) for v in lon])
        return self.geodesy.world(lat_read, lon_read)

    def poses(self, pose: FloatArray) -> FloatArray:
        """(n, 3) poses as swarmd reads them: the position, and the heading of the yaw."""
        out = np.empty_like(pose)
        out[:, :2] = self.positions(pose[:, :2])
        yaw = np.array([float(np.float32(yaw_of(float(h)))) for h in pose[:, 2]])
        out[:, 2] = heading_of_yaw(yaw)
        return out

    def seen(self, obs: FleetObservation) -> FleetObservation:
        """The fleet's poses and the measurements taken, as the vehicles report them."""
        meas = obs.meas_pos.copy()
        if obs.meas_seen.any():
            meas[obs.meas_seen] = self.positions(obs.meas_pos[obs.meas_seen])
        return obs._replace(pose=self.poses(obs.pose), meas_pos=meas)

    def flown(self, u1: FloatArray, u2: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(u1, u2) as the vehicles fly them. MAVLink's yaw rate is -u2; float32's rounding is
        symmetric, so the vehicle turns at float32 u2."""
        forward = np.asarray(u1, dtype=np.float32).astype(np.float64)
        turn = np.asarray(u2, dtype=np.float32).astype(np.float64)
        return (
            np.clip(forward, -self.speed_max, self.speed_max),
            np.clip(turn, -self.yaw_rate_max, self.yaw_rate_max),
        )

    def start(self, world: World) -> World:
        """The world with the fleet's memory started from its poses as read."""
        adv = world.adversaries
        memory = FleetMemory.initial(
            self.poses(world.fleet_pose), adv.pred_pose.shape[0], adv.target_pose[:2]
        )
        return world._replace(fleet_memory=memory)
