"""Re-running the paper's experiments and comparing with its published figures.

Each experiment returns :class:`Comparison` rows; with an output folder every run is saved in a
subfolder and the rows are written to ``comparison.json``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from swarmfield import paper
from swarmfield.result import Result, write_all
from swarmfield.scenario import Scenario, load_scenario
from swarmfield.simulate import simulate

DIRECTIONS = ("sign", "sat", "smooth")


def scenario_path(filename: str) -> Path:
    """Path of a scenario shipped with swarmfield (the repository's ``scenarios/``)."""
    return Path(str(resources.files("swarmfield") / "scenarios" / filename))


@dataclass(frozen=True)
class Comparison:
    """One of our runs beside the paper's figure for it."""

    label: str
    summary: dict[str, Any]
    paper: paper.PaperRun

    @property
    def ratio(self) -> float:
        """Our ``t_end`` over the paper's."""
        return self.summary["t_end"] / self.paper.t_end

    def as_dict(self) -> dict[str, Any]:
        """Plain-JSON form, as written to ``comparison.json``."""
        s = self.summary
        return {
            "label": self.label,
            "status": s["status"],
            "dt": s["dt"],
            "t_end": s["t_end"],
            "paper_t_end": self.paper.t_end,
            "ratio": self.ratio,
            "leader_final_deviation": s["leader_final_deviation"],
            "paper_leader_final_deviation": list(self.paper.deviation),
            "planner": s["planner"],
            "leader_path_length": s["path_length"][0],
            "escapes": s["escapes"],
            "escape_failures": s["escape_failures"],
            "collisions": s["collisions"],
            "min_obstacle_clearance": s["min_obstacle_clearance"],
            "reformation_time": s["reformation_time"],
        }


def table2_cases() -> Iterator[tuple[str, Path, list[str], paper.PaperRun]]:
    """The nine configurations of Table 2: label, scenario file, overrides, paper figure."""
    for group in (1, 2, 3):
        for s in DIRECTIONS:
            path = scenario_path(f"paper-4.1-group{group}.yaml")
            yield f"group{group}-{s}", path, [f"planner.controller.s={s}"], paper.TABLE2[group, s]


def complex_cases() -> Iterator[tuple[str, Path, list[str], paper.PaperRun]]:
    """Section 4.2 with the paper's chosen controller."""
    yield "complex-sat", scenario_path("paper-4.2-complex.yaml"), [], paper.COMPLEX


ESCAPE_PLANNERS = ("apf", "sa-apf", "dsa-aapf")


def escape_cases() -> Iterator[tuple[str, Path, list[str], paper.PaperRun]]:
    """Section 4.3: both traps, each with the classical, plain-SA and deflected planners."""
    for trap, published in paper.ESCAPE.items():
        for planner in ESCAPE_PLANNERS:
            path = scenario_path(f"paper-4.3-{trap}.yaml")
            yield f"{trap}-{planner}", path, [f"planner.name={planner}"], published


EXPERIMENTS: dict[str, Callable[[], Iterator[tuple[str, Path, list[str], paper.PaperRun]]]] = {
    "table2": table2_cases,
    "complex": complex_cases,
    "escape": escape_cases,
}


def run_experiment(
    name: str,
    out: Path | None = None,
    on_run: Callable[[Comparison, Result], None] | None = None,
) -> list[Comparison]:
    """Run every case of experiment ``name`` (a key of :data:`EXPERIMENTS`).

    Parameters
    ----------
    out
        If given, each run is saved to ``out/<label>/`` and the rows to ``out/comparison.json``.
    on_run
        Called after each run, for progress reporting.
    """
    rows = []
    for label, path, overrides, published in EXPERIMENTS[name]():
        scenario: Scenario = load_scenario(path, overrides)
        result = simulate(scenario)
        row = Comparison(label, result.summary(), published)
        if out is not None:
            result.save(out / label)
        rows.append(row)
        if on_run is not None:
            on_run(row, result)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        text = json.dumps([r.as_dict() for r in rows], indent=2).encode()
        write_all(out, {"comparison.json": lambda f: f.write(text)})
    return rows
