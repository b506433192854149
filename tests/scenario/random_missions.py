"""Random missions for the property-style scenario tests: drawn by a seeded generator, valid by
construction, each one a mission file a new user could have written.

Fleet size 4-225 (log-uniform, so small fleets are not crowded out), r = 3 or 4 m, a grid or a
jittered grid, start spacing 0.7 r to 1.3 r, the target at any bearing and any distance from 10
m to 150 m beyond the fleet's edge, stationary or fleeing, 0-4 predators placed about the route.
The duration gives the fleet time to reach the target at half its speed and then gather.

Where the draw is narrowed, and why:
- jitter at most 8% of the start spacing per coordinate, so that no two UAVs start closer than
  about 0.54 r (a start under r/2 breaks the separation claim before any law has acted);
- a start spacing beyond r + eps (the default social range of eq. 16) has no neighbour for the
  springs to close on, so such a mission widens social_range to reach it, as fig12-close does
  (4.0 m for its 3.8 m start), staying under r sqrt 2 so the diagonals stay out;
- the fleet starts facing the target within 90 degrees, as in Figs. 10-13: a compressed grid
  that must turn about first crosses paths while its unicycles turn (seven of 300 missions
  came to 0.6-1.98 m < r/2 within 2 s of the start, every one facing 145-180 degrees away);
  "the time to adjust the positions is not instantaneous, as we are dealing with nonholonomic
  systems and not points of mass" (Section VII);
- a start beyond r + eps draws no predators: after an attack has shuffled the fleet, springs
  that reach 1.3 r pull the reformed packing below r - eps (PURSUING compliance 0.41-0.89 in
  eight such missions); the paper's one start farther apart than r, Fig. 12, has none;
- predators never abandon a chase (the paper; missions/attack.json's Remark 4 territory made
  the claims fail more often, not less: predators that return home meet the fleet again).
"""

from __future__ import annotations

import math

import numpy as np

from swarmd.mission import Mission, mission_from_data

SPEED = 2.0  # the fleet's v_max (the mission default)


def draw(seed: int, predators: int | None = None) -> Mission:
    """The random mission of `seed` (with `predators` predators instead of 0-4 if given)."""
    rng = np.random.default_rng(seed)
    n = round(math.exp(rng.uniform(math.log(4), math.log(225))))
    r = float(rng.choice([3.0, 4.0]))
    spacing = r * rng.uniform(0.7, 1.3)
    jitter = 0.0 if rng.random() < 0.5 else 0.08 * spacing * rng.random()
    facing = rng.uniform(-90.0, 90.0)  # the start heading, off the target's bearing
    half = spacing * math.ceil(math.sqrt(n)) / math.sqrt(2)  # the grid's half diagonal
    bearing = rng.uniform(-math.pi, math.pi)
    distance = half + rng.uniform(10.0, 150.0)
    target = [distance * math.cos(bearing), distance * math.sin(bearing)]
    mobile = bool(rng.random() < 0.4)
    drawn = int(rng.integers(0, 5))
    if spacing > r + 0.5:  # a wide social range and an attack do not mix (see the docstring)
        drawn = 0
    agents = []
    for _ in range(drawn if predators is None else predators):
        along = rng.uniform(0.3, 0.8) * distance  # somewhere about the route
        side = rng.uniform(-30.0, 30.0)
        x = along * math.cos(bearing) - side * math.sin(bearing)
        y = along * math.sin(bearing) + side * math.cos(bearing)
        agents.append({"position": [x, y], "heading_deg": float(rng.uniform(-180, 180))})
    gather = r * math.sqrt(n / math.pi)
    duration = round(2.0 * (distance + gather) / SPEED + 60.0 + 20.0 * len(agents), 1)
    return mission_from_data(
        {
            "name": f"random-{seed}",
            "description": f"Random mission {seed} of tests/scenario/random_missions.py.",
            "seed": seed,
            "duration": duration,
            "fleet": {
                "count": n,
                "layout": {
                    "kind": "grid",
                    "center": [0.0, 0.0],
                    "spacing": spacing,
                    "heading_deg": math.degrees(bearing) + facing,
                    "jitter": jitter,
                },
            },
            "spacing": {"r": r, "eps": 0.5, "social_range": max(r + 0.5, 1.05 * spacing)},
            "target": {"position": target, "mobile": mobile, "r_ft": 12.0},
            "predators": {"agents": agents},
        }
    )
