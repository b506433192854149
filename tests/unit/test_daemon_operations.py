"""The operations state machine alone: uploads and commands in, actions out, for each phase of
the mission flying; and the pure tick on a snapshot."""

from __future__ import annotations

import numpy as np
import pytest

from swarmd.daemon.contacts import Picture
from swarmd.daemon.operations import (
    End,
    Note,
    Operations,
    Pause,
    Release,
    Resume,
    Take,
    Vehicle,
    View,
    Wake,
)
from swarmd.daemon.sortie import Sortie
from swarmd.daemon.takeover import HELD_AWAY, HELD_COMMANDED, HELD_PINNED
from swarmd.daemon.tick import Carry, Snapshot
from swarmd.errors import CommandError, MissionError
from swarmd.mission import fleet_poses
from swarmd.mqtt.payloads import CommandName
from tests.integration.small import small_mission

FLYING = View("first", "flying", False)
HELD = View("first", "held", True)
IDLE = View("first", "idle", False)
MISSION = small_mission("next", 3.0)


def ops(serve: bool = True) -> Operations:
    return Operations(serve, networks=1, ids_per_network=254)


def test_hold_pauses_in_the_air_and_waits_for_bring_up_before() -> None:
    assert ops().command("hold", FLYING) == [Note("MQTT command: hold"), Pause(in_air=True)]
    starting = ops().command("hold", View("first", "starting", False))
    assert starting[1] == Pause(in_air=False)
    for view, now in ((HELD, "held"), (IDLE, "idle"), (View("first", "landing", False), "landing")):
        # A command that can do nothing is refused, saying why (it was "accepted" and only
        # logged a warning, so the operator was told it worked).
        with pytest.raises(CommandError, match=rf"^hold: no mission flying \({now}\)$"):
            ops().command("hold", view)


def test_resume_flies_on_only_what_was_held() -> None:
    assert ops().command("resume", HELD)[1:] == [Resume(in_air=True)]
    assert ops().command("resume", View("first", "starting", True))[1:] == [Resume(False)]
    with pytest.raises(CommandError, match=r"^resume: nothing held \(flying\)$"):
        ops().command("resume", FLYING)


def test_abort_returns_home_and_leaves_the_queue_waiting_until_start() -> None:
    o = ops()
    o.upload("next-1", MISSION, FLYING)
    assert o.command("abort", FLYING)[1:] == [End("command abort", home=True)]
    assert o.next() is None  # the queue waits
    assert o.command("start", IDLE)[1:] == [Wake()]
    nxt = o.next()
    assert nxt is not None
    assert nxt.id == "next-1"


def test_start_supersedes_the_mission_flying_holding_it_in_the_air() -> None:
    o = ops()
    o.upload("next-1", MISSION, FLYING)
    assert o.command("start", FLYING)[1:] == [End("superseded by start", land=False), Wake()]
    with pytest.raises(CommandError, match=r"^start: no mission queued$"):
        ops().command("start", FLYING)
    with pytest.raises(CommandError, match=r"^start: this swarmd flies one mission"):
        ops(serve=False).command("start", FLYING)


def test_an_upload_is_queued_or_flown_now_and_refused_without_serve() -> None:
    o = ops()
    assert o.upload("a", MISSION, IDLE)[0] == "flying"
    assert o.upload("b", MISSION, IDLE)[0] == "queued"  # number 2 in line
    assert ops().upload("c", MISSION, FLYING)[0] == "queued"
    with pytest.raises(MissionError, match="run it with --serve"):
        ops(serve=False).upload("d", MISSION, FLYING)
    big = small_mission("big", 3.0, count=300)
    with pytest.raises(MissionError, match=r"fleet.count: must be <= 254, got 300"):
        ops().upload("e", big, FLYING)


