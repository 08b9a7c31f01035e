"""Core benchmarks: ``python benchmarks/run.py [--repeats N] [--quick]``.

Prints

1. the wall time of ``swarmfield reproduce table2`` (the nine Table 2 cases at the paper's
   time step and again at a tenth of it, in process);
2. step throughput, UAV-steps per second, for n in {5, 100, 1000} UAVs and m in {1, 100, 1000}
   circular obstacles, on seeded random worlds (obstacles scattered among the UAVs, so the
   repulsion has work to do), planner ``aapf``, 50 steps per run.

Each figure is the median over ``--repeats`` runs in this process; compare figures from one run
of this script, not across machines.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from swarmfield.reproduce import run_experiment
from swarmfield.scenario import scenario_from_dict
from swarmfield.simulate import simulate

STEPS = 50


def random_world(n: int, m: int, seed: int = 0) -> dict:
    """n UAVs on a jittered grid, m circles among them (none covering a UAV), goal far away."""
    rng = np.random.default_rng(seed)
    side = max(10.0, 2.0 * np.sqrt(n + m))
    start = rng.uniform(0, side, size=(n, 2))
    start[0] = [side / 2, side / 2]
    offsets = start[0] - start  # the formation is the start layout, leader first
    centers, radii = [], []
    while len(centers) < m:
        c = rng.uniform(0, side, size=2)
        r = float(rng.uniform(0.1, 0.3))
        if np.min(np.linalg.norm(start - c, axis=1)) > r + 0.2:
            centers.append(c.tolist())
            radii.append(r)
    edges = [[i, i + 1] for i in range(1, n)]  # a chain: connected
    return {
        "name": f"bench-n{n}-m{m}",
        "sim": {"dt": 1e-4, "t_max": STEPS * 1e-4, "collision": "record", "record_every": STEPS},
        "uavs": {"start": start.tolist(), "gamma": 1.0},
        "formation": {"goal": [side * 20, side / 2], "offsets": offsets.tolist(), "edges": edges},
        "obstacles": [
            {"circle": {"center": c, "radius": r}} for c, r in zip(centers, radii, strict=True)
        ],
        "planner": {"name": "aapf", "k_att0": 3, "k_rep": 3, "rho0": 3, "h": 1.7, "tau": 4},
    }


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="skip n = 1000")
    args = parser.parse_args()

    t = median_time(lambda: run_experiment("table2"), args.repeats)
    print(f"reproduce table2 (9 cases at dt and dt/10): median {t:.2f} s over {args.repeats}")

    print(f"\n{'n':>6} {'m':>6} {'median s/step':>14} {'UAV-steps/s':>14}")
    sizes = (5, 100) if args.quick else (5, 100, 1000)
    for n in sizes:
        for m in (1, 100, 1000):
            sc = scenario_from_dict(random_world(n, m))
            steps = simulate(sc).steps
            t = median_time(lambda sc=sc: simulate(sc), args.repeats)
            print(f"{n:>6} {m:>6} {t / steps:>14.3e} {n * steps / t:>14.3e}")


if __name__ == "__main__":
    main()
