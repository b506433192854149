"""Offline simulator speed against the paper's Table 3: a 200 s mission at dt = 0.1 s.

The paper's row is the execution time its implementation took for N UAVs (its machine, its
scene). Ours is the wall time of `swarmd.sim.runner.simulate`, recording off, on one scene scaled
with N: the fleet on a 4 m grid (the paper's r = 4) foraging north toward a target 120 m beyond
its front edge, and the paper's two predators 60 m ahead of that edge, so that every fleet size
meets them after about 40 s and then gathers on the target: foraging, evasion, splits, reunion
and the gathered lattice are all exercised. (The target used to be 500 m away, out of reach:
with every UAV pulled to the one point the gathering fleet packed ever denser; each cluster now
stops inside the disc its lattice needs, swarmd.core.arrival, and benchmarks/gathering.py
measures that lattice against N.)
Run: `.venv/bin/python benchmarks/offline.py` (`--quick` stops at N = 1000; `--ticks T` runs T
ticks and scales the times to 2000).
"""

from __future__ import annotations

import argparse
import math
import platform
import tracemalloc

from swarmd.mission import Mission, mission_from_data
from swarmd.sim.runner import simulate

PAPER_S = {4: 9.48, 9: 16.64, 16: 23.62, 25: 28.03, 49: 50.19, 64: 64.24, 225: 144.95}
SIZES = [4, 9, 16, 25, 49, 64, 225, 1000, 10000]
FULL_TICKS = 2000


def scene(n: int, ticks: int) -> Mission:
    """The benchmark mission for N UAVs (see the module docstring)."""
    spacing = 4.0
    front = (math.ceil(n / math.ceil(math.sqrt(n))) - 1) * spacing / 2
    return mission_from_data(
        {
            "name": f"benchmark-{n}",
            "seed": 1,
            "dt": 0.1,
            "duration": ticks * 0.1,
            "fleet": {
                "count": n,
                "layout": {"kind": "grid", "center": [0, 0], "spacing": spacing, "heading_deg": 90},
            },
            "spacing": {"r": 4.0, "eps": 0.5},
            "target": {"position": [0, front + 120], "r_ft": 12},
            "predators": {
                "agents": [
                    {"position": [-5, front + 60], "v_max": 2.2},
                    {"position": [5, front + 60], "v_max": 2.2},
                ],
                "territory": 40,
            },
        }
    )


def peak_memory_mib(n: int) -> float:
    """Peak Python-traced memory of a 20-tick run with recording off."""
    tracemalloc.start()
    simulate(scene(n, 20), record=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="stop at N = 1000")
    parser.add_argument("--ticks", type=int, default=FULL_TICKS, help="ticks per run")
    args = parser.parse_args()
    sizes = [n for n in SIZES if not (args.quick and n > 1000)]
    machine = platform.processor() or platform.machine()
    print(f"# offline simulator, {args.ticks} ticks scaled to {FULL_TICKS}; {machine}")
    header = (
        f"{'N':>6} {'ours s':>9} {'ms/tick':>9} {'paper s':>9} {'paper/ours':>11} {'peak MiB':>9}"
    )
    print(header)
    print("-" * len(header))
    per_tick: dict[int, float] = {}
    for n in sizes:
        simulate(scene(n, 5), record=False)  # warm caches and imports
        result = simulate(scene(n, args.ticks), record=False)
        wall = result.metrics["wall_time_s"] * FULL_TICKS / args.ticks
        per_tick[n] = wall / FULL_TICKS
        paper = PAPER_S.get(n)
        ratio = f"{paper / wall:11.0f}" if paper else f"{'-':>11}"
        paper_txt = f"{paper:9.2f}" if paper else f"{'-':>9}"
        mem = peak_memory_mib(n)
        print(f"{n:6d} {wall:9.3f} {per_tick[n] * 1e3:9.3f} {paper_txt} {ratio} {mem:9.1f}")
    big = [n for n in sizes if n >= 1000]
    if len(big) >= 2:
        lo, hi = big[0], big[-1]
        slope = math.log(per_tick[hi] / per_tick[lo]) / math.log(hi / lo)
        nlogn = math.log((hi * math.log(hi)) / (lo * math.log(lo))) / math.log(hi / lo)
        print(f"time per tick from N = {lo} to {hi} grows as N^{slope:.2f}; N log N: N^{nlogn:.2f}")
    print("paper s: Table 3 of the paper (its implementation, its machine)")
    print("targets: N = 225 in <= 0.5 s, N = 10000 in <= 30 s, growth no faster than N log N")


if __name__ == "__main__":
    main()
