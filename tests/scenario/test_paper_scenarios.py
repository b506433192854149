"""The paper's scenarios (Section VII) flown by the offline simulator, asserting what the paper
claims for each figure, on the mission files users run. Each test quotes the sentence or figure
it checks; a threshold that is ours, not the paper's, says so. Where a claim fails, the test is
kept and marked xfail(strict) with the measured value, so that it turns red once the claim holds.

Two variants are built here, not in missions/ (the paper gives no positions for Figs. 14-16):
- "/paper": the laws as printed, `"profile": "paper"` (swarmd/mission/profiles.py): among them
  eq. (16)'s attractive half at full weight, G of eq. (37) inverted up to near 90 deg, no chase
  abandonment (Remark 4: "we did not consider this in our work"), 200 s.
- "attack-guarding": attack.json with its predators guarding the target's far side, 17 m from it,
  where the gathered fleet comes within their R_ps and a straight chase would cross the zone.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmd.core.modes import FleetMode, PredatorMode
from swarmd.mission import Mission, load_mission
from swarmd.mission.profiles import under_profile
from swarmd.record.trajectory import Trajectory
from swarmd.sim.runner import SimResult, simulate

pytestmark = pytest.mark.scenario

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
FORMATION = ["fig10-formation", "fig11-spread", "fig12-close", "fig13-two-clusters"]
COMPLIANCE = 0.9  # ours: the paper gives no fraction; 1 - 0.9 leaves room for transients
GUARDING = ((96.0, 86.0), (86.0, 96.0))  # attack-guarding: 17.1 m from the target (80, 80)


def paper_literal(data: dict[str, Any]) -> dict[str, Any]:
    """A mission's JSON flown with `"profile": "paper"`: the laws as printed wherever the paper
    is explicit (swarmd/mission/profiles.py), whatever the file sets for them."""
    return under_profile(data, "paper")


@cache
def flown(key: str) -> tuple[Mission, SimResult]:
    """Fly `name[/paper|/no-abandonment]`: a mission file, or the attack-guarding variant, as
    printed, without chase abandonment, or as the file says."""
    name, _, profile = key.partition("/")
    file = "attack" if name == "attack-guarding" else name
    data = load_mission(MISSIONS / f"{file}.json").model_dump(mode="json")
    if name == "attack-guarding":
        for agent, position in zip(data["predators"]["agents"], GUARDING, strict=True):
            agent["position"] = list(position)
    if profile == "paper":
        data = paper_literal(data)
    elif profile == "no-abandonment":  # Remark 4: a chase is never given up
        data["predators"]["territory"] = None
    mission = Mission.model_validate(data)
    return mission, simulate(mission)


def nearest(traj: Trajectory, stop: int | None = None) -> np.ndarray:
    """(T, N): each UAV's distance to its nearest active neighbour, per tick up to `stop`
    (brute force, independent of the core's graph); inf for an inactive UAV."""
    pos = traj.fleet_pose[:stop, :, :2]
    out = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=3)
    out[:, np.arange(pos.shape[1]), np.arange(pos.shape[1])] = np.inf
    inactive = traj.fleet_mode[:stop] == FleetMode.INACTIVE
    out[np.broadcast_to(inactive[:, None, :], out.shape)] = np.inf
    out = out.min(axis=2)
    out[inactive] = np.inf
    return out


def adjustment_time(mission: Mission, distance: float) -> float:
    """The bound on a spacing transient, derived from the mission: an ideal unicycle's half turn
    at the yaw-rate limit, `distance` at v_max, and four time constants of the tracking error
    dynamics X~' = A_c X~ (eq. 46, its slowest eigenvalue) to settle. The paper (Fig. 12): "The
    time to adjust the positions is not instantaneous, as we are dealing with nonholonomic
    systems and not points of mass"; it gives no figure (Section VIII: "there is a need to
    quantify the transient period during which distancing is not satisfied")."""
    slowest = float(np.abs(np.linalg.eigvals(np.asarray(mission.control.A_c)).real).min())
    half_turn = math.pi / math.radians(mission.fleet.yaw_rate_max_deg_s)
    return half_turn + distance / mission.fleet.v_max + 4.0 / slowest


