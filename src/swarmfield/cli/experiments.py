"""The commands that fly many runs: reproduce (the paper's experiments), bench traps, bench
world, compare."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from swarmfield.cli.app import (
    FileForceOpt,
    ForceOpt,
    JobsOpt,
    QuietOpt,
    SetOpt,
    WideOpt,
    app,
    choice,
    command,
    console,
    fit_table,
    names_option,
    plural,
    print_table,
    progress_bar,
    runs_table,
    vec,
)
from swarmfield.errors import OptionError
from swarmfield.io.folders import check_file, check_target, staged

if TYPE_CHECKING:
    from swarmfield.results.result import Result
    from swarmfield.studies.reproduce import Comparison

#: The names of [`swarmfield.studies.reproduce.EXPERIMENTS`][], for the help of ``reproduce``
#: (the experiments' module loads the engine, which no command's help needs; the tests check
#: the names against it).
EXPERIMENT_NAMES = ("table2", "complex", "escape")


def _pct(error: float | None) -> str:
    return "-" if error is None else f"{100 * error:+.1f} %"


def _signs(v: list[float]) -> str:
    return "".join("-" if x < 0 else "+" for x in v)


def _worst(s: dict) -> tuple[int, list[float]]:
    """The UAV farthest from its target at the end (1-based) and its deviation."""
    norms = [sum(x * x for x in v) for v in s["final_deviation"]]
    i = norms.index(max(norms))
    return i + 1, s["final_deviation"][i]


def _comparison_table(title: str, rows: list[Comparison], wide: bool) -> Table:
    """Each run beside the paper's figures; in a narrow terminal the step-size check, the
    path lengths and the deviation vectors are left out ([`fit_table`][])."""
    escape = not any(r.paper.deviation for r in rows)
    header = ["run", "dt", "status", "t_end", "paper", "error"]
    if escape:
        header += ["leader\npath", "leader\nratio", "worst\nratio", "escapes\n(failed)"]
        optional = ["dt", "leader\npath", "leader\nratio"]
    else:
        header += ["t_end\ndt/10", "error\ndt/10", "worst V_i(t_end)", "paper V", "signs"]
        optional = ["dt", "t_end\ndt/10", "error\ndt/10", "worst V_i(t_end)", "paper V"]
    cells = []
    for r in rows:
        s = r.summary
        status = "escaped" if escape and s["reached"] else s["status"].replace("goal_", "")
        row = [r.label, f"{s['dt']:g}", status, f"{s['t_end']:.4g}", f"{r.paper.t_end:g}"]
        row += [_pct(r.error)]
        if escape:
            ratios = s["path_ratio"]
            row += [f"{s['path_length'][0]:.2f}"]
            row += ["-", "-"] if ratios is None else [f"{ratios[0]:.2f}", f"{max(ratios):.2f}"]
            row += [f"{s['escapes']} ({s['escape_failures']})"]
        else:
            c = r.converged
            row += ["-", "-"] if c is None else [f"{c['t_end']:.4g}", _pct(r.converged_error)]
            uav, worst = _worst(s)
            row += [f"{vec(worst, 4)} UAV {uav}", vec(list(r.paper.deviation), 4)]
            row += [f"{_signs(worst)} / {_signs(r.paper.deviation)}"]
        cells.append([*row, str(s["collisions"])])
    left = ("run", "status", "signs")
    return fit_table(title, [*header, "collisions"], cells, left=left, optional=optional, wide=wide)


@command()
def reproduce(
    experiment: Annotated[
        str,
        typer.Argument(
            help=f"One of: {', '.join(EXPERIMENT_NAMES)}.", metavar="EXPERIMENT", show_default=False
        ),
    ],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Save every run and comparison.json here.")
    ] = None,
    force: ForceOpt = False,
    wide: WideOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Re-run one of the paper's experiments and compare with its published figures."""
    from swarmfield.studies.reproduce import EXPERIMENTS, error_summary, run_experiment

    choice("experiment", experiment, EXPERIMENTS)
    if out is not None:
        check_target(out, force)
    results: dict[str, Result] = {}
    folder_context = (
        contextlib.nullcontext(None)
        if out is None
        else staged(out, force, {"kind": "reproduce", "experiment": experiment})
    )
    with folder_context as folder, progress_bar(f"reproduce {experiment}", quiet) as progress:
        task = progress.add_task("runs", total=len(list(EXPERIMENTS[experiment]())))

        def done(row: Comparison, result: Result) -> None:
            results[row.label] = result
            progress.advance(task)

        rows = run_experiment(experiment, folder, on_run=done)
        if folder is not None:
            from swarmfield.studies.report import side_by_side, write_all_figures, write_report

            write_all_figures({folder / label: r for label, r in results.items()})

            extra = []
            if experiment == "escape":
                from swarmfield.studies.paper import ESCAPE

                for trap in ESCAPE:
                    pair = {k: results[k] for k in (f"{trap}-apf", f"{trap}-dsa-aapf")}
                    extra.append(side_by_side(pair, folder / f"{trap}-apf-vs-dsa-aapf.png"))
            report = write_report(experiment, rows, folder, extra)
    if not quiet:
        print_table(_comparison_table(f"{experiment}: ours vs the paper", rows, wide))
        for line in error_summary(rows):
            console.print(line)
        unexpected = [r.label for r in rows if not r.as_expected]
        if unexpected:
            console.print(f"[red]did not reach the goal:[/] {', '.join(unexpected)}")
        if out is not None:
            console.print(
                f"wrote {escape(str(out))}/ ({plural(len(rows), 'run')} with figures, "
                f"comparison.json, {report.name})"
            )
    raise typer.Exit(0 if all(r.as_expected for r in rows) else 1)


bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks on generated worlds.")
#: The benchmark's table of runs inside its --out folder.
RUNS = "runs.parquet"
app.add_typer(bench_app, name="bench")


@command("traps", group=bench_app)
def bench_traps(
    planners: Annotated[
        str, typer.Option("--planners", help="Comma-separated planner names.")
    ] = "apf,sa-apf,dsa-aapf",
    count: Annotated[int, typer.Option("--n", min=1, help="How many trap worlds.")] = 200,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the world generator.")] = 0,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Folder for runs.parquet (one row per run)."),
    ] = None,
    uavs: Annotated[int, typer.Option("--uavs", min=1, max=5, help="UAVs per formation.")] = 5,
    jobs: JobsOpt = None,
    overrides: SetOpt = None,
    force: ForceOpt = False,
    wide: WideOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Run planners on seeded U-shaped trap worlds and tabulate how often each gets out.

    Ctrl-C stops the batch within a second and keeps every finished run (in --out).
    """
    from swarmfield.method.planners import PLANNERS
    from swarmfield.studies.rows import bench_table
    from swarmfield.studies.traps import check_overrides, run_bench

    names = names_option("--planners", planners, PLANNERS)
    sets = list(overrides or [])
    check_overrides(sets, uavs)
    if out is not None:
        check_target(out, force)
    total = count * len(names)
    marker = {"kind": "bench", "planners": names, "worlds": count, "seed": seed}
    batch = run_bench(names, count, seed, n_uavs=uavs, jobs=jobs, sets=sets)
    rows, interrupted = _collect(batch, total, "trap runs", out, force, marker, quiet)
    done = f"interrupted: {len(rows)} of {total} runs, " if interrupted else ""
    title = (
        f"{done}{plural(count, 'trap world')}, seed {seed}, {plural(uavs, 'UAV')} (median / p90)"
    )
    table = runs_table(title, bench_table(rows), ("planner",), wide)
    if not quiet:
        print_table(table)
        for name in names:
            refusals = [r for r in rows if r["planner"] == name and r["status"] == "refused"]
            if refusals:
                mine = sum(r["planner"] == name for r in rows)
                console.print(
                    f"{name} cannot fly {len(refusals)} of {plural(mine, 'world')}, e.g. "
                    f"{escape(refusals[0]['refused'])}"
                )
            failed = [
                r["index"]
                for r in rows
                if r["planner"] == name and not r["reached"] and r["status"] != "refused"
            ]
            if failed:
                shown = ", ".join(map(str, failed[:40])) + (" ..." if len(failed) > 40 else "")
                console.print(
                    f"{name} did not reach the goal in worlds {shown} "
                    f"(swarmfield bench world {seed} INDEX writes one as a scenario)"
                )
    _finish(out, rows, total, interrupted, quiet)


def _collect(
    batch: Iterator[dict[str, Any]],
    total: int,
    label: str,
    out: Path | None,
    force: bool,
    marker: dict[str, Any],
    quiet: bool,
    extra: Callable[[Path, list[dict[str, Any]]], None] | None = None,
) -> tuple[list[dict[str, Any]], bool]:
    """Rows of a batch of runs with a progress bar, written as they come to ``out/runs.parquet``
    (a staged folder: complete or absent); Ctrl-C stops it and keeps the finished rows.
    ``extra(folder, rows)`` adds files to a finished batch's folder before it is published.
    Returns the rows and whether the batch was interrupted."""
    from swarmfield.studies.rows import RunsWriter

    rows: list[dict[str, Any]] = []
    interrupted = False
    folder_context = contextlib.nullcontext(None) if out is None else staged(out, force, marker)
    with folder_context as folder:
        writer = contextlib.nullcontext(None) if folder is None else RunsWriter(folder / RUNS)
        with (
            writer as runs_file,
            progress_bar(label, quiet) as progress,
            contextlib.closing(batch),
        ):
            task = progress.add_task("runs", total=total)
            try:
                for row in batch:
                    rows.append(row)
                    if runs_file is not None:
                        runs_file.add(row)
                    progress.advance(task)
            except KeyboardInterrupt:
                if not rows:
                    raise
                interrupted = True
        if folder is not None and extra is not None and not interrupted:
            extra(folder, rows)
        marker.update(complete=not interrupted, runs=len(rows))
    return rows, interrupted


def _finish(
    out: Path | None, rows: list[dict[str, Any]], total: int, interrupted: bool, quiet: bool
) -> None:
    """Say where the rows went; an interrupted batch exits 130, and one where every run was
    refused (nothing flown) exits 2."""
    if out is not None and (interrupted or not quiet):
        console.print(f"wrote {escape(str(out / RUNS))} ({plural(len(rows), 'row')})")
    if interrupted:
        kept = "kept in --out" if out is not None else "not saved (no --out)"
        typer.echo(f"interrupted after {len(rows)} of {total} runs; finished rows {kept}", err=True)
        raise typer.Exit(130)
    if all(r["status"] == "refused" for r in rows):
        raise OptionError(f"nothing was flown: all {plural(len(rows), 'run')} were refused")


@command("compare")
def compare(
    traps: Annotated[
        int, typer.Option("--traps", min=0, help="How many generated trap worlds.")
    ] = 20,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the trap worlds.")] = 0,
    variants: Annotated[
        str | None,
        typer.Option("--variants", help="Comma-separated variants (default: all)."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Folder for runs.parquet and table.md."),
    ] = None,
    jobs: JobsOpt = None,
    force: ForceOpt = False,
    wide: WideOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Fly every planner on the same shipped and generated worlds, side by side.

    The variants are apf, aapf, dsa-aapf (with and without separation, and under the cruise
    controller) and orca, all with the safety filter and guidance (the traps without guidance);
    the worlds an open field, a crossing, a moving obstacle and generated traps.

    Ctrl-C stops the batch within a second and keeps every finished run (in --out).
    """
    from swarmfield.studies.compare import SHIPPED, VARIANTS, markdown_table, run_compare
    from swarmfield.studies.rows import bench_table

    names = names_option(
        "--variants", ",".join(VARIANTS) if variants is None else variants, VARIANTS
    )
    if out is not None:
        check_target(out, force)
    total = (len(SHIPPED) + traps) * len(names)
    marker = {"kind": "compare", "variants": names, "traps": traps, "seed": seed}
    by = ("world", "variant")

    def table_md(folder: Path, rows: list[dict[str, Any]]) -> None:
        (folder / "table.md").write_text(markdown_table(bench_table(rows, by)), encoding="utf-8")

    batch = run_compare(traps, seed, jobs, names)
    rows, interrupted = _collect(
        batch, total, "comparison runs", out, force, marker, quiet, table_md
    )
    done = f"interrupted: {len(rows)} of {total} runs; " if interrupted else ""
    title = f"{done}shipped worlds and {plural(traps, 'trap world')} of seed {seed} (median / p90)"
    if not quiet:
        print_table(runs_table(title, bench_table(rows, by), by, wide))
    _finish(out, rows, total, interrupted, quiet)


