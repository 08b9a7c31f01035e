"""The ``swarmfield`` command: load -> simulate -> save, and the paper's experiments.

Exit codes: 0 the goal was reached (every run, for ``reproduce``), 1 a run ended otherwise,
2 bad input (one line on stderr naming the field and the problem).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from swarmfield.errors import SwarmfieldError
from swarmfield.planners import PLANNERS
from swarmfield.reproduce import EXPERIMENTS, Comparison, run_experiment
from swarmfield.result import Result
from swarmfield.scenario import load_scenario
from swarmfield.simulate import simulate

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Multi-UAV formation flight with artificial potential fields (DSA-AAPF).",
)
#: Tables are wider than 80 columns; keep them whole when the output is a pipe or a file.
console = Console(highlight=False, width=max(140, shutil.get_terminal_size().columns))

ScenarioArg = Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False)]
SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        help="Override a scenario value, key.path=value (YAML scalar or list). Repeatable.",
        show_default=False,
    ),
]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="Print only errors.")]


def _fail(err: SwarmfieldError) -> typer.Exit:
    typer.echo(f"error: {err}", err=True)
    return typer.Exit(2)


def _vec(values: list[float]) -> str:
    return "(" + ", ".join(f"{v:.5f}" for v in values) + ")"


def _print_summary(result: Result) -> None:
    s = result.summary()
    reform = s["reformation_time"]
    clearance = s["min_obstacle_clearance"]
    sep = s["min_uav_distance"]
    colour = "green" if s["reached"] else "red"
    console.print(
        f"[bold]{escape(s['scenario'])}[/]  planner {s['planner']}  controller "
        f"{s['controller']}  dt {s['dt']:g}"
    )
    console.print(
        f"[{colour}]{s['status']}[/]  t_end {s['t_end']:.6g} s  steps {s['steps']}  "
        f"({escape(s['message'])})"
    )
    console.print(
        f"leader final deviation {_vec(s['leader_final_deviation'])}  "
        f"max |V_i| {s['max_final_deviation']:.3g}"
    )
    console.print(
        f"min clearance {'-' if clearance is None else f'{clearance:.3g}'}  "
        f"min UAV distance {'-' if sep is None else f'{sep:.3g}'}  "
        f"collisions {s['collisions']}  "
        f"reformation {'-' if reform is None else f'{reform:.4g} s'}  "
        f"wall {s['wall_time_s']:.2f} s"
    )


@app.command()
def run(
    scenario: ScenarioArg,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Folder for summary.json, result.npz.")
    ] = None,
    planner: Annotated[
        str | None, typer.Option("--planner", "-p", help=f"Planner: {', '.join(PLANNERS)}.")
    ] = None,
    overrides: SetOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Simulate one scenario and print a summary."""
    sets = list(overrides or [])
    if planner is not None:
        sets.append(f"planner.name={planner}")
    try:
        sc = load_scenario(scenario, sets)
    except SwarmfieldError as err:
        raise _fail(err) from None
    result = simulate(sc)
    if out is not None:
        result.save(out)
    if not quiet:
        _print_summary(result)
        if out is not None:
            console.print(f"wrote {escape(str(out))}/ (summary.json, result.npz, scenario.yaml)")
    raise typer.Exit(0 if result.reached else 1)


@app.command()
def validate(scenario: ScenarioArg, overrides: SetOpt = None) -> None:
    """Check a scenario file without running it."""
    try:
        sc = load_scenario(scenario, list(overrides or []))
    except SwarmfieldError as err:
        raise _fail(err) from None
    console.print(
        f"{escape(str(scenario))}: ok ({sc.n} UAVs, {sc.dim}D, {sc.world.n_obstacles} obstacles, "
        f"planner {sc.planner.name})"
    )


@app.command()
def planners() -> None:
    """List the planners and the parameters each uses."""
    for name, cls in PLANNERS.items():
        doc = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        console.print(f"[bold]{name}[/]: {escape(doc)}\n  uses: {', '.join(cls.uses)}")


def _comparison_table(title: str, rows: list[Comparison]) -> Table:
    table = Table(title=title)
    for col in (
        "run",
        "dt",
        "status",
        "t_end",
        "paper",
        "ratio",
        "V_1(t_end)",
        "paper V_1",
        "collisions",
    ):
        table.add_column(col, justify="left" if col in ("run", "status") else "right", no_wrap=True)
    for r in rows:
        s = r.summary
        table.add_row(
            r.label,
            f"{s['dt']:g}",
            s["status"],
            f"{s['t_end']:.4g}",
            f"{r.paper.t_end:g}",
            f"{r.ratio:.2f}",
            _vec(s["leader_final_deviation"]),
            _vec(list(r.paper.deviation)),
            str(s["collisions"]),
        )
    return table


@app.command()
def reproduce(
    experiment: Annotated[str, typer.Argument(help=f"One of: {', '.join(EXPERIMENTS)}.")],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Save every run and comparison.json here.")
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Re-run one of the paper's experiments and compare with its published figures."""
    if experiment not in EXPERIMENTS:
        typer.echo(
            f"error: experiment: unknown {experiment!r}, expected one of {list(EXPERIMENTS)}",
            err=True,
        )
        raise typer.Exit(2)
    try:
        rows = run_experiment(experiment, out)
    except SwarmfieldError as err:
        raise _fail(err) from None
    if not quiet:
        console.print(_comparison_table(f"{experiment}: ours vs the paper", rows))
        if out is not None:
            console.print(f"wrote {escape(str(out))}/ ({len(rows)} runs, comparison.json)")
    raise typer.Exit(0 if all(r.summary["reached"] for r in rows) else 1)


def main() -> None:
    """Console-script entry point."""
    app()
