"""Guidance through clutter: the targets of the guidance issue on worlds the project has not
tuned on, with the simulator's step guard off.

    python benchmarks/guidance.py [--seed 303] [--worlds 10] [--families forest-1,corridor,...]
                                  [--planners dsa-aapf,orca] [--jobs 2]

Flies world ``0 .. worlds-1`` of ``seed`` of each family with the family defaults (the safety
filter, guidance and the ``cruise`` controller on, the step guard off), collisions recorded
rather than stopping the run, once per planner (``dsa-aapf``: the family default; ``orca``:
``planner.name=orca``; ``unguided``: ``dsa-aapf`` with ``planner.guidance=null``;
``orca-unguided``: ``orca`` likewise). Prints per
world and planner how many runs reached the goal, touched an obstacle, had two bodies overlap or
stalled, the medians of ``t_end``, of the leader's path ratio and of the followers' formation
error after the clutter, the routes planned, and for every pair of planners the median ratio of
``t_end`` over the worlds both reached. Then the cost of a route: plan and replan times for a
world of 1,000 circles (median of ``--repeats``). Runs the compiled engine where numba is
installed (ORCA always runs in numpy), on ``--jobs`` processes.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import statistics
import time

import numpy as np

from swarmfield import scenario_from_dict, simulate
from swarmfield.errors import ScenarioError
from swarmfield.method.guidance import plan, point_at
from swarmfield.model.scenario import set_values
from swarmfield.studies.worlds import generate

#: The worlds measured: a label, a family and its parameters.
WORLDS: dict[str, tuple[str, dict]] = {
    "forest-1": ("forest", {"density": 1}),
    "forest-3": ("forest", {"density": 3}),
    "forest-5": ("forest", {"density": 5}),
    "corridor": ("corridor", {"walls": 2, "gap": 2.5, "shape": "grid", "uavs": 6}),
    "polygons": ("polygons", {"count": 12, "concave": 0.8}),
    "moving": ("moving", {}),
    "forest3d": ("forest3d", {}),
}

#: The planners: a label and the settings that make it.
PLANNERS: dict[str, list] = {
    "dsa-aapf": [],
    "orca": [("planner.name", "orca")],
    "unguided": [("planner.guidance", None)],
    "orca-unguided": [("planner.name", "orca"), ("planner.guidance", None)],
}


def run(job: tuple[str, str, int, int]) -> dict:
    label, planner, seed, index = job
    family, params = WORLDS[label]
    data = generate(family, seed, index, params)
    values = [*PLANNERS[planner], ("sim.collision", "record")]
    try:
        scenario = scenario_from_dict(set_values(data, values))
    except ScenarioError as err:
        return {"label": label, "planner": planner, "index": index, "refused": str(err)}
    r = simulate(scenario)
    s = r.summary()
    return {
        "label": label,
        "planner": planner,
        "index": index,
        "refused": None,
        "reached": r.reached,
        "hit": r.collisions > 0,
        "overlap": r.uav_collisions > 0,
        "stalled": r.status == "stalled",
        "t_end": r.t_end,
        "ratio": s["path_ratio"][0] if s["path_ratio"] else None,
        "error": s["formation_error_rms"],
        "routes": sum(e["kind"] == "route" for e in r.events),
        "columns": max((e["columns"] or 0 for e in r.events if e["kind"] == "route"), default=0),
    }


def median(values: list) -> str:
    values = [v for v in values if v is not None]
    return f"{statistics.median(values):.2f}" if values else "-"


def rows_of(rows: list[dict], label: str, planner: str) -> list[dict]:
    """The refused rows of one world and planner."""
    return [r for r in rows if r["label"] == label and r["planner"] == planner and r["refused"]]


def report(rows: list[dict], labels: list[str], planners: list[str]) -> None:
    print(f"{'world':<9} {'planner':<13} {'reached':>7} {'hit':>4} {'overlap':>7} {'stalled':>7} "
          f"{'t_end':>6} {'ratio':>6} {'error':>6} {'routes':>6} {'columns':>7}")  # fmt: skip
    for lab in labels:
        for p in planners:
            mine = [r for r in rows if r["label"] == lab and r["planner"] == p]
            refused = sum(r["refused"] is not None for r in mine)
            mine = [r for r in mine if r["refused"] is None]
            won = [r for r in mine if r["reached"]]
            print(
                f"{lab:<9} {p:<13} {len(won):>4}/{len(mine):<2} "
                f"{sum(r['hit'] for r in mine):>4} {sum(r['overlap'] for r in mine):>7} "
                f"{sum(r['stalled'] for r in mine):>7} {median([r['t_end'] for r in won]):>6} "
                f"{median([r['ratio'] for r in won]):>6} {median([r['error'] for r in won]):>6} "
                f"{sum(r['routes'] for r in mine):>6} "
                f"{max((r['columns'] for r in mine), default=0):>7}"
                + (f"  ({refused} refused)" if refused else "")
            )
            if refused:
                print(f"  refused: {next(r['refused'] for r in rows_of(rows, lab, p))}")
    for a, b in [(a, b) for i, a in enumerate(planners) for b in planners[i + 1 :]]:
        for lab in labels:
            t = {(r["planner"], r["index"]): r["t_end"] for r in rows
                 if r["label"] == lab and r["refused"] is None and r["reached"]}  # fmt: skip
            both = [t[a, i] / t[b, i] for (p, i) in t if p == a and (b, i) in t]
            if both:
                print(f"t_end {a}/{b} on {lab}: median {statistics.median(both):.3f} "
                      f"over {len(both)} worlds both reached")  # fmt: skip


def route_cost(seed: int, repeats: int) -> None:
    """Plan and replan times of the leader's route in a forest of 1,000 circles."""
    data = generate("forest", seed, 0, {"density": 10, "length": 200, "width": 50})
    scenario = scenario_from_dict(data)
    world = scenario.world
    start = scenario.start[0]
    for name in ("plan from the start", "replan from halfway"):
        times, route = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            route = plan(scenario, 0.0, start, 0)
            times.append(time.perf_counter() - t0)
        if route is not None:  # the next plan starts halfway along this route
            start = np.empty(scenario.dim)
            point_at(route.P, route.S, 0.5 * route.length, start)
        got = f"{route.length:.1f} m, {len(route.sections)} column sections" if route else "none"
        print(f"{name} among {world.n_obstacles} circles: median "
              f"{statistics.median(times):.3f} s of {repeats} (route: {got})")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=303)
    parser.add_argument("--worlds", type=int, default=10)
    parser.add_argument("--families", default=",".join(WORLDS))
    parser.add_argument("--planners", default="dsa-aapf,orca")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    labels, planners = args.families.split(","), args.planners.split(",")
    for name, table in (("world", WORLDS), ("planner", PLANNERS)):
        for x in labels if name == "world" else planners:
            if x not in table:
                parser.error(f"unknown {name} {x!r}, expected one of {list(table)}")
    jobs = [(lab, p, args.seed, i) for lab in labels for p in planners
            for i in range(args.worlds)]  # fmt: skip
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(run, jobs))
    print(f"seed {args.seed}, {args.worlds} worlds each, family defaults, guard off, "
          f"{time.perf_counter() - start:.0f} s")  # fmt: skip
    report(rows, labels, planners)
    route_cost(args.seed, args.repeats)


if __name__ == "__main__":
    main()
