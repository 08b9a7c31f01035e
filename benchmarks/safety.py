"""The safety filter on generated worlds, with the simulator's step guard off.

    python benchmarks/safety.py [--seed 101] [--worlds 12] [--families forest,corridor,...]
                                [--jobs 2]

Flies world ``0 .. worlds-1`` of ``seed`` of each family (its defaults; ``forest`` also at
density 4) twice, with ``sim.min_clearance`` off: without a filter and with
``planner.safety: {}``. Prints, per family and setting, how many runs reached the goal, how many
touched an obstacle, how many had two bodies overlap, and the runs whose filter found no safe
velocity at some step. Runs the numpy engine (the compiled engine does not run the filter yet),
on ``--jobs`` processes.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import time

from swarmfield import scenario_from_dict, simulate
from swarmfield.model.scenario import set_values
from swarmfield.studies.worlds import generate

#: The worlds measured: a label, a family and its parameters.
WORLDS = {
    "forest": ("forest", {"density": 2, "shape": "grid", "uavs": 6}),
    "forest-4": ("forest", {"density": 4}),
    "corridor": ("corridor", {"walls": 3, "gap": 3}),
    "moving": ("moving", {"count": 4, "speed": 2.5}),
    "polygons": ("polygons", {"count": 10, "concave": 0.7}),
    "forest3d": ("forest3d", {}),
}


def run(job: tuple[str, int, int, bool]) -> dict:
    label, seed, index, safe = job
    family, params = WORLDS[label]
    data = generate(family, seed, index, params)
    values = [("sim.min_clearance", None), ("sim.engine", "numpy"), ("sim.collision", "record")]
    values.append(("planner.safety", {} if safe else None))
    r = simulate(scenario_from_dict(set_values(data, values)))
    return {
        "label": label,
        "safe": safe,
        "reached": r.reached,
        "hit": r.collisions > 0,
        "overlap": r.uav_collisions > 0,
        "infeasible": any(e["kind"] == "safety_infeasible" for e in r.events),
        "wall": r.wall_time_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=101)
    parser.add_argument("--worlds", type=int, default=12)
    parser.add_argument("--families", default=",".join(WORLDS))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    labels = args.families.split(",")
    jobs = [(lab, args.seed, i, safe) for lab in labels for i in range(args.worlds)
            for safe in (False, True)]  # fmt: skip
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(run, jobs))
    print(f"seed {args.seed}, {args.worlds} worlds each, guard off, numpy engine, "
          f"{time.perf_counter() - start:.0f} s")  # fmt: skip
    print(f"{'world':<10} {'filter':<7} {'reached':>8} {'hit obstacle':>13} {'bodies overlap':>15} "
          f"{'no safe velocity':>17} {'median wall s':>14}")  # fmt: skip
    for lab in labels:
        for safe in (False, True):
            mine = [r for r in rows if r["label"] == lab and r["safe"] == safe]
            walls = sorted(r["wall"] for r in mine)
            print(
                f"{lab:<10} {'on' if safe else 'off':<7} "
                f"{sum(r['reached'] for r in mine):>5}/{len(mine):<2} "
                f"{sum(r['hit'] for r in mine):>13} {sum(r['overlap'] for r in mine):>15} "
                f"{sum(r['infeasible'] for r in mine):>17} {walls[len(walls) // 2]:>14.2f}"
            )


if __name__ == "__main__":
    main()
