"""The sweep commands: sweep, sweep-table, sweep-plot."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape

from swarmfield.cli.app import (
    FileForceOpt,
    ForceOpt,
    JobsOpt,
    QuietOpt,
    WideOpt,
    choice,
    command,
    console,
    names_option,
    plural,
    print_table,
    progress_bar,
    runs_table,
)
from swarmfield.errors import OptionError
from swarmfield.io.folders import check_file

if TYPE_CHECKING:
    import pyarrow as pa

FolderArg = Annotated[
    Path, typer.Argument(help="A sweep folder.", metavar="FOLDER", show_default=False)
]


class Executor(str, Enum):
    """Where a sweep's runs go."""

    local = "local"
    dask = "dask"


@command()
def sweep(
    spec: Annotated[
        Path,
        typer.Argument(
            help="Sweep file, or a shipped sweep: traps, table2, forest-density.",
            metavar="SWEEP",
            show_default=False,
        ),
    ],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Sweep folder (runs.parquet/, sweep.yaml).")
    ],
    resume: Annotated[
        bool, typer.Option("--resume", help="Finish the sweep in --out: run only its missing runs.")
    ] = False,
    executor: Annotated[
        Executor, typer.Option("--executor", help="local: worker processes; dask: a Dask cluster.")
    ] = Executor.local,
    jobs: JobsOpt = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Address of a running Dask scheduler, tcp://HOST:PORT."),
    ] = None,
    by: Annotated[
        str, typer.Option("--by", help="Columns the summary table groups by, comma-separated.")
    ] = "planner",
    force: ForceOpt = False,
    wide: WideOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Run every combination a sweep file names, one row per run in OUT/runs.parquet.

    Finished batches are kept as they come: Ctrl-C (or a crash) loses only the runs in flight,
    and --resume runs only the missing ones.
    """
    from swarmfield.studies import sweep as sweeps

    study = sweeps.load_sweep(spec)
    columns = [*sweeps.RUN_COLUMNS, *study.parameters, *sweeps.FIGURE_TYPES]
    groups = tuple(names_option("--by", by, columns))
    if scheduler is not None and executor is not Executor.dask:
        raise OptionError("--scheduler: needs --executor dask")
    total = sweeps.count_runs(study)
    state = sweeps.Progress(total=total, done=0, skipped=0)
    with progress_bar(f"sweep {escape(study.spec.name)}", quiet) as bar:
        task = bar.add_task("runs", total=total)

        def advance(now: sweeps.Progress) -> None:
            nonlocal state
            if now.done == now.skipped:  # the start: rate and time left count from here
                bar.reset(task, total=total, completed=now.done)
            else:
                bar.update(task, completed=now.done)
            state = now

        try:
            state = sweeps.run_sweep(
                study,
                out,
                resume=resume,
                force=force,
                executor=executor.value,
                jobs=jobs,
                scheduler=scheduler,
                progress=advance,
            )
        except KeyboardInterrupt:
            typer.echo(
                f"interrupted after {state.done} of {total} runs; finished runs are kept in "
                f"{out}; finish with: swarmfield sweep {spec} --out {out} --resume",
                err=True,
            )
            raise typer.Exit(130) from None
    if not quiet:
        _sweep_summary(out, groups, f"{study.spec.name}: {plural(total, 'run')}", wide)
        kept = f", {state.skipped} kept from before" if state.skipped else ""
        console.print(f"wrote {escape(str(out / sweeps.RUNS))} ({plural(total, 'row')}{kept})")


def _sweep_summary(out: Path, by: tuple[str, ...], title: str, wide: bool) -> None:
    from swarmfield.studies.rows import bench_table
    from swarmfield.studies.sweep import read_runs

    rows = read_runs(out).to_pylist()
    for column in by if rows else ():
        choice("--by", column, list(rows[0]), "column")
    table = runs_table(f"{escape(title)} (median / p90)", bench_table(rows, by), by, wide)
    print_table(table)


@command("sweep-table")
def sweep_table(
    folder: FolderArg,
    by: Annotated[
        str, typer.Option("--by", help="Columns to group by, comma-separated.")
    ] = "planner",
    wide: WideOpt = False,
) -> None:
    """Summarise a sweep folder's runs grouped by any columns (finished or not)."""
    from swarmfield.studies.sweep import read_runs

    rows = read_runs(folder).num_rows
    groups = tuple(p.strip() for p in by.split(",") if p.strip())
    _sweep_summary(folder, groups, plural(rows, "run"), wide)


def _plot_columns(table: pa.Table, axes: dict[str, str | None], metric: str, by: str) -> None:
    """Refuse a column ``sweep-plot`` cannot draw, with a did-you-mean hint (``--metric``:
    success or a numeric column), and say in one line where the figure will mislead: a text
    column on an axis, heat maps mostly empty."""
    import pyarrow as pa

    from swarmfield.plot.sweep import check_columns

    check_columns(table, {**axes, "--by": by}, metric)
    for option, column in axes.items():
        if column is not None and pa.types.is_string(table[column].type):
            typer.echo(
                f"warning: {option} {column} is a text column: its values are spaced evenly, in "
                "the order they first appear",
                err=True,
            )
    x, y = axes.values()
    if y is not None:
        cells = set(zip(*(map(str, table[c].to_pylist()) for c in (by, x, y)), strict=True))
        per_map = len({c[1] for c in cells}) * len({c[2] for c in cells})
        total = per_map * len({c[0] for c in cells})
        if 2 * len(cells) <= total:
            typer.echo(
                f"warning: {total - len(cells)} of {plural(total, 'heat-map cell')} hold no run "
                f"({y} and {x} do not vary independently for each {by})",
                err=True,
            )


@command("sweep-plot")
def sweep_plot(
    folder: FolderArg,
    x: Annotated[str, typer.Option("--x", help="Column along the x axis (a swept parameter).")],
    y: Annotated[
        str | None, typer.Option("--y", help="A second column: draws heat maps instead.")
    ] = None,
    metric: Annotated[
        str,
        typer.Option(
            "--metric",
            help="success (rate, 95 % Wilson interval) or a numeric column (median and "
            "quartiles over the runs that reached the goal), e.g. t_end, leader_path_ratio.",
        ),
    ] = "success",
    by: Annotated[
        str, typer.Option("--by", help="One line (or heat map) per value of this column.")
    ] = "planner",
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", help="Figure file.", show_default="FOLDER/sweep-METRIC-X(-Y).png"
        ),
    ] = None,
    force: FileForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Draw success or a figure of a sweep against one parameter (lines) or two (heat maps)."""
    from swarmfield.studies.sweep import read_runs

    name = f"sweep-{metric}-{x}" + (f"-{y}" if y else "") + ".png"
    target = folder / name.replace("/", "_") if out is None else out
    check_file(target, "--out", (".png", ".svg", ".pdf"), force)
    table = read_runs(folder)
    _plot_columns(table, {"--x": x, "--y": y}, metric, by)
    from swarmfield.plot import save_figure
    from swarmfield.plot.sweep import sweep_figure

    fig = sweep_figure(table, x, y, metric, by)
    save_figure(fig, target, dpi=110)
    if not quiet:
        console.print(f"wrote {escape(str(target))}")