def start_correction(mission: Mission, traj: Trajectory) -> float:
    """The farthest any UAV must move to scale its starting cluster's grid (spacing s, its
    nearest neighbour at t = 0) to the spacing r: |x - c| |r - s| / s, c its cluster's centroid."""
    pos, labels = traj.fleet_pose[0, :, :2], traj.fleet_cluster[0]
    s = nearest(traj, 1)[0]
    far = 0.0
    for c in np.unique(labels):
        mine = labels == c
        offset = np.linalg.norm(pos[mine] - pos[mine].mean(axis=0), axis=1)
        far = max(far, float((offset * abs(mission.spacing.r - s[mine]) / s[mine]).max()))
    return far


def transit_end(traj: Trajectory) -> int:
    """The first tick a UAV is PURSUING or EVADING: the end of the fleet's foraging transit."""
    busy = np.isin(traj.fleet_mode, [FleetMode.PURSUING, FleetMode.EVADING]).any(axis=1)
    return int(np.argmax(busy)) if busy.any() else len(busy)


@pytest.mark.parametrize("name", [*FORMATION, "attack"])
def test_fleet_reaches_the_target_without_collisions(name: str) -> None:
    """Contribution 3: "the strongly connected network ... moves harmoniously toward the target
    while maintaining a safe distance between agents"; Section III-C: the UAVs "keep a safe
    distance r from each other to prevent collision with their neighbors". The floor r/2 is ours
    (Section VIII lets the spacing go during transients; evading UAVs are not counted)."""
    mission, result = flown(name)
    m = result.metrics
    assert m["time_to_target_s"] is not None, "the survivors' centroid never reached the target"
    assert m["min_separation"] >= mission.spacing.r / 2


@pytest.mark.parametrize("name", [*FORMATION, "attack"])
def test_spacing_holds_while_foraging(name: str) -> None:
    """Section VIII: "The motion of the UAV fleet follows social behavior requirements during
    foraging"; Figs. 15-16 (attack): "others are back to foraging and observing social
    behavior". The requirement is eq. (15), r - eps <= |x_k - x_l| <= r + eps."""
    mission, result = flown(name)
    m = result.metrics
    assert m["spacing_compliance_foraging"] >= COMPLIANCE
    assert m["spacing_compliance"] == m["spacing_compliance_foraging"]
    assert m["foraging_uav_ticks"] > 100 * mission.fleet.count / 4


@pytest.mark.parametrize(
    "name",
    [
        *FORMATION[:3],
        FORMATION[3],  # 0.82 under the old arrival law, which squeezed the gathered fleet
    ],
)
def test_spacing_holds_in_the_gathered_fleet(name: str) -> None:
    """Fig. 10: "Several UAVs in formation" with the fleet on the target by the end of the run,
    and Theorem 2's proof: "each node will respect the distance r given in equation 16"; the
    paper excepts only "transient or evasion modes" (Section VIII). Gathered = PURSUING
    UAV-ticks, within pursuit_radius of the stationary target (swarmd.record.metrics). The
    attack is left out: most of its PURSUING ticks fall in the transient the paper excepts
    (measured 0.79 over the whole run)."""
    _, result = flown(name)
    m = result.metrics
    assert m["gathered_uav_ticks"] > 0, "the fleet never gathered on the target"
    assert m["spacing_compliance_gathered"] >= COMPLIANCE


PRINTED_ZONE_XFAIL = (
    "as printed, eq. (26) repels only inside r_ft (predators.guard 0): in attack-guarding a "
    "hunting predator reaches 11.0 m of the target (r_ft = 12 m); the default guard band of "
    "1.5 m outside r_ft is what keeps the zone (README, Readings of the paper)"
)


# Not attack.json: its predators guard (30, 36) and (36, 28), far from the target (80, 80), and
# never come within 52 m of its zone, so the claim cannot fail there. Not fig10/paper either:
# as printed, the fleet is caught before any chase has the zone in its way.
@pytest.mark.parametrize(
    "key",
    [
        "fig10-formation",
        "attack-guarding",
        "attack-guarding/no-abandonment",
        pytest.param(
            "attack-guarding/paper",
            marks=pytest.mark.xfail(strict=True, reason=PRINTED_ZONE_XFAIL),
        ),
    ],
)
def test_predators_go_around_the_target_zone(key: str) -> None:
    """Fig. 16: "The two paths of the predators are also clear and show how they avoided the
    target by going around it"; contribution 5: "the threat considers the target as an
    obstacle"; Fig. 10: "obstacle avoidance capabilities". Tested where it can fail: a hunting
    predator had its prey behind the zone (a straight chase would have crossed it) and came into
    the band where eq. (26) repels (r_ft + guard), yet stayed outside r_ft (0.5 m of slack, ours),
    counted from when it first left the zone (Fig. 10's start inside it). Assumption 1 with it:
    "A particular prey cannot be attacked by a predator j if it is already in pursuit by a
    predator i"."""
    mission, result = flown(key)
    m = result.metrics
    r_ft = mission.target.r_ft
    assert m["predator_blocked_ticks"] > 0, "the zone never stood in a chase's way"
    assert m["predator_min_target_distance"] <= r_ft + mission.predators.guard
    assert m["predator_min_target_distance"] >= r_ft - 0.5
    assert m["prey_steals"] == 0


