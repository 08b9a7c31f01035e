"""The safety filter on generated worlds, with the simulator's step guard off.

    python benchmarks/safety.py [--seed 101] [--worlds 12] [--families forest,corridor,...]
                                [--jobs 2]

Flies world ``0 .. worlds-1`` of ``seed`` of each family (its defaults; ``forest`` at densities
2, 4 and 5; trap worlds with bodies of radius 0.15) twice, with the simulator's step guard off
(its default): without a filter and with ``planner.safety: {}``, collisions recorded rather
than stopping the run, guidance off and the ``componentwise`` controller (`PINNED`). Prints,
per family and setting, how many runs reached the goal, how many touched an obstacle, how many
had two bodies overlap, how many stalled, the runs whose filter found no safe velocity at some
step, and the escapes and failed escapes. Runs the compiled engine where numba is installed, on
``--jobs`` processes.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import time

from swarmfield import scenario_from_dict, simulate
from swarmfield.errors import ScenarioError
from swarmfield.model.scenario import set_values
from swarmfield.studies.worlds import generate

#: The worlds measured: a label, a family, its parameters and settings of the scenario.
WORLDS: dict[str, tuple[str, dict, list]] = {
    "forest": ("forest", {"density": 2, "shape": "grid", "uavs": 6}, []),
    "forest-4": ("forest", {"density": 4}, []),
    "forest-5": ("forest", {"density": 5}, []),
    "corridor": ("corridor", {"walls": 3, "gap": 3}, []),
    "moving": ("moving", {"count": 4, "speed": 2.5}, []),
    "polygons": ("polygons", {"count": 10, "concave": 0.7}, []),
    "forest3d": ("forest3d", {}, []),
    "traps": ("traps", {}, [("uavs.radius", 0.15)]),
}


#: The filter is measured under the planners it was built for: no guidance and the
#: ``componentwise`` controller (the families' defaults before guidance; see
#: ``benchmarks/guidance.py`` for the defaults of today).
PINNED = [("planner.guidance", None), ("planner.controller.mode", "componentwise")]


def run(job: tuple[str, int, int, bool]) -> dict:
    label, seed, index, safe = job
    family, params, sets = WORLDS[label]
    data = generate(family, seed, index, params)
    values = [*sets, *PINNED, ("sim.collision", "record"), ("planner.safety", {} if safe else None)]
    try:
        scenario = scenario_from_dict(set_values(data, values))
    except ScenarioError:  # e.g. a trap world whose start lies within a body of a wall
        return {"label": label, "safe": safe, "refused": True}
    r = simulate(scenario)
    escapes = [e for e in r.events if e["kind"] == "escape"]
    return {
        "label": label,
        "safe": safe,
        "refused": False,
        "reached": r.reached,
        "hit": r.collisions > 0,
        "overlap": r.uav_collisions > 0,
        "stalled": r.status == "stalled",
        "infeasible": any(e["kind"] == "safety_infeasible" for e in r.events),
        "escapes": len(escapes),
        "failed": sum(e["outcome"] != "escaped" for e in escapes),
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
    print(f"seed {args.seed}, {args.worlds} worlds each, guard off, "
          f"{time.perf_counter() - start:.0f} s")  # fmt: skip
    print(f"{'world':<10} {'filter':<6} {'reached':>7} {'hit':>4} {'overlap':>7} {'stalled':>7} "
          f"{'infeasible':>10} {'escapes (failed)':>16} {'median wall s':>13}")  # fmt: skip
    for lab in labels:
        for safe in (False, True):
            mine = [r for r in rows if r["label"] == lab and r["safe"] == safe]
            refused = sum(r["refused"] for r in mine)
            mine = [r for r in mine if not r["refused"]]
            walls = sorted(r["wall"] for r in mine)
            escapes = f"{sum(r['escapes'] for r in mine)} ({sum(r['failed'] for r in mine)})"
            print(
                f"{lab:<10} {'on' if safe else 'off':<6} "
                f"{sum(r['reached'] for r in mine):>4}/{len(mine):<2} "
                f"{sum(r['hit'] for r in mine):>4} {sum(r['overlap'] for r in mine):>7} "
                f"{sum(r['stalled'] for r in mine):>7} {sum(r['infeasible'] for r in mine):>10} "
                f"{escapes:>16} {walls[len(walls) // 2]:>13.2f}"
                + (f"  ({refused} refused)" if refused else "")
            )


if __name__ == "__main__":
    main()
