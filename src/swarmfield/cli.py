"""The ``swarmfield`` command: load -> simulate -> save, and the paper's experiments.

Exit codes: 0 the goal was reached (for ``reproduce``: every run of the paper's method reached
it; baselines trapped by design do not count against it), 1 a run ended otherwise, 2 bad input
(one line on stderr naming the field and the problem).
"""

from __future__ import annotations

import shutil
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TaskProgressColumn,
    TextColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text

from swarmfield.errors import SwarmfieldError
from swarmfield.planners import PLANNERS
from swarmfield.reproduce import EXPERIMENTS, Comparison, error_summary, run_experiment
from swarmfield.result import Result
from swarmfield.scenario import load_scenario
from swarmfield.simulate import simulate

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Multi-UAV formation flight with artificial potential fields (DSA-AAPF).",
)
#: Tables are wider than 80 columns; keep them whole (180 columns) when the output is a pipe.
console = Console(highlight=False, width=max(180, shutil.get_terminal_size().columns))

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


class Format(str, Enum):
    """Figure file formats."""

    png = "png"
    svg = "svg"


FormatOpt = Annotated[Format, typer.Option("--format", help="Figure format.")]


class _RateColumn(ProgressColumn):
    """Runs per second."""

    def render(self, task: Task) -> Text:
        return Text("" if task.speed is None else f"{task.speed:.2f} runs/s")


def _progress(label: str, quiet: bool, runs: bool = True) -> Progress:
    """A progress bar (runs done, rate, time left; or simulated time for one run), silent with
    --quiet or off a terminal."""
    counts = (MofNCompleteColumn(), _RateColumn()) if runs else (TaskProgressColumn(),)
    return Progress(
        TextColumn(label),
        BarColumn(),
        *counts,
        TimeRemainingColumn(),
        console=console,
        disable=quiet or not console.is_terminal,
    )


def _fail(err: SwarmfieldError) -> typer.Exit:
    typer.echo(f"error: {err}", err=True)
    return typer.Exit(2)


def _vec(values: list[float], digits: int = 5) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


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
    ratios = s["path_ratio"]
    if ratios is None:
        ratio = f"- ({s['path_ratio_note']})"
    else:
        worst = max(ratios)
        ratio = f"leader {ratios[0]:.3g}  worst {worst:.3g} (UAV {1 + ratios.index(worst)})"
    console.print(f"path ratio {ratio}  leader path {s['path_length'][0]:.4g}")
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
    plot: Annotated[
        bool, typer.Option("--plot", help="Also write the run's figures to --out.")
    ] = False,
    fmt: FormatOpt = Format.png,
    quiet: QuietOpt = False,
) -> None:
    """Simulate one scenario and print a summary."""
    sets = list(overrides or [])
    if planner is not None:
        sets.append(f"planner.name={planner}")
    if plot and out is None:
        typer.echo("error: --plot: give --out DIR for the figures", err=True)
        raise typer.Exit(2)
    try:
        sc = load_scenario(scenario, sets)
    except SwarmfieldError as err:
        raise _fail(err) from None
    with _progress(f"{sc.name} (simulated s)", quiet, runs=False) as bar:
        task = bar.add_task("sim", total=sc.sim.t_max)
        result = simulate(sc, progress=lambda t: bar.update(task, completed=t))
    written = []
    if out is not None:
        result.save(out)
        written = ["summary.json", "result.npz", "scenario.yaml"]
        if plot:
            from swarmfield.plot import save_run_figures

            written += [p.name for p in save_run_figures(result, out, fmt.value)]
    if not quiet:
        _print_summary(result)
        if out is not None:
            console.print(f"wrote {escape(str(out))}/ ({', '.join(written)})")
    raise typer.Exit(0 if result.reached else 1)


@app.command("plot")
def plot_run(
    run_dir: Annotated[Path, typer.Argument(help="A run folder written by run --out.")],
    fmt: FormatOpt = Format.png,
    quiet: QuietOpt = False,
) -> None:
    """Draw a saved run's trajectory, deviation and speed figures into its folder."""
    from swarmfield.plot import save_run_figures

    result = _load_run(run_dir)
    paths = save_run_figures(result, run_dir, fmt.value)
    if not quiet:
        console.print(f"wrote {escape(str(run_dir))}/ ({', '.join(p.name for p in paths)})")


