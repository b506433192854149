"""Mission (pydantic) -> the core's plain parameter objects and initial poses, once, at the edge.

Degrees become radians, nulls take their resolved defaults, and the core never sees pydantic.
"""

from __future__ import annotations

import math

import numpy as np

from swarmd.core.geometry import FloatArray
from swarmd.core.params import (
    ControlParams,
    EstimationParams,
    FleetParams,
    PredatorParams,
    SpacingParams,
    TargetParams,
    WorldParams,
)
from swarmd.mission.layouts import cluster_poses, grid_poses, jitter, poses_from_degrees
from swarmd.mission.model import ClustersLayout, GridLayout, Mission


def spacing_params(m: Mission) -> SpacingParams:
    """Eqs. (15)-(17) and Section IV."""
    s = m.spacing
    return SpacingParams(
        r=s.r,
        eps=s.eps,
        social_range=s.resolved_social_range,
        comm_range=s.resolved_comm_range,
        min_samples=s.min_samples,
        reunion_range=s.resolved_reunion_range,
        cohesion=s.cohesion,
    )


def fleet_params(m: Mission) -> FleetParams:
    """Algorithm 1 and eqs. (8)-(10), (17)-(21); r_down comes from the predators' section."""
    g, f = m.guidance, m.fleet
    return FleetParams(
        alpha=g.alpha,
        beta=g.beta,
        gamma=g.gamma,
        lam=g.lam,
        mu=g.mu,
        v_max=f.v_max,
        speed_max=f.speed_max,
        yaw_rate_max=math.radians(f.yaw_rate_max_deg_s),
        r_p=g.r_p,
        r_down=m.predators.r_down,
        sensing_range=m.resolved_sensing_range,
        evasion_angle=math.radians(g.evasion_angle_deg),
        evasion_speed=m.resolved_evasion_speed,
        line_escape=g.evasion_planner == "line",
        pursuit_radius=m.resolved_pursuit_radius,
        arrival_radius=g.arrival_radius,
        printed_side=g.evasion_side == "printed",
        gather_area=g.gather_area,
    )


def predator_params(m: Mission) -> PredatorParams:
    """Algorithm 3, eqs. (24)-(29); r_ft comes from the target's section."""
    p = m.predators
    return PredatorParams(
        R_ps=p.R_ps,
        r_pp=p.r_pp,
        r_ft=m.target.r_ft,
        guard=p.guard,
        gamma3=p.gamma3,
        gamma4=p.gamma4,
        gamma5=p.gamma5,
        v_max=np.array([a.v_max for a in p.agents], dtype=np.float64),
        yaw_rate_max=math.radians(p.yaw_rate_max_deg_s),
        territory=p.territory if p.territory is not None else math.inf,
        prey_to_target=p.prey_choice == "closest_to_target",
    )


def target_params(m: Mission) -> TargetParams:
    """Algorithm 4, eq. (30)."""
    t = m.target
    return TargetParams(
        mobile=t.mobile,
        r_tp=t.resolved_r_tp,
        gain=t.gain,
        v_max=t.v_max,
        yaw_rate_max=math.radians(t.yaw_rate_max_deg_s),
    )


def control_params(m: Mission) -> ControlParams:
    """Theorem 1, eqs. (33)-(47)."""
    c = m.control
    return ControlParams(
        k1=c.k1,
        A_c=np.array(c.A_c, dtype=np.float64),
        eta=c.eta,
        boundary_layer=c.boundary_layer,
        cos_min=math.cos(math.radians(c.guard_deg)),
        leash=c.leash if c.leash is not None else math.inf,
    )


def world_params(m: Mission) -> WorldParams:
    """Every parameter object the core's world step needs."""
    return WorldParams(
        spacing=spacing_params(m),
        fleet=fleet_params(m),
        predators=predator_params(m),
        target=target_params(m),
        control=control_params(m),
        estimation=estimation_params(m),
    )


def estimation_params(m: Mission) -> EstimationParams:
    """Section V-B's sensors and diffusion; the bearing in radians."""
    e = m.estimation
    return EstimationParams(
        mu=e.mu,
        range_sd=e.range_sd,
        bearing_sd=math.radians(e.bearing_sd_deg),
        memory=e.memory,
    )


def fleet_poses(m: Mission) -> FloatArray:
    """(N, 3) initial [x, y, heading] of the fleet, m and radians; jitter from default_rng(seed)."""
    layout = m.fleet.layout
    if isinstance(layout, GridLayout):
        poses = grid_poses(
            m.fleet.count, layout.center, layout.spacing, math.radians(layout.heading_deg)
        )
        amount = layout.jitter
    elif isinstance(layout, ClustersLayout):
        groups = [(c.count, c.center, c.spacing) for c in layout.clusters]
        poses = cluster_poses(groups, math.radians(layout.heading_deg))
        amount = layout.jitter
    else:
        return poses_from_degrees(layout.poses)
    if amount == 0.0:
        return poses
    return jitter(poses, amount, np.random.default_rng(m.seed))


def predator_poses(m: Mission) -> FloatArray:
    """(P, 3) initial [x, y, heading] of the predators, m and radians; (0, 3) if there are none."""
    rows = [(*a.position, a.heading_deg) for a in m.predators.agents]
    return poses_from_degrees(rows)


def target_pose(m: Mission) -> FloatArray:
    """(3,) initial [x, y, heading] of the target, m and radians."""
    t = m.target
    return np.array([*t.position, math.radians(t.heading_deg)], dtype=np.float64)
