"""Where a compiled run's time goes: ``python benchmarks/phases.py [--passes N] [--worlds W]``.

Prints, on one thread, the time a run spends in each phase of the compiled engine: validating its
scenario, preparing the kernel's arrays (`swarmfield.engine.compiled.loop._prepare`), stepping in
the kernel and building its [`Result`][swarmfield.results.result.Result]:

1. the trap benchmark's worlds (seed 0, ``dsa-aapf``, the first ``--worlds``): the mean per
   run of each phase, the best of ``--passes`` passes over the worlds;
2. ``benchmarks/scale.py``'s worlds at n = 1,000 among m = 1,000 and 100,000 circles (200
   steps): each phase's best of ``--passes`` runs, and the steps' cost per UAV-step and per
   circle within reach of a UAV (``rho0`` plus the largest radius, counted at the start).

To compare two versions of the code, run this script for each in turn (an older checkout
through ``PYTHONPATH=/path/to/checkout/src``): the machine's speed moves between invocations.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))

from scale import trap_data, world


def phases(data: dict) -> tuple[float, float, float, float, int]:
    """Seconds validating, preparing, stepping and finishing one run of ``data``, and its
    steps."""
    from swarmfield.engine.compiled import loop as compiled
    from swarmfield.model.scenario import scenario_from_dict

    t0 = time.perf_counter()
    scenario = scenario_from_dict(data)
    t1 = time.perf_counter()
    run = compiled._prepare(scenario, threads=False)
    t2 = time.perf_counter()
    with np.errstate(all="ignore"):
        compiled._advance(run, run.max_steps + 1)
    t3 = time.perf_counter()
    result = compiled._result(run, 0.0)
    t4 = time.perf_counter()
    return t1 - t0, t2 - t1, t3 - t2, t4 - t3, result.steps


def traps(count: int, passes: int) -> None:
    worlds = trap_data("dsa-aapf", count)
    phases(worlds[0])  # compiled or loaded from the cache
    best = None
    for _ in range(passes):
        total = np.sum([phases(data)[:4] for data in worlds], axis=0) / count
        best = total if best is None or total[1:].sum() < best[1:].sum() else best
    validate, prepare, steps, finish = best * 1e3
    print(f"trap worlds of seed 0 under dsa-aapf, {count} worlds, mean per run (best of "
          f"{passes} passes): validate {validate:.3f} ms, prepare {prepare:.3f} ms, kernel "
          f"{steps:.3f} ms, result {finish:.3f} ms; prepare to result "
          f"{prepare + steps + finish:.3f} ms")  # fmt: skip


def contacts(data: dict) -> float:
    """Circles within ``rho0`` plus the largest radius of a UAV's start, per UAV."""
    X = np.array(data["uavs"]["start"])
    centres = np.array([o["circle"]["center"] for o in data["obstacles"]])
    reach = data["planner"]["rho0"] + max(o["circle"]["radius"] for o in data["obstacles"])
    return sum(len(near) for near in cKDTree(centres).query_ball_point(X, reach)) / len(X)


def scaled(passes: int) -> None:
    n, steps = 1000, 200
    print(f"scale.py's worlds, n = {n:,}, {steps} steps (each phase's best of {passes} runs):")
    for m in (1000, 100_000):
        data = world(n, m, steps)
        phases(data)
        validate, prepare, kernel, finish, done = np.min(
            [phases(data) for _ in range(passes)], axis=0
        )
        per_step = kernel / (n * done) * 1e9
        near = contacts(data)
        print(f"  m = {m:>7,}: validate {validate * 1e3:.0f} ms, prepare {prepare * 1e3:.1f} ms, "
              f"steps {kernel * 1e3:.0f} ms ({per_step:.0f} ns a UAV-step; {near:.1f} circles "
              f"within reach a UAV, {per_step / near:.0f} ns each), result "
              f"{finish * 1e3:.1f} ms")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--passes", type=int, default=5)
    parser.add_argument("--worlds", type=int, default=200)
    args = parser.parse_args()
    if args.passes < 1 or args.worlds < 1:
        parser.error("--passes and --worlds must be at least 1")
    from swarmfield.engine.compiled import loop as compiled

    with compiled.one_thread():
        traps(args.worlds, args.passes)
        scaled(min(args.passes, 3))


if __name__ == "__main__":
    main()