@command("world", group=bench_app)
def bench_world(
    seed: Annotated[int, typer.Argument(min=0, help="Generator seed.", metavar="SEED")],
    index: Annotated[int, typer.Argument(min=0, help="World number.", metavar="INDEX")],
    family: Annotated[
        str, typer.Option("--family", help="World family (see the user guide's world families).")
    ] = "traps",
    params: Annotated[
        list[str] | None,
        typer.Option(
            "--param",
            metavar="KEY=VALUE",
            help="A family parameter, key=value (e.g. density=2). Repeatable.",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="Scenario file.",
            show_default="trap.yaml for traps, else FAMILY.yaml",
        ),
    ] = None,
    uavs: Annotated[
        int | None, typer.Option("--uavs", min=1, max=100, help="UAVs per formation.")
    ] = None,
    force: FileForceOpt = False,
) -> None:
    """Write world INDEX of SEED of a world family as a scenario file."""
    from swarmfield.io.folders import write_file
    from swarmfield.io.yamlio import dump_yaml
    from swarmfield.model.scenario import parse_assignments
    from swarmfield.studies.worlds import FAMILIES, generate

    choice("--family", family, FAMILIES)
    target = Path(f"{'trap' if family == 'traps' else family}.yaml") if out is None else out
    check_file(target, "--out", (".yaml", ".yml"), force)
    values: dict[str, Any] = dict(parse_assignments(params or [], "--param", "key=value"))
    if uavs is not None:
        values["uavs"] = uavs
    data = generate(family, seed, index, values)
    write_file(target, dump_yaml(data).encode())
    console.print(f"wrote {escape(str(target))} ({escape(data['description'])})")