def test_a_vehicle_is_taken_over_and_released_by_system_id() -> None:
    free = Vehicle(2)
    assert ops().vehicle("takeover", 0, 3, FLYING, free) == [
        Note("MQTT command: takeover sysid 3 (network 0)"),
        Take(2),
    ]
    assert ops().vehicle("takeover", 0, 3, HELD, free)[1:] == [Take(2)]
    for held in (HELD_PINNED, HELD_COMMANDED, HELD_AWAY):  # an MQTT release frees any hold
        assert ops().vehicle("release", 0, 3, FLYING, Vehicle(2, held))[1:] == [Release(2)]


@pytest.mark.parametrize(
    ("name", "network", "view", "found", "why"),
    [
        ("takeover", 1, FLYING, Vehicle(2), "this swarmd hears networks 0..0"),
        ("takeover", 0, IDLE, Vehicle(2), "no mission in the air (idle)"),
        ("release", 0, View("first", "starting", False), Vehicle(2), "no mission in the air"),
        ("takeover", 0, FLYING, None, "no such vehicle heard"),
        ("takeover", 0, FLYING, Vehicle(None), "not in the fleet flown (first)"),
        ("takeover", 0, FLYING, Vehicle(2, terminated=True), "its flight is terminated"),
        ("takeover", 0, FLYING, Vehicle(2, flying=False), "not flying (never brought up)"),
        ("takeover", 0, FLYING, Vehicle(2, HELD_PINNED), "already held over MQTT"),
        ("takeover", 0, FLYING, Vehicle(2, HELD_AWAY), "already held by an operator at a"),
        ("release", 0, FLYING, Vehicle(2), "not held (the swarm flies it)"),
        ("release", 0, FLYING, Vehicle(2, HELD_AWAY, streamed=True), "a ground station still"),
    ],
)
def test_a_vehicle_command_that_cannot_be_is_refused_saying_why(
    name: CommandName, network: int, view: View, found: Vehicle | None, why: str
) -> None:
    with pytest.raises(CommandError) as info:
        ops().vehicle(name, network, 3, view, found)
    assert str(info.value).startswith(f"{name} sysid 3 (network {network}): {why}")


def test_a_tick_flies_the_network_and_leaves_out_a_vehicle_out_of_offboard() -> None:
    sortie = Sortie.of(small_mission("tick", 10.0), "tick")
    pose = fleet_poses(sortie.mission)
    n = pose.shape[0]
    yes = np.ones(n, dtype=bool)
    offboard = yes.copy()
    offboard[2] = False
    picture = Picture(np.zeros((0, 2)), np.zeros(0, dtype=bool), np.zeros(0),
                      np.array([200.0, 200.0]), False, np.zeros((n, 1, 2)),
                      np.zeros((n, 1), dtype=bool))  # fmt: skip
    still = (np.zeros((n, 2)), np.zeros(n))  # velocity, pose age: fresh, at rest
    snap = Snapshot(0.0, 0.1, pose, np.full(n, 3.0), yes, yes, ~yes, yes, yes, picture, *still)
    out, carry = sortie.tick(snap, Carry.initial(pose, 0, np.array([200.0, 200.0])))
    assert out.active.tolist() == [True, True, True, True]
    assert out.end is None
    assert out.changes == ()
    snap2 = Snapshot(
        0.1, 0.1, pose, np.full(n, 3.0), yes, offboard, ~yes, yes, yes, picture, *still
    )
    out2, _ = sortie.tick(snap2, carry)
    assert out2.active.tolist() == [True, True, False, True]
    assert out2.setpoints.forward[2] == 0.0
    assert out2.setpoints.turn_cw[2] == 0.0
    assert out2.setpoints.forward[out2.active].any()
    ((change),) = out2.changes
    assert (change.index, change.kind) == (2, "left_network")
    last = Snapshot(9.9, 0.1, pose, np.full(n, 3.0), yes, yes, ~yes, yes, yes, picture, *still)
    assert sortie.tick(last, carry)[0].end == "duration"
