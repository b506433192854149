"""Section V-B measured: how well each UAV's own estimate of the predators and the target
(adapt-then-combine diffusion, eqs. 2-5) knows them, and what sensor noise costs the mission.

For each noise level (range and bearing standard deviations) and LMS step mu, the attack and
fig10 missions are flown with --seeds disturbance and noise seeds (0, 1, ...). The table gives
the estimation error over every estimate the laws acted on (each seed's p50 and p95, averaged
weighted by its samples; the largest max), the time from a predator's first sighting until the
clusters that see it agree within r/2 (largest of the draws), and what the fleet did
(survivors, mean; time to target, mean over the draws that reached it, and how many did).
Beside each row, "1 sensor" is the 95 % radius of one measurement at the edge of sensing,
2.45 hypot(range_sd, R bearing_sd): the error a UAV would have with no diffusion.

Result (`nice .venv/bin/python benchmarks/estimation.py`, 4 seeds):

    mission            rng   brg   mu    p50    p95    max 1 sensor  agree  un  surv.   to target s
    attack             0.0   0.0  1.0   0.00   0.00   0.00    0.00    0.3   0  22.75    204.5 (4/4)
    attack             0.5   2.0  1.0   0.29   0.80   2.28    1.65    0.3   0  23.25    237.3 (4/4)
    attack             0.5   2.0  0.3   0.50   0.70   1.42    1.65    0.3   0  22.75    159.2 (2/4)
    attack             2.0   5.0  1.0   0.99   2.87   8.18    5.63    2.6   0  23.50    200.8 (3/4)
    attack             2.0   5.0  0.3   0.61   1.33   4.97    5.63    0.4   0  23.00    256.9 (4/4)
    fig10-formation    0.0   0.0  1.0   0.00   0.00   0.00    0.00    0.4   0  23.25     70.5 (4/4)
    fig10-formation    0.5   2.0  1.0   0.28   0.75   2.32    1.65    0.5   0  23.50     69.9 (4/4)
    fig10-formation    0.5   2.0  0.3   0.13   0.53   1.30    1.65    0.3   0  23.50     72.3 (4/4)
    fig10-formation    2.0   5.0  1.0   1.00   2.79   8.34    5.63    3.1   0  22.25     77.6 (4/4)
    fig10-formation    2.0   5.0  0.3   0.39   1.01   5.09    5.63    0.6   0  23.50     74.2 (4/4)

Exact sensors give exact estimates (the scenarios fly as with perfect knowledge). With noise,
the combine step halves one sensor's p95 (0.75-0.80 m against 1.65 m; 2.79-2.87 against 5.63),
and a smaller LMS step mu = 0.3 halves it again at the larger noise, at the price of lag on a
moving predator (p50 0.50 against 0.29 m on the attack at the smaller noise). The fleet agrees
on a predator within 0.3-0.6 s of its first sighting except at the larger noise with mu = 1
(2.6-3.1 s). Noise costs the attack time to the target and its spread over seeds (205 s
exact; 159-257 s noisy, 2 to 4 seeds of 4 reaching it) more than UAVs (22.75 exact, 22.75-23.50
noisy).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path
from typing import Any

from swarmd import cache
from swarmd.mission import mission_from_data
from swarmd.sim.runner import simulate

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
BASES = ("attack", "fig10-formation")
LEVELS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 1.0),  # exact sensors: today's behaviour
    (0.5, 2.0, 1.0),
    (0.5, 2.0, 0.3),
    (2.0, 5.0, 1.0),
    (2.0, 5.0, 0.3),
)
"""(range_sd m, bearing_sd deg, mu)."""


def fly(base: str, range_sd: float, bearing_deg: float, mu: float, seed: int) -> dict[str, Any]:
    data = json.loads((MISSIONS / f"{base}.json").read_text())
    data["seed"] = seed
    data["estimation"] = {"range_sd": range_sd, "bearing_sd_deg": bearing_deg, "mu": mu}
    mission = mission_from_data(data)
    m = simulate(mission, record=False).metrics
    m["sensing_range"] = mission.resolved_sensing_range
    return m


def row(base: str, level: tuple[float, float, float], seeds: int) -> str:
    range_sd, bearing_deg, mu = level
    runs = [fly(base, range_sd, bearing_deg, mu, s) for s in range(seeds)]
    sensing = runs[0]["sensing_range"]
    one = 2.45 * math.hypot(range_sd, sensing * math.radians(bearing_deg))

    def pooled(key: str) -> float:
        weights = [r["estimation_samples"] for r in runs]
        values = [r[key] or 0.0 for r in runs]
        return sum(w * v for w, v in zip(weights, values, strict=True)) / max(sum(weights), 1)

    worst = max(r["estimation_error_max"] or 0.0 for r in runs)
    consensus = max((r["consensus_time_s"] or 0.0) for r in runs)
    unreached = sum(r["consensus_unreached"] for r in runs)
    survivors = statistics.mean(r["survivors"] for r in runs)
    reached = [r["time_to_target_s"] for r in runs if r["time_to_target_s"] is not None]
    to_target = f"{statistics.mean(reached):6.1f} ({len(reached)}/{seeds})" if reached else "-"
    return (
        f"{base:16s} {range_sd:5.1f} {bearing_deg:5.1f} {mu:4.1f}"
        f" {pooled('estimation_error_p50'):6.2f} {pooled('estimation_error_p95'):6.2f}"
        f" {worst:6.2f} {one:7.2f} {consensus:6.1f}"
        f" {unreached:3d} {survivors:6.2f}   {to_target}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=4, help="seeds per row (default 4)")
    args = parser.parse_args()
    cache.enable()
    print(f"# Section V-B estimation, {args.seeds} seeds per row")
    print(
        f"{'mission':16s} {'rng':>5s} {'brg':>5s} {'mu':>4s} {'p50':>6s} {'p95':>6s} {'max':>6s}"
        f" {'1 sensor':>7s} {'agree':>6s} {'un':>3s} {'surv.':>6s}   to target s"
    )
    print("-" * 100)
    for base in BASES:
        for level in LEVELS:
            print(row(base, level, args.seeds), flush=True)
    print("rng m, brg deg: sensor noise sd; p50/p95 m: the seeds' percentiles, sample-weighted;")
    print("max m: worst seed; agree s: largest time to consensus; un: predators never agreed on")


if __name__ == "__main__":
    main()
