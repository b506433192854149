"""Which side of the escape line survives better: Table 2 reconstructed ('away') or the case
Section V-A prints ('printed'), flown over many random attacks.

Each draw takes the attack and fig10 missions and moves every predator to a random point of a
disc around its start (radius RADIUS m) with a random heading, and a random disturbance seed;
the draws come from numpy default_rng(--seed). Every draw is flown twice, once per reading
(guidance.evasion_side), everything else equal, with the tuned defaults and with the escape
flown at the 1 m/s of eq. (19) as printed. (Under the whole paper profile nearly every UAV is
caught on either side, see benchmarks/reproduce.py, so it cannot tell the readings apart.) The
table:
survivors mean and min, catches (UAVs inactivated, summed over the draws), the draws in which
the reading lost fewer UAVs than the other one, and time to target (mean over the draws that
reached it, and how many did).

Result (`nice .venv/bin/python benchmarks/evasion_side.py`, 40 draws, seed 2026):

    # escape side, 40 draws per mission, draw seed 2026
    variant mission          reading  surv.mean   min  catches  wins   to target s (reached)
    ----------------------------------------------------------------------------------------
    tuned   attack           away        24.25    22       30    40     179.1 (39/40)
    tuned   attack           printed     17.45    11      302     0     148.9 (28/40)
    1 m/s   attack           away         5.22     0      791    32     121.1 (37/40)
    1 m/s   attack           printed      1.45     0      942     3     155.8 (20/40)
    tuned   fig10-formation  away        23.02    21       79    39      80.7 (38/40)
    tuned   fig10-formation  printed     18.65    14      254     0      83.5 (38/40)
    1 m/s   fig10-formation  away        16.00     1      360    40      87.9 (38/40)
    1 m/s   fig10-formation  printed      8.32     0      667     0      88.7 (38/40)
    wins: draws in which the reading lost fewer UAVs than the other reading

The reconstruction ('away', the default) survives better in every case: with the tuned defaults
24.25 against 17.45 UAVs of 25 on the attack (min 22 against 11, 30 catches against 302 over
the 40 draws, fewer losses in 40 of 40 draws) and 23.02 against 18.65 on fig10 (fewer losses in
39 of 40, equal in one); at 1 m/s it keeps about twice as many. Turning across the predator's
course, as the printed case does for most approaches, puts the UAV in the predator's path.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import statistics
from pathlib import Path
from typing import Any

import numpy as np

from swarmd.mission import mission_from_data
from swarmd.sim.runner import simulate

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
BASES = ("attack", "fig10-formation")
READINGS = ("away", "printed")
VARIANTS: dict[str, dict[str, Any]] = {
    "tuned": {},
    "1 m/s": {"evasion_speed": 1.0},  # eq. (19): lambda(n) = n dt
}
"""Guidance fields set on top of the mission file, by name."""
RADIUS = 10.0  # m: predators start anywhere within this of their place in the mission file


def draw(base: dict[str, Any], rng: np.random.Generator) -> dict[str, Any]:
    """The mission with each predator moved within RADIUS of its start, a random heading, and a
    random disturbance seed."""
    data = copy.deepcopy(base)
    data["seed"] = int(rng.integers(0, 2**31))
    for agent in data["predators"]["agents"]:
        bearing = rng.uniform(0.0, 2.0 * math.pi)
        dist = RADIUS * math.sqrt(rng.uniform())
        x, y = agent["position"]
        agent["position"] = [x + dist * math.cos(bearing), y + dist * math.sin(bearing)]
        agent["heading_deg"] = float(rng.uniform(-180.0, 180.0))
    return data


def fly(data: dict[str, Any], variant: str, reading: str) -> dict[str, Any]:
    """The metrics of one run of `data` in `variant` with the escape side `reading`."""
    flown = copy.deepcopy(data)
    flown.setdefault("guidance", {}).update(VARIANTS[variant], evasion_side=reading)
    return simulate(mission_from_data(flown), record=False).metrics


def row(runs: list[dict[str, Any]], wins: int) -> str:
    survivors = [r["survivors"] for r in runs]
    times = [r["time_to_target_s"] for r in runs if r["time_to_target_s"] is not None]
    reached = f"{statistics.mean(times):7.1f} ({len(times)}/{len(runs)})" if times else "      -"
    catches = sum(r["inactivated"] for r in runs)
    mean = statistics.mean(survivors)
    return f"{mean:8.2f} {min(survivors):5d} {catches:8d} {wins:5d}   {reached}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=40, help="random attacks per mission")
    parser.add_argument("--seed", type=int, default=2026, help="seed of the draws")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"# escape side, {args.draws} draws per mission, draw seed {args.seed}")
    head = f"{'variant':7} {'mission':16} {'reading':8} {'surv.mean':>8} {'min':>5} {'catches':>8}"
    print(f"{head} {'wins':>5}   {'to target s (reached)'}")
    print("-" * (len(head) + 30))
    for name in BASES:
        with (MISSIONS / f"{name}.json").open() as fh:
            base = json.load(fh)
        draws = [draw(base, rng) for _ in range(args.draws)]
        for variant in VARIANTS:
            runs = {r: [fly(d, variant, r) for d in draws] for r in READINGS}
            lost = {r: np.array([m["inactivated"] for m in runs[r]]) for r in READINGS}
            for r in READINGS:
                other = lost[READINGS[1 - READINGS.index(r)]]
                wins = int(np.sum(lost[r] < other))
                print(f"{variant:7} {name:16} {r:8} {row(runs[r], wins)}")
    print("wins: draws in which the reading lost fewer UAVs than the other reading")


if __name__ == "__main__":
    main()
