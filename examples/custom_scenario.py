"""A scenario written from scratch: three UAVs in a line formation fly past a wall of boxes
and a polygon, with physical limits (0.2 m bodies, 4 m/s, 8 m/s^2), then the run is saved with
its figures, an interactive replay and a QGroundControl mission for each UAV.

    python examples/custom_scenario.py [OUT_DIR]

The dictionary below is exactly what a scenario YAML file holds; ``scenario_from_dict``
validates it as ``swarmfield validate`` would (a mistake is a ``ScenarioError`` naming the
field).
"""

from __future__ import annotations

import sys
from pathlib import Path

from swarmfield import scenario_from_dict, simulate
from swarmfield.export.missions import Origin, mission_files, waypoints
from swarmfield.plot import save_run_figures

SCENARIO = {
    "name": "custom-wall",
    "description": "Three UAVs past a wall with a gap and a wedge.",
    "sim": {"dt": 0.01, "t_max": 30, "tol": 0.05},
    "uavs": {
        "start": [[0, 0], [-1.5, -1.5], [-1.5, 1.5]],
        "gamma": 1,
        "radius": 0.2,
        "v_max": 4,
        "a_max": 8,
    },
    "formation": {
        "goal": [24, 2],
        "offsets": [[0, 0], [1.5, 1.5], [1.5, -1.5]],
        "edges": [[1, 2], [1, 3]],
    },
    "obstacles": [
        {"box": {"min": [8, -8], "max": [9, -1.5]}},
        {"box": {"min": [8, 3.5], "max": [9, 10]}},
        {"polygon": {"vertices": [[15, 0], [18, -2.5], [18, 2.5]]}},
    ],
    "planner": {
        "name": "dsa-aapf",
        "k_att0": 2,
        "k_rep": 20,
        "rho0": 3,
        "h": 2,
        "tau": 4,
        "controller": {"s": "sat", "phi": "linear"},
        "separation": {"radius": 1.0, "gain": 10},
    },
    "seed": 0,
}


def main(out: Path) -> int:
    result = simulate(scenario_from_dict(SCENARIO))
    s = result.summary()
    print(
        f"{s['status']}: t_end {s['t_end']:.2f} s, leader path ratio {s['path_ratio'][0]:.2f}, "
        f"min clearance {s['min_obstacle_clearance']:.2f} m, collisions {s['collisions']}"
    )
    result.save(out, force=True)
    figures = save_run_figures(result, out)
    written = [p.name for p in figures]
    try:
        from swarmfield.export.replay import write_replay

        written.append(write_replay(result, out / "replay.html").name)
    except ImportError:  # the view extra (plotly) is not installed
        pass
    try:
        missions = waypoints(result, Origin(47.397742, 8.545594, 488.0), spacing=2.0)
    except ImportError:  # the missions extra (pymap3d) is not installed
        missions = []
    for name, text in mission_files(missions, "qgc-plan").items():
        (out / name).write_text(text, encoding="utf-8")
        written.append(name)
    print(f"wrote {out}/ ({', '.join(written)})")
    return 0 if result.reached else 1


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/custom-wall")))
