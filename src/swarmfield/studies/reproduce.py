"""Re-running the paper's experiments and comparing with its published figures.

Each experiment returns [`Comparison`][] rows; with an output folder every run is saved in a
subfolder and the rows are written to ``comparison.json``. Table 2 and section 4.2 also run
every case at a tenth of its time step, to show the time-step-converged value beside the one
at the paper's step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from swarmfield.engine.simulate import simulate_batch
from swarmfield.model.scenario import Scenario, load_scenario
from swarmfield.results.result import Result, strict_json
from swarmfield.studies import paper

DIRECTIONS = ("sign", "sat", "smooth")
#: The converged runs use the case's time step divided by this.
CONVERGED_DT_DIVISOR = 10


def scenario_path(filename: str) -> Path:
    """Path of a scenario shipped with swarmfield (the repository's ``scenarios/``)."""
    return Path(str(resources.files("swarmfield") / "scenarios" / filename))


@dataclass(frozen=True)
class Case:
    """One run of an experiment: its scenario, overrides and the paper's figure for it.

    ``expected`` says whether the paper's method is expected to reach the goal here (a
    baseline trapped by design is not); ``converged`` asks for a second run at a tenth of the
    time step.
    """

    label: str
    path: Path
    overrides: list[str]
    paper: paper.PaperRun
    expected: bool = True
    converged: bool = False


@dataclass(frozen=True)
class Comparison:
    """One of our runs beside the paper's figure for it (and, optionally, the same run at a
    tenth of the time step)."""

    label: str
    summary: dict[str, Any]
    paper: paper.PaperRun
    expected: bool = True
    converged: dict[str, Any] | None = None

    @property
    def error(self) -> float | None:
        """Relative ``t_end`` error against the paper, ``None`` unless the goal was reached."""
        return _error(self.summary, self.paper)

    @property
    def converged_error(self) -> float | None:
        """The same for the run at a tenth of the time step, ``None`` without one."""
        return None if self.converged is None else _error(self.converged, self.paper)

    @property
    def as_expected(self) -> bool:
        """Whether the run ended as the paper's method should: the goal reached where expected
        (baselines trapped by design count as expected whatever their status)."""
        return self.summary["reached"] or not self.expected

    def as_dict(self) -> dict[str, Any]:
        """Plain-JSON form, as written to ``comparison.json``."""
        s = self.summary
        out = {
            "label": self.label,
            "status": s["status"],
            "expected_to_reach": self.expected,
            "dt": s["dt"],
            "t_end": s["t_end"],
            "paper_t_end": self.paper.t_end,
            "t_end_error": self.error,
            "leader_final_deviation": s["leader_final_deviation"],
            "final_deviation": s["final_deviation"],
            "paper_leader_final_deviation": list(self.paper.deviation),
            "planner": s["planner"],
            "leader_path_length": s["path_length"][0],
            "path_ratio": s["path_ratio"],
            "escapes": s["escapes"],
            "escape_failures": s["escape_failures"],
            "collisions": s["collisions"],
            "min_obstacle_clearance": s["min_obstacle_clearance"],
            "reformation_time": s["reformation_time"],
        }
        if self.converged is not None:
            c = self.converged
            out["converged"] = {
                "dt": c["dt"],
                "status": c["status"],
                "t_end": c["t_end"],
                "t_end_error": self.converged_error,
                "final_deviation": c["final_deviation"],
            }
        return out


def _error(summary: dict[str, Any], published: paper.PaperRun) -> float | None:
    return summary["t_end"] / published.t_end - 1.0 if summary["reached"] else None


def error_stats(errors: list[float | None]) -> tuple[float, float] | None:
    """Root-mean-square and largest absolute relative error over the runs that have one."""
    values = [e for e in errors if e is not None]
    if not values:
        return None
    return math.sqrt(sum(e * e for e in values) / len(values)), max(abs(e) for e in values)


def error_summary(rows: list[Comparison]) -> list[str]:
    """The ``t_end`` error against the paper as rms and max, at each case's time step and (for
    the rows that have one) at a tenth of it; one sentence each."""
    lines = []
    for name, errors in (
        ("", [r.error for r in rows]),
        (" at dt/10", [r.converged_error for r in rows if r.converged is not None]),
    ):
        stats = error_stats(errors)
        if stats is not None:
            counted = sum(e is not None for e in errors)
            lines.append(
                f"t_end error against the paper{name}: rms {100 * stats[0]:.1f} %, "
                f"max {100 * stats[1]:.1f} % (over the {counted} run{'s' * (counted != 1)} that "
                "reached the goal)"
            )
    return lines


def table2_cases() -> Iterator[Case]:
    """The nine configurations of Table 2."""
    for group in (1, 2, 3):
        for s in DIRECTIONS:
            path = scenario_path(f"paper-4.1-group{group}.yaml")
            overrides = [f"planner.controller.s={s}"]
            yield Case(f"group{group}-{s}", path, overrides, paper.TABLE2[group, s], converged=True)


def complex_cases() -> Iterator[Case]:
    """Section 4.2 with the paper's chosen controller."""
    yield Case(
        "complex-sat", scenario_path("paper-4.2-complex.yaml"), [], paper.COMPLEX, converged=True
    )


ESCAPE_PLANNERS = ("apf", "sa-apf", "dsa-aapf")


def escape_cases() -> Iterator[Case]:
    """Section 4.3: both traps, each with the classical, plain-SA and deflected planners (only
    the paper's method is expected to get out)."""
    for trap, published in paper.ESCAPE.items():
        for planner in ESCAPE_PLANNERS:
            path = scenario_path(f"paper-4.3-{trap}.yaml")
            yield Case(
                f"{trap}-{planner}",
                path,
                [f"planner.name={planner}"],
                published,
                expected=planner == "dsa-aapf",
            )


EXPERIMENTS: dict[str, Callable[[], Iterator[Case]]] = {
    "table2": table2_cases,
    "complex": complex_cases,
    "escape": escape_cases,
}


def run_experiment(
    name: str,
    out: Path | None = None,
    on_run: Callable[[Comparison, Result], None] | None = None,
) -> list[Comparison]:
    """Run every case of experiment ``name`` (a key of `EXPERIMENTS`).

    Parameters
    ----------
    out
        If given, a folder to write into (the command line gives a staging folder,
        [`swarmfield.io.folders.staged`][]): each run goes to ``out/<label>/`` and the rows to
        ``out/comparison.json``.
    on_run
        Called with each case's row and result as soon as its runs are done (for progress;
        the runs go through [`swarmfield.engine.simulate.simulate_batch`][], so the compiled ones
        come first, together).

    Returns
    -------
    list[Comparison]
        One row per case, in the experiment's order.
    """
    cases = list(EXPERIMENTS[name]())
    scenarios: list[Scenario] = []
    parts: list[list[int]] = []  # each case's run, then its converged run
    for case in cases:
        scenario = load_scenario(case.path, case.overrides)
        parts.append([len(scenarios)])
        scenarios.append(scenario)
        if case.converged:
            fine = f"sim.dt={scenario.sim.dt / CONVERGED_DT_DIVISOR:.6e}"
            parts[-1].append(len(scenarios))
            scenarios.append(load_scenario(case.path, [*case.overrides, fine]))
    results: dict[int, Result] = {}
    rows: dict[int, Comparison] = {}

    def finished(i: int, result: Result) -> None:
        """Make a case's row as soon as its runs are in (the batch's first, then numpy's)."""
        results[i] = result
        for k, case in enumerate(cases):
            if k in rows or not all(j in results for j in parts[k]):
                continue
            main = results[parts[k][0]]
            converged = results[parts[k][1]].summary() if case.converged else None
            row = Comparison(case.label, main.summary(), case.paper, case.expected, converged)
            rows[k] = row
            if out is not None:
                (out / case.label).mkdir()
                main.write(out / case.label)
            if on_run is not None:
                on_run(row, main)

    simulate_batch(scenarios, finished)
    ordered = [rows[k] for k in range(len(cases))]
    if out is not None:
        text = strict_json([r.as_dict() for r in ordered])
        (out / "comparison.json").write_text(text, encoding="utf-8")
    return ordered