@app.command()
def field(
    scenario: ScenarioArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Image file.")] = Path("field.png"),
    resolution: Annotated[int, typer.Option(min=20, max=1000, help="Grid points per side.")] = 200,
    overrides: SetOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Map the leader's potential, its force and the field's local minima (2D scenarios)."""
    try:
        sc = load_scenario(scenario, list(overrides or []))
    except SwarmfieldError as err:
        raise _fail(err) from None
    if sc.dim != 2:
        typer.echo(f"error: {scenario}: field maps are 2D; this scenario is {sc.dim}D", err=True)
        raise typer.Exit(2)
    import matplotlib.pyplot as plt

    from swarmfield.plot import field_map

    fig, handles = field_map(sc, resolution=resolution)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    if not quiet:
        minima = ", ".join(_vec(m.tolist()) for m in handles["minima"]) or "none"
        console.print(f"wrote {escape(str(out))} (local minima: {minima})")


@app.command()
def animate(
    run_dir: Annotated[Path, typer.Argument(help="A run folder written by run --out.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="run.gif or run.mp4")] = Path("run.gif"),
    fps: Annotated[int, typer.Option(min=1, max=120, help="Frames per second.")] = 20,
    speed: Annotated[
        float | None, typer.Option(min=1e-9, help="Simulated seconds per video second.")
    ] = None,
    trail: Annotated[float | None, typer.Option(min=0, help="Seconds of trail.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Replay a saved run as an animation."""
    from swarmfield.plot import animate as make_animation

    if out.suffix.lower() not in (".gif", ".mp4"):
        typer.echo(f"error: --out: {out.name}: expected a .gif or .mp4 file", err=True)
        raise typer.Exit(2)
    result = _load_run(run_dir)
    try:
        frames = make_animation(result, out, fps=fps, speed=speed, trail=trail)
    except ValueError as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(2) from None
    if not quiet:
        console.print(f"wrote {escape(str(out))} ({frames} frames at {fps} fps)")


def _load_run(run_dir: Path) -> Result:
    missing = [
        n for n in ("summary.json", "result.npz", "scenario.yaml") if not (run_dir / n).is_file()
    ]
    if missing:
        typer.echo(f"error: {run_dir}: not a run folder (missing {', '.join(missing)})", err=True)
        raise typer.Exit(2)
    try:
        return Result.load(run_dir)
    except SwarmfieldError as err:
        raise _fail(err) from None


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


def _pct(error: float | None) -> str:
    return "-" if error is None else f"{100 * error:+.1f} %"


def _signs(v: list[float]) -> str:
    return "".join("-" if x < 0 else "+" for x in v)


def _worst(s: dict) -> tuple[int, list[float]]:
    """The UAV farthest from its target at the end (1-based) and its deviation."""
    norms = [sum(x * x for x in v) for v in s["final_deviation"]]
    i = norms.index(max(norms))
    return i + 1, s["final_deviation"][i]


def _comparison_table(title: str, rows: list[Comparison]) -> Table:
    escape = not any(r.paper.deviation for r in rows)
    columns = ["run", "dt", "status", "t_end", "paper", "error"]
    if escape:
        columns += ["leader path", "leader ratio", "worst ratio", "escapes (failed)"]
    else:
        columns += ["t_end dt/10", "error dt/10", "worst V_i(t_end)", "paper V", "signs"]
    table = Table(title=title)
    for col in [*columns, "collisions"]:
        left = col in ("run", "status", "signs")
        table.add_column(col, justify="left" if left else "right", no_wrap=True)
    for r in rows:
        s = r.summary
        status = "escaped" if escape and s["reached"] else s["status"].replace("goal_", "")
        cells = [r.label, f"{s['dt']:g}", status, f"{s['t_end']:.4g}", f"{r.paper.t_end:g}"]
        cells += [_pct(r.error)]
        if escape:
            ratios = s["path_ratio"]
            cells += [f"{s['path_length'][0]:.2f}"]
            cells += ["-", "-"] if ratios is None else [f"{ratios[0]:.2f}", f"{max(ratios):.2f}"]
            cells += [f"{s['escapes']} ({s['escape_failures']})"]
        else:
            c = r.converged
            cells += ["-", "-"] if c is None else [f"{c['t_end']:.4g}", _pct(r.converged_error)]
            uav, worst = _worst(s)
            cells += [f"{_vec(worst, 4)} UAV {uav}", _vec(list(r.paper.deviation), 4)]
            cells += [f"{_signs(worst)} / {_signs(r.paper.deviation)}"]
        table.add_row(*cells, str(s["collisions"]))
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
    results: dict[str, Result] = {}
    with _progress(f"reproduce {experiment}", quiet) as progress:
        task = progress.add_task("runs", total=len(list(EXPERIMENTS[experiment]())))

        def done(row: Comparison, result: Result) -> None:
            if out is not None:
                from swarmfield.report import write_figures

                write_figures(result, out / row.label)
                results[row.label] = result
            progress.advance(task)

        try:
            rows = run_experiment(experiment, out, on_run=done)
        except SwarmfieldError as err:
            raise _fail(err) from None
    if out is not None:
        from swarmfield.report import side_by_side, write_report

        extra = []
        if experiment == "escape":
            from swarmfield.paper import ESCAPE

            for trap in ESCAPE:
                pair = {k: results[k] for k in (f"{trap}-apf", f"{trap}-dsa-aapf")}
                extra.append(side_by_side(pair, out / f"{trap}-apf-vs-dsa-aapf.png"))
        report = write_report(experiment, rows, out, extra)
    if not quiet:
        console.print(_comparison_table(f"{experiment}: ours vs the paper", rows))
        for line in error_summary(rows):
            console.print(line)
        unexpected = [r.label for r in rows if not r.as_expected]
        if unexpected:
            console.print(f"[red]did not reach the goal:[/] {', '.join(unexpected)}")
        if out is not None:
            console.print(
                f"wrote {escape(str(out))}/ ({len(rows)} runs with figures, comparison.json, "
                f"{report.name})"
            )
    raise typer.Exit(0 if all(r.as_expected for r in rows) else 1)


bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks on generated worlds.")
app.add_typer(bench_app, name="bench")


@bench_app.command("traps")
def bench_traps(
    planners: Annotated[
        str, typer.Option("--planners", help="Comma-separated planner names.")
    ] = "apf,sa-apf,dsa-aapf",
    count: Annotated[int, typer.Option("--n", min=1, help="How many trap worlds.")] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the world generator.")] = 0,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write runs.parquet (one row per run) here.")
    ] = None,
    uavs: Annotated[int, typer.Option("--uavs", min=1, max=5, help="UAVs per formation.")] = 5,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: cores).")
    ] = None,
    overrides: SetOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Run planners on seeded U-shaped trap worlds and tabulate how often each gets out."""
    from swarmfield.traps import bench_table, check_overrides, run_bench, write_runs

    names = [p.strip() for p in planners.split(",") if p.strip()]
    unknown = [p for p in names if p not in PLANNERS]
    if unknown or not names:
        typer.echo(
            f"error: --planners: unknown {unknown or 'empty list'}, expected names from "
            f"{list(PLANNERS)}",
            err=True,
        )
        raise typer.Exit(2)
    sets = list(overrides or [])
    try:
        check_overrides(sets, uavs)
    except SwarmfieldError as err:
        raise _fail(err) from None
    rows = []
    total = count * len(names)
    with _progress("trap runs", quiet) as progress:
        task = progress.add_task("runs", total=total)
        for row in run_bench(names, count, seed, n_uavs=uavs, jobs=jobs, sets=sets):
            rows.append(row)
            progress.advance(task)
    table = Table(title=f"{count} trap worlds, seed {seed}, {uavs} UAVs (median / p90)")
    for col in (
        "planner",
        "reached",
        "collisions",
        "t_end (s)",
        "leader path",
        "leader path ratio",
        "worst UAV's ratio",
    ):
        table.add_column(col, justify="left" if col == "planner" else "right", no_wrap=True)

    def fmt(*values: float | None) -> str:
        return " / ".join("-" if v is None else f"{v:.3g}" for v in values)

    for t in bench_table(rows):
        table.add_row(
            t["planner"],
            f"{t['reached']}/{t['runs']} ({100 * t['success_rate']:.1f} %)",
            str(t["collisions"]),
            fmt(t["t_end_median"], t["t_end_p90"]),
            fmt(t["path_median"], t["path_p90"]),
            fmt(t["ratio_median"], t["ratio_p90"]),
            fmt(t["worst_ratio_median"]),
        )
    if not quiet:
        console.print(table)
        for name in names:
            failed = [r["index"] for r in rows if r["planner"] == name and not r["reached"]]
            if failed:
                shown = ", ".join(map(str, failed[:40])) + (" ..." if len(failed) > 40 else "")
                console.print(
                    f"{name} did not reach the goal in worlds {shown} "
                    f"(swarmfield bench world {seed} INDEX writes one as a scenario)"
                )
    if out is not None:
        path = write_runs(rows, out)
        if not quiet:
            console.print(f"wrote {escape(str(path))} ({len(rows)} rows)")


@bench_app.command("world")
def bench_world(
    seed: Annotated[int, typer.Argument(help="Generator seed.")],
    index: Annotated[int, typer.Argument(min=0, help="World number.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Scenario file to write.")] = Path(
        "trap.yaml"
    ),
    uavs: Annotated[int, typer.Option("--uavs", min=1, max=5, help="UAVs per formation.")] = 5,
) -> None:
    """Write generated trap world INDEX of SEED as a scenario file."""
    import yaml

    from swarmfield.traps import trap_world

    spec, data = trap_world(seed, index, uavs)
    out.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    console.print(f"wrote {escape(str(out))} ({spec.construction} U opening {spec.opening})")


def main() -> None:
    """Console-script entry point."""
    app()
