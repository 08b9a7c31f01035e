"""Core benchmarks: ``python benchmarks/run.py [--repeats N] [--quick]``.

Prints

1. the wall time of ``swarmfield reproduce table2`` (the nine Table 2 cases at the paper's
   time step and again at a tenth of it, in process);
2. step throughput, UAV-steps per second, for n in {5, 100, 1000} UAVs and m in {1, 100, 1000}
   circular obstacles, on seeded random worlds (``scale.world``: obstacles scattered among the
   UAVs, so the repulsion has work to do), planner ``aapf``, 50 steps per run, in the engine
   ``sim.engine: auto`` picks (the compiled one; ``benchmarks/scale.py`` compares engines).

Each figure is the median over ``--repeats`` runs in this process; compare figures from one run
of this script, not across machines.
"""

from __future__ import annotations

import argparse
import sys

from scale import median_time, world

from swarmfield.engine.simulate import simulate
from swarmfield.model.scenario import scenario_from_dict
from swarmfield.studies.reproduce import run_experiment

STEPS = 50


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="skip n = 1000")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")

    t = median_time(lambda: run_experiment("table2"), args.repeats)
    print(f"reproduce table2 (9 cases at dt and dt/10): median {t:.2f} s over {args.repeats}")

    print(f"\n{'n':>6} {'m':>6} {'median s/step':>14} {'UAV-steps/s':>14}")
    sizes = (5, 100) if args.quick else (5, 100, 1000)
    for n in sizes:
        for m in (1, 100, 1000):
            sc = scenario_from_dict(world(n, m, STEPS))
            steps = simulate(sc).steps
            t = median_time(lambda sc=sc: simulate(sc), args.repeats)
            print(f"{n:>6} {m:>6} {t / steps:>14.3e} {n * steps / t:>14.3e}")


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