def test_fig10_predators_leave_the_zone_they_start_in() -> None:
    """Section VII: predators at (60, 65) and (60, 55), 5 m from the target (60, 60), "The zone
    around the target that the predators have to avoid is set to a circle centered at the target
    with radius r_ft = 12": they start inside it, and eq. (26) must push them out."""
    mission, result = flown("fig10-formation")
    traj = result.trajectory
    assert traj is not None
    target = np.asarray(mission.target.position)
    start = np.linalg.norm(traj.predator_pose[0, :, :2] - target, axis=1)
    end = np.linalg.norm(traj.predator_pose[-1, :, :2] - target, axis=1)
    assert (start < mission.target.r_ft).all()
    assert (end >= mission.target.r_ft - 0.5).all()


def test_fig10_the_fleet_in_formation_reaches_the_target() -> None:
    """Fig. 10, "Several UAVs in formation and obstacle avoidance": "Figure 10 shows the fleet in
    motion toward the target" and "illustrates ... how the foraging motion toward the target is
    harmonious". Formation and obstacle avoidance are the tests above; here the fleet ends on
    the target, one network.

    What Fig. 10 does not say: its text mentions no attack, no UAV lost and none evading (those
    are Figs. 14-16's). We fly hunting predators (R_ps 15 m, v_max 2.2 m/s against the fleet's
    2.0; the paper gives neither) parked on the zone's edge where the fleet gathers: 2 UAVs are
    lost (t = 51.7 s, 60.3 s) and 6 still evade at t = 200 s. Not asserted: the paper claims
    neither losses nor their absence."""
    mission, result = flown("fig10-formation")
    traj = result.trajectory
    assert traj is not None
    active = traj.fleet_mode[-1] != FleetMode.INACTIVE
    centroid = traj.fleet_pose[-1, active, :2].mean(axis=0)
    assert np.linalg.norm(centroid - np.asarray(mission.target.position)) <= mission.spacing.r
    assert result.metrics["final_clusters"] == 1


@pytest.mark.parametrize(("name", "grows"), [("fig11-spread", True), ("fig12-close", False)])
def test_fig11_spreads_and_fig12_closes_to_the_spacing(name: str, grows: bool) -> None:
    """Fig. 11: "the group initially placed at positions less than the required minimum
    separation r = 4. The fleet starts by adjusting their distances and repositioning themselves
    as required." Fig. 12: "the separation between them is greater than what is required, r = 3,
    with eps = 0.5. The figure shows how the individual UAVs correct their positions as
    required. The time to adjust the positions is not instantaneous". Every UAV's nearest
    neighbour: outside the band at the start, inside it from a settling time on through the
    foraging transit, and at the end; the settling time bounded by `adjustment_time`."""
    mission, result = flown(name)
    traj = result.trajectory
    assert traj is not None
    r, eps = mission.spacing.r, mission.spacing.eps
    end = transit_end(traj)
    d = nearest(traj, end)
    first = d[0]
    assert (first < r - eps).all() if grows else (first > r + eps).all()

    out = ~((d >= r - eps) & (d <= r + eps)).all(axis=1)
    settled = (int(np.nonzero(out)[0].max()) + 1) * mission.dt
    bound = adjustment_time(mission, start_correction(mission, traj))
    assert settled <= bound, f"every UAV in the band only from {settled:.1f} s (bound {bound:.1f})"
    assert end * mission.dt > bound, "the transit ends before the bound: nothing would be tested"
    assert result.metrics["transient_s"] <= bound

    last = nearest(traj)[-1]
    assert ((last >= r - eps) & (last <= r + eps)).all()


