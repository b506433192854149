"""Lockstep (`--lockstep`, with `swarmd run --lockstep`): the world steps only when the
controller's setpoints for the step have come, like PX4's lockstep SITL, so that a live run is
as fast as the machine allows and the same every time.

The protocol, all in standard MAVLink:
- Time is the world's: one physics step per mission dt (swarmd.clock.StepClock), and every
  vehicle's time_boot_ms is world time (all boot at 0). swarmd's clock is the newest world time
  its vehicles report (swarmd.clock.WorldClock).
- A vehicle is *locked* when it is armed, not terminated, its link up, and it had a setpoint
  at the last step: it is in a controller's stream (swarmd streams before OFFBOARD, as PX4
  wants, and while the mission flies). The world at time t steps on once
  every locked vehicle has heard a setpoint at t, or after WAIT wall seconds (counted: a
  controller gone quiet must not freeze the world, and its vehicles then fail safe as PX4's
  do). With no vehicle locked (arming, taking off, landing) it steps at the wall clock's pace
  (--time-scale).
- swarmd ticks once every vehicle in its stream has reported the step (GLOBAL_POSITION_INT and
  ATTITUDE stamped t), so each tick reads the world at one instant.
- The world's mission clock (predators, target, disturbance, faults) starts with the step that
  flies swarmd's first mission tick: swarmd's HEARTBEAT turns MAV_STATE_ACTIVE with that tick,
  sent before its setpoints. Until then the world is held and draws nothing, so that however
  long the bring-up took, mission time 0 is the offline simulator's tick 0. Every vehicle's
  streams (its heartbeat too) and the threat reports start again with it.
- The fleet over several processes (--processes, --world-serve / --world; the world link is
  sim_autopilot.worldlink) keeps all this: the world's REQUEST for step k goes to every link
  process, each answers it (COMMANDS) only once its own locked vehicles have their setpoints
  (its own Gate and counted WAIT), so the world steps once every vehicle of every process is
  ready; a link process's StepClock follows the world's ticks, so its vehicles stamp the
  world's time; with none of its vehicles locked it pauses (--time-scale) before it answers,
  as one process pauses before such a step; COMMANDS say whether swarmd's ACTIVE heartbeat
  reached one of its vehicles (the mission then starts on the same step as in one process);
  RESULT's mission time tells it the step the mission started on, and its vehicles' streams
  start again with it.

The same every run: besides the above, each vehicle's ATTITUDE goes after the step's threat
reports (so a tick that has every position and attitude of a step has what was sensed at it),
a position on the wire does not depend on the altitude (frames.geodetic, swarmd.geodesy), and
swarmd's ages count whole milliseconds (swarmd.clock.whole_ms). The bring-up still varies
(swarmd's commands land on whatever step they land on), but moves nothing the mission reads.
tests/integration/test_lockstep_flight.py flies the attack mission twice, bit for bit, and
twice more over two processes (--processes 2), bit for bit the same as in one.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from typing import Protocol

from sim_autopilot.state import VehicleState
from swarmd import mavlink as mav
from swarmd.clock import SAME_INSTANT, settle

WAIT = 1.0  # wall seconds the world waits for a locked vehicle's setpoint

ONBOARD_CONTROLLER = mav.const("MAV_TYPE_ONBOARD_CONTROLLER")
ACTIVE = mav.const("MAV_STATE_ACTIVE")


def last_setpoint(state: VehicleState) -> float:
    return state.setpoint_times[-1] if state.setpoint_times else -1e300


def locked(state: VehicleState, now: float, dt: float) -> bool:
    """Whether the world at `now` waits for this vehicle's setpoint: armed, not terminated,
    and in a stream (a setpoint at the last step), in OFFBOARD or on its way there."""
    if not state.armed or state.terminated is not None:
        return False
    return last_setpoint(state) >= now - dt - SAME_INSTANT


def ready(state: VehicleState, now: float) -> bool:
    """Whether this vehicle has heard a setpoint at `now`."""
    return last_setpoint(state) >= now - SAME_INSTANT


def controller_active(msg: mav.Message) -> bool:
    """A HEARTBEAT of an onboard controller (swarmd) that says its mission flies."""
    return (
        msg.get_type() == "HEARTBEAT"
        and mav.integer(msg, "type") == ONBOARD_CONTROLLER
        and mav.integer(msg, "system_status") == ACTIVE
    )


class Vehicle(Protocol):
    @property
    def state(self) -> VehicleState: ...


class Gate:
    """Where the fleet host's lockstep loop waits for setpoints: `heard()` from the receive
    path, `wait(vehicles, links_up, now, dt)` before each step."""

    def __init__(self, wait: float = WAIT) -> None:
        self.timeout = wait
        self.timeouts = 0  # steps taken without every locked vehicle's setpoint
        self.locked_steps = 0  # steps some vehicle was locked for
        self.waited = 0.0  # wall seconds spent waiting, in all
        self._heard = asyncio.Event()

    def heard(self) -> None:
        self._heard.set()

    async def wait(
        self, vehicles: Sequence[Vehicle], links_up: Sequence[bool], now: float, dt: float
    ) -> bool:
        """Until every locked vehicle is ready at `now`, or `timeout`; whether any was
        locked (False: nobody to wait for, the caller paces the step itself)."""
        pending = [
            i for i, (v, up) in enumerate(zip(vehicles, links_up, strict=True))
            if up and locked(v.state, now, dt)
        ]  # fmt: skip
        if not pending:
            return False
        self.locked_steps += 1
        start = time.monotonic()

        def done() -> bool:
            pending[:] = [i for i in pending if not ready(vehicles[i].state, now)]
            return not pending

        if not await settle(self._heard, done, self.timeout):
            self.timeouts += 1
        self.waited += time.monotonic() - start
        return True
