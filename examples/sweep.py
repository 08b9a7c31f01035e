"""A small study: two planners in four seeded forests at three repulsive gains (24 runs), the
rows read back from Parquet, tabulated and drawn.

    python examples/sweep.py [OUT_DIR]

The spec is what a ``swarmfield sweep`` YAML file holds. After an interruption,
``run_sweep(..., resume=True)`` runs only the missing runs.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import yaml

from swarmfield.plot import save_figure
from swarmfield.plot.sweep import sweep_figure
from swarmfield.studies.sweep import load_sweep, read_runs, run_sweep

SPEC = {
    "name": "forest-gain",
    "description": "aapf and dsa-aapf in four forests at three repulsive gains.",
    "world": {"family": "forest", "worlds": 4, "seed": 0, "params": {"uavs": 5, "density": 2}},
    "planners": ["aapf", "dsa-aapf"],
    "grid": {"planner.k_rep": [10, 20, 40]},
}


def main(out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    spec = out.parent / f"{out.name}.yaml"
    spec.write_text(yaml.safe_dump(SPEC, sort_keys=False), encoding="utf-8")
    run_sweep(load_sweep(spec), out, force=True)
    rows = read_runs(out).to_pylist()
    cells: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        cells[row["planner"], row["planner.k_rep"]].append(row)
    print(f"{'planner':<10}{'k_rep':>6}{'reached':>9}{'median t_end (s)':>18}")
    for (planner, k_rep), group in sorted(cells.items()):
        times = sorted(r["t_end"] for r in group if r["reached"])
        median = f"{times[len(times) // 2]:.2f}" if times else "-"
        reached = sum(r["reached"] for r in group)
        print(f"{planner:<10}{k_rep:>6g}{reached:>6}/{len(group)}{median:>18}")
    figure = out / "success-k_rep.png"
    save_figure(sweep_figure(read_runs(out), "planner.k_rep", None, "success", "planner"), figure)
    print(f"wrote {out}/ ({len(rows)} rows in runs.parquet, {figure.name})")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/forest-gain"))