def test_fig13_two_clusters_correct_their_spacing_merge_then_forage() -> None:
    """Fig. 13: "the system initially starts as two different groups. The two clusters start by
    correcting the positions of the different UAVs to satisfy the distance requirements and then
    move harmoniously in the foraging phase toward the target." Two clusters, REUNITING in the
    band, the transient bounded by `adjustment_time`, then one network foraging."""
    mission, result = flown("fig13-two-clusters")
    m = result.metrics
    traj = result.trajectory
    assert traj is not None
    clusters = traj.fleet_cluster.max(axis=1) + 1
    assert clusters[0] == 2
    assert clusters[-1] == 1
    merged = int(np.argmax(clusters == 1))
    assert (traj.fleet_mode[:merged] == FleetMode.REUNITING).all()
    assert (traj.fleet_mode[merged:] != FleetMode.REUNITING).all()
    assert m["spacing_compliance_reuniting"] >= COMPLIANCE
    bound = adjustment_time(mission, start_correction(mission, traj))
    assert m["transient_s"] <= bound
    assert merged * mission.dt > bound, "merged before the bound: the clusters were not corrected"


def test_attack_splits_the_network_mixes_modes_and_reunites() -> None:
    """Figs. 15-16: "One can see the network divided into several groups, some with only one
    UAV. The different groups are in different modes. Some UAVs have been inactivated by
    predators, some are still in evasion mode, others are back to foraging and observing social
    behavior, and one group is already in pursuit of the target". Section II: "If the evasion is
    successful, the UAV has to follow a selforganizing behavior phase to reunite with the closet
    cluster". (An earlier assert, survivors >= N / 2, is dropped: the paper claims no such
    number.)"""
    _, result = flown("attack")
    m = result.metrics
    traj = result.trajectory
    assert traj is not None
    assert m["max_clusters"] > 1
    assert m["inactivated"] >= 1
    sizes = [np.bincount(c[c >= 0]) for c in traj.fleet_cluster]
    assert any((s == 1).any() and len(s) > 1 for s in sizes), "no group of one UAV"
    modes = traj.fleet_mode

    def some(*wanted: FleetMode) -> np.ndarray:
        return np.isin(modes, wanted).any(axis=1)

    at_once = (
        some(FleetMode.INACTIVE)
        & some(FleetMode.EVADING)
        & some(FleetMode.FORAGING, FleetMode.REUNITING)
        & some(FleetMode.PURSUING)
    )
    assert at_once.any()
    # Once the predators are idle, the survivors are one network again.
    assert (traj.predator_mode[-1] == PredatorMode.IDLE).all()
    assert m["final_clusters"] == 1


def test_attack_transient_is_bounded() -> None:
    """Section VIII: "the distance requirement could not be satisfied during transient or
    evasion modes ... there is a need to quantify the transient period during which distancing
    is not satisfied". Bound: `adjustment_time` for the most isolated survivor's gap to its
    nearest survivor at the end of the last evasion, less the spacing r."""
    mission, result = flown("attack")
    m = result.metrics
    traj = result.trajectory
    assert traj is not None
    assert m["transient_s"] is not None, "the spacing never held again after the attack"
    k = round(m["last_attack_end_s"] / mission.dt)
    at_end = nearest(traj, k + 1)[k]
    gap = float(at_end[np.isfinite(at_end)].max())
    bound = adjustment_time(mission, max(gap - mission.spacing.r, 0.0))
    assert m["transient_s"] <= bound


def test_same_mission_and_seed_give_identical_runs() -> None:
    """Not a claim of the paper: the simulator's own promise (README), on which every number
    above rests."""
    mission = load_mission(MISSIONS / "attack.json")
    short = mission.model_copy(update={"duration": 60.0})
    a, b = simulate(short), simulate(short)
    assert a.trajectory is not None
    assert b.trajectory is not None
    for field in ("fleet_pose", "fleet_mode", "fleet_cluster", "predator_pose", "target_pose"):
        np.testing.assert_array_equal(getattr(a.trajectory, field), getattr(b.trajectory, field))
    drop = {"wall_time_s"}
    assert {k: v for k, v in a.metrics.items() if k not in drop} == {
        k: v for k, v in b.metrics.items() if k not in drop
    }
    c = simulate(short, seed=short.seed + 1)
    assert c.trajectory is not None
    assert not np.array_equal(a.trajectory.fleet_pose, c.trajectory.fleet_pose)
