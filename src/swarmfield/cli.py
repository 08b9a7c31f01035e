"""The ``swarmfield`` command: load -> simulate -> save, and the paper's experiments.

Exit codes: 0 the goal was reached (for ``reproduce``: every run of the paper's method reached
it; baselines trapped by design do not count against it), 1 a run ended otherwise, 2 a user
mistake (one line on stderr naming the field, file or option and the problem, found before any
simulation starts where it can be), 3 an internal error (one line; ``--debug`` or
``SWARMFIELD_DEBUG=1`` shows the traceback), 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os
import shutil
import sys
from collections.abc import Callable, Collection, Iterator
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
import typer.core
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
from typer._click.exceptions import ClickException, NoArgsIsHelpError  # typer's own click

from swarmfield.errors import OptionError, SwarmfieldError
from swarmfield.outdir import check_file, check_target, staged
from swarmfield.planners import PLANNERS
from swarmfield.reproduce import EXPERIMENTS, Comparison, error_summary, run_experiment
from swarmfield.result import Result
from swarmfield.scenario import load_scenario
from swarmfield.simulate import simulate

#: What Ctrl-C prints outside a batch (a batch says what it kept).
INTERRUPTED = "interrupted: nothing was written"


class _OneLineErrors(typer.core.TyperGroup):
    """The command group: a usage error (unknown option, value out of range, missing
    argument) is one ``error:`` line and exit 2, like every other user mistake."""

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kwargs)
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
        except NoArgsIsHelpError as err:
            err.show()
            sys.exit(2)
        except ClickException as err:
            where = f" (see '{err.ctx.command_path} --help')" if getattr(err, "ctx", None) else ""
            message = " ".join(err.format_message().split())
            typer.echo(f"error: {message}{where}", err=True)
            sys.exit(err.exit_code)
        except typer.Abort:
            typer.echo(INTERRUPTED, err=True)
            sys.exit(130)
        sys.exit(code if isinstance(code, int) else 0)


_shown_type = typer.core.TyperOption.display_type_rich


def _flag_type(self: typer.core.TyperOption, ctx: Any) -> str | None:
    """A flag takes no value, so its help shows no type (typer shows ``<bool>``)."""
    return None if self.is_flag else _shown_type(self, ctx)


typer.core.TyperOption.display_type_rich = _flag_type  # type: ignore[method-assign]

app = typer.Typer(
    cls=_OneLineErrors,
    no_args_is_help=True,
    pretty_exceptions_show_locals=False,
    help="Multi-UAV formation flight with artificial potential fields (DSA-AAPF).",
)
#: Environment variable that, set to 1, lets an internal error's traceback through.
DEBUG_ENV = "SWARMFIELD_DEBUG"
_state = {"debug": False}
#: Errors of the terminal or pipe the command prints to (not bugs, not the user's input).
_OUTPUT_ERRNOS = (errno.ENOSPC, errno.EIO, errno.EDQUOT)
Command = TypeVar("Command", bound=Callable[..., Any])


def _show_version(value: bool) -> None:
    if value:
        from swarmfield import __version__

        typer.echo(f"swarmfield {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    debug: Annotated[
        bool, typer.Option("--debug", help=f"Show internal errors' tracebacks ({DEBUG_ENV}=1).")
    ] = False,
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_show_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Multi-UAV formation flight with artificial potential fields (DSA-AAPF)."""
    _state["debug"] = debug or os.environ.get(DEBUG_ENV, "") == "1"


def _guarded(command: Command) -> Command:
    """The one error path of every command: a :class:`SwarmfieldError` is one line and exit 2,
    Ctrl-C one line and exit 130, anything else one line saying it is a bug and exit 3."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except (typer.Exit, typer.Abort, ClickException):
            raise
        except SwarmfieldError as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            typer.echo(INTERRUPTED, err=True)
            raise typer.Exit(130) from None
        except BrokenPipeError:
            _reader_gone()
        except Exception as err:
            if isinstance(err, OSError) and err.errno in _OUTPUT_ERRNOS:
                typer.echo(f"error: cannot write the output ({err.strerror})", err=True)
                raise typer.Exit(2) from None
            if _state["debug"]:
                raise
            text = " ".join(str(err).split())[:200]
            typer.echo(
                f"internal error (a bug in swarmfield): {type(err).__name__}: {text}; rerun with "
                f"--debug (or {DEBUG_ENV}=1) for the traceback and report it",
                err=True,
            )
            raise typer.Exit(3) from None

    return wrapper  # type: ignore[return-value]


def _command(*names: str, group: typer.Typer = app) -> Callable[[Command], Command]:
    """Register a guarded command."""

    def register(command: Command) -> Command:
        return group.command(*names)(_guarded(command))

    return register


def _reader_gone() -> None:
    """The reader of standard output went away (``swarmfield planners | head -1``): stop
    quietly with 141, the shell's code for SIGPIPE (1 would mean a run missed its goal)."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    raise SystemExit(141)


class _Console(Console):
    def on_broken_pipe(self) -> None:
        _reader_gone()


#: Tables are wider than 80 columns; keep them whole (180 columns) when the output is a pipe.
console = _Console(highlight=False, width=max(180, shutil.get_terminal_size().columns))

ScenarioArg = Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False)]
RunDirArg = Annotated[Path, typer.Argument(help="A run folder written by run --out.")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY.PATH=VALUE",
        help="Override a scenario value, key.path=value (YAML scalar or list). Repeatable.",
        show_default=False,
    ),
]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="Print only errors.")]
ForceOpt = Annotated[
    bool, typer.Option("--force", "-f", help="Replace an earlier result at --out (wholly).")
]


class Executor(str, Enum):
    """Where a sweep's runs go."""

    local = "local"
    dask = "dask"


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
        f"wall {s['wall_time_s']:.2f} s ({s['engine']})"
    )


@_command()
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
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Simulate one scenario and print a summary."""
    sets = list(overrides or [])
    if planner is not None:
        sets.append(f"planner.name={planner}")
    if plot and out is None:
        raise OptionError("--plot: give --out DIR for the figures")
    sc = load_scenario(scenario, sets)
    if out is not None:
        check_target(out, force)
    from swarmfield import compiled  # imports numba, which only a run needs

    if not quiet and compiled.chosen(sc) and not compiled.cached():
        console.print("compiling the engine (once after an install or upgrade; a few minutes)")
    with _progress(f"{sc.name} (simulated s)", quiet, runs=False) as bar:
        task = bar.add_task("sim", total=sc.sim.t_max)
        result = simulate(sc, progress=lambda t: bar.update(task, completed=t))
    written = []
    if out is not None:
        with staged(out, force, {"kind": "run"}) as stage:
            result.write(stage)
            written = ["summary.json", "result.npz", "scenario.yaml"]
            if plot:
                from swarmfield.plot import save_run_figures

                written += [p.name for p in save_run_figures(result, stage, fmt.value)]
    if not quiet:
        _print_summary(result)
        if out is not None:
            console.print(f"wrote {escape(str(out))}/ ({', '.join(written)})")
    raise typer.Exit(0 if result.reached else 1)


@_command("plot")
def plot_run(
    run_dir: RunDirArg,
    fmt: FormatOpt = Format.png,
    quiet: QuietOpt = False,
) -> None:
    """Draw a saved run's trajectory, deviation and speed figures into its folder."""
    from swarmfield.plot import save_run_figures

    result = Result.load(run_dir)
    paths = save_run_figures(result, run_dir, fmt.value)
    if not quiet:
        console.print(f"wrote {escape(str(run_dir))}/ ({', '.join(p.name for p in paths)})")


@_command()
def field(
    scenario: ScenarioArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Image file (.png, .svg, .pdf).")] = Path(
        "field.png"
    ),
    resolution: Annotated[int, typer.Option(min=20, max=1000, help="Grid points per side.")] = 200,
    overrides: SetOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Map the leader's potential, its force and the field's local minima (2D scenarios)."""
    check_file(out, "--out", (".png", ".svg", ".pdf"))
    sc = load_scenario(scenario, list(overrides or []))
    if sc.dim != 2:
        raise OptionError(f"{scenario}: field maps are 2D; this scenario is {sc.dim}D")
    if sc.planner.name == "orca":
        raise OptionError(
            f"{scenario}: planner orca has no potential field to map; map it with "
            "--set planner.name=dsa-aapf (or any field planner)"
        )
    from swarmfield.plot import field_map, save_figure

    fig, handles = field_map(sc, resolution=resolution)
    save_figure(fig, out, dpi=110)
    if not quiet:
        minima = ", ".join(_vec(m.tolist()) for m in handles["minima"]) or "none"
        console.print(f"wrote {escape(str(out))} (local minima: {minima})")


def _from_run_folder(
    run_dir: Path, out: Path | None, default: str, suffixes: tuple[str, ...]
) -> tuple[Path, Result]:
    """A command's output file (``--out``, or ``default`` inside the run folder), checked
    before the run folder it reads is loaded."""
    target = run_dir / default if out is None else out
    check_file(target, "--out", suffixes)
    return target, Result.load(run_dir)


@_command()
def animate(
    run_dir: RunDirArg,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="A .gif or .mp4 file.", show_default="RUN_DIR/run.gif"),
    ] = None,
    fps: Annotated[int, typer.Option(min=1, max=120, help="Frames per second.")] = 20,
    speed: Annotated[
        float | None, typer.Option(min=1e-9, help="Simulated seconds per video second.")
    ] = None,
    trail: Annotated[float | None, typer.Option(min=0, help="Seconds of trail.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Replay a saved run as an animation."""
    from swarmfield.plot import animate as make_animation

    out, result = _from_run_folder(run_dir, out, "run.gif", (".gif", ".mp4"))
    frames = make_animation(result, out, fps=fps, speed=speed, trail=trail)
    if not quiet:
        console.print(f"wrote {escape(str(out))} ({frames} frames at {fps} fps)")


@_command()
def view(
    run_dir: RunDirArg,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="HTML file.", show_default="RUN_DIR/replay.html"),
    ] = None,
    frames: Annotated[
        int, typer.Option("--frames", min=2, max=2000, help="Most frames on the time slider.")
    ] = 200,
    quiet: QuietOpt = False,
) -> None:
    """Write an interactive replay of a saved run: one HTML file that opens in any browser."""
    from swarmfield.replay import write_replay

    out, result = _from_run_folder(run_dir, out, "replay.html", (".html", ".htm"))
    write_replay(result, out, frames)
    if not quiet:
        size = out.stat().st_size / 1e6
        console.print(f"wrote {escape(str(out))} ({size:.1f} MB; open it in a browser)")


class MissionFormat(str, Enum):
    """Mission file formats (:mod:`swarmfield.missions`)."""

    csv = "csv"
    qgc_plan = "qgc-plan"
    qgc_wpl = "qgc-wpl"


@_command()
def export(
    run_dir: RunDirArg,
    origin: Annotated[
        str,
        typer.Option(
            "--origin",
            metavar="LAT,LON,ALT",
            help="Where the scenario's origin is: degrees, degrees, metres (WGS84 ellipsoid).",
        ),
    ],
    fmt: Annotated[
        MissionFormat, typer.Option("--format", help="csv, QGroundControl .plan or QGC WPL 110.")
    ] = MissionFormat.qgc_plan,
    spacing: Annotated[
        float | None,
        typer.Option("--spacing", help="Waypoints every METRES along each path (else RDP)."),
    ] = None,
    tolerance: Annotated[
        float | None,
        typer.Option(
            "--tolerance", help="RDP thinning: no dropped point farther than METRES [0.1]."
        ),
    ] = None,
    scale: Annotated[
        float, typer.Option("--scale", help="Metres per scenario unit of length.")
    ] = 1.0,
    altitude: Annotated[
        float | None,
        typer.Option(
            "--altitude", help="Metres above the origin: 2D flight level [10], 3D lift [0]."
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="Folder for the files.",
            show_default="RUN_DIR/missions-FORMAT",
        ),
    ] = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Write a saved run's paths as waypoint missions (one per UAV) for a ground station."""
    from swarmfield.missions import Origin, mission_files, waypoints

    where = Origin.parse(origin)
    target = run_dir / f"missions-{fmt.value}" if out is None else out
    check_target(target, force)
    result = Result.load(run_dir)
    missions = waypoints(result, where, tolerance, spacing, scale, altitude)
    files = mission_files(result, missions, fmt.value, scale)
    with staged(target, force, {"kind": "missions", "format": fmt.value}) as stage:
        for name, text in files.items():
            (stage / name).write_text(text, encoding="utf-8")
    if not quiet:
        counts = ", ".join(str(len(m.t)) for m in missions)
        console.print(
            f"wrote {escape(str(target))}/ ({len(files)} {fmt.value} files; waypoints per UAV: "
            f"{counts})"
        )


@_command()
def validate(scenario: ScenarioArg, overrides: SetOpt = None) -> None:
    """Check a scenario file without running it."""
    sc = load_scenario(scenario, list(overrides or []))
    console.print(
        f"{escape(str(scenario))}: ok ({sc.n} UAVs, {sc.dim}D, {sc.world.n_obstacles} obstacles, "
        f"planner {sc.planner.name})"
    )


@_command()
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


@_command()
def reproduce(
    experiment: Annotated[str, typer.Argument(help=f"One of: {', '.join(EXPERIMENTS)}.")],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Save every run and comparison.json here.")
    ] = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Re-run one of the paper's experiments and compare with its published figures."""
    if experiment not in EXPERIMENTS:
        raise OptionError(
            f"experiment: unknown {experiment!r}, expected one of {list(EXPERIMENTS)}"
        )
    if out is not None:
        check_target(out, force)
    results: dict[str, Result] = {}
    folder_context = (
        contextlib.nullcontext(None)
        if out is None
        else staged(out, force, {"kind": "reproduce", "experiment": experiment})
    )
    with folder_context as folder, _progress(f"reproduce {experiment}", quiet) as progress:
        task = progress.add_task("runs", total=len(list(EXPERIMENTS[experiment]())))

        def done(row: Comparison, result: Result) -> None:
            if folder is not None:
                from swarmfield.report import write_figures

                write_figures(result, folder / row.label)
                results[row.label] = result
            progress.advance(task)

        rows = run_experiment(experiment, folder, on_run=done)
        if folder is not None:
            from swarmfield.report import side_by_side, write_report

            extra = []
            if experiment == "escape":
                from swarmfield.paper import ESCAPE

                for trap in ESCAPE:
                    pair = {k: results[k] for k in (f"{trap}-apf", f"{trap}-dsa-aapf")}
                    extra.append(side_by_side(pair, folder / f"{trap}-apf-vs-dsa-aapf.png"))
            report = write_report(experiment, rows, folder, extra)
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
#: The benchmark's table of runs inside its --out folder.
RUNS = "runs.parquet"
app.add_typer(bench_app, name="bench")


@_command("traps", group=bench_app)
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
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: cores).")
    ] = None,
    overrides: SetOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Run planners on seeded U-shaped trap worlds and tabulate how often each gets out.

    Ctrl-C stops the batch within a second and keeps every finished run (in --out).
    """
    from swarmfield.traps import bench_table, check_overrides, run_bench

    names = _names("--planners", planners, PLANNERS)
    sets = list(overrides or [])
    check_overrides(sets, uavs)
    if out is not None:
        check_target(out, force)
    total = count * len(names)
    marker = {"kind": "bench", "planners": names, "worlds": count, "seed": seed}
    batch = run_bench(names, count, seed, n_uavs=uavs, jobs=jobs, sets=sets)
    rows, interrupted = _collect(batch, total, "trap runs", out, force, marker, quiet)
    done = f"interrupted: {len(rows)} of {total} runs, " if interrupted else ""
    title = f"{done}{count} trap worlds, seed {seed}, {uavs} UAVs (median / p90)"
    table = _runs_table(title, bench_table(rows), ("planner",))
    if not quiet:
        console.print(table)
        for name in names:
            refusals = [r for r in rows if r["planner"] == name and r["status"] == "refused"]
            if refusals:
                console.print(
                    f"{name}: {len(refusals)} worlds refused by the overrides, e.g. "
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


def _names(option: str, value: str, known: Collection[str]) -> list[str]:
    """The comma-separated names of ``option``, each one of ``known``."""
    names = [p.strip() for p in value.split(",") if p.strip()]
    unknown = [p for p in names if p not in known]
    if unknown or not names:
        raise OptionError(
            f"{option}: unknown {unknown or 'empty list'}, expected names from {list(known)}"
        )
    return names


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
    from swarmfield.traps import RunsWriter

    rows: list[dict[str, Any]] = []
    interrupted = False
    folder_context = contextlib.nullcontext(None) if out is None else staged(out, force, marker)
    with folder_context as folder:
        writer = contextlib.nullcontext(None) if folder is None else RunsWriter(folder / RUNS)
        with (
            writer as runs_file,
            _progress(label, quiet) as progress,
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


def _runs_table(title: str, summary: list[dict[str, Any]], by: tuple[str, ...]) -> Table:
    """The per-group figures of :func:`swarmfield.traps.bench_table` as a rich table."""
    table = Table(title=title)
    for col in (
        *by,
        "reached",
        "collisions",
        "UAV collisions",
        "t_end (s)",
        "leader path",
        "leader path ratio",
        "worst UAV's ratio",
    ):
        table.add_column(col, justify="left" if col in by else "right", no_wrap=True)

    def fmt(*values: float | None) -> str:
        return " / ".join("-" if v is None else f"{v:.3g}" for v in values)

    for t in summary:
        refused = f", {t['refused']} refused" if t["refused"] else ""
        table.add_row(
            *(escape(str(t[c])) for c in by),
            f"{t['reached']}/{t['runs']} ({100 * t['success_rate']:.1f} %){refused}",
            str(t["collisions"]),
            str(t["uav_collisions"]),
            fmt(t["t_end_median"], t["t_end_p90"]),
            fmt(t["path_median"], t["path_p90"]),
            fmt(t["ratio_median"], t["ratio_p90"]),
            fmt(t["worst_ratio_median"]),
        )
    return table


def _finish(
    out: Path | None, rows: list[dict[str, Any]], total: int, interrupted: bool, quiet: bool
) -> None:
    """Say where the rows went; an interrupted batch exits 130."""
    if out is not None and (interrupted or not quiet):
        console.print(f"wrote {escape(str(out / RUNS))} ({len(rows)} rows)")
    if interrupted:
        kept = "kept in --out" if out is not None else "not saved (no --out)"
        typer.echo(f"interrupted after {len(rows)} of {total} runs; finished rows {kept}", err=True)
        raise typer.Exit(130)


@_command("compare")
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
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: cores).")
    ] = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Fly every planner on the same shipped and generated worlds, side by side.

    The variants are apf, aapf, dsa-aapf (with and without separation) and orca; the worlds an
    open field, a crossing, a moving obstacle and generated traps.

    Ctrl-C stops the batch within a second and keeps every finished run (in --out).
    """
    from swarmfield.compare import SHIPPED, VARIANTS, markdown_table, run_compare
    from swarmfield.traps import bench_table

    names = _names("--variants", ",".join(VARIANTS) if variants is None else variants, VARIANTS)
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
    title = f"{done}shipped worlds and {traps} trap worlds of seed {seed} (median / p90)"
    if not quiet:
        console.print(_runs_table(title, bench_table(rows, by), by))
    _finish(out, rows, total, interrupted, quiet)


@_command("world", group=bench_app)
def bench_world(
    seed: Annotated[int, typer.Argument(min=0, help="Generator seed.")],
    index: Annotated[int, typer.Argument(min=0, help="World number.")],
    family: Annotated[
        str, typer.Option("--family", help="World family (see the README's world families).")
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
        Path | None, typer.Option("--out", "-o", help="Scenario file.", show_default="FAMILY.yaml")
    ] = None,
    uavs: Annotated[
        int | None, typer.Option("--uavs", min=1, max=100, help="UAVs per formation.")
    ] = None,
) -> None:
    """Write world INDEX of SEED of a world family as a scenario file."""
    from swarmfield.outdir import write_file
    from swarmfield.scenario import parse_assignments
    from swarmfield.worlds import generate
    from swarmfield.yamlio import dump_yaml

    target = Path(f"{'trap' if family == 'traps' else family}.yaml") if out is None else out
    check_file(target, "--out", (".yaml", ".yml"))
    values: dict[str, Any] = dict(parse_assignments(params or [], "--param", "key=value"))
    if uavs is not None:
        values["uavs"] = uavs
    data = generate(family, seed, index, values)
    write_file(target, dump_yaml(data).encode())
    console.print(f"wrote {escape(str(target))} ({escape(data['description'])})")


@_command()
def sweep(
    spec: Annotated[
        Path,
        typer.Argument(
            help="Sweep file, or a shipped sweep: traps, table2, forest-density.",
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
    jobs: Annotated[
        int | None,
        typer.Option("--jobs", "-j", min=1, help="Worker processes (default: cores)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Address of a running Dask scheduler, tcp://HOST:PORT."),
    ] = None,
    by: Annotated[
        str, typer.Option("--by", help="Columns the summary table groups by, comma-separated.")
    ] = "planner",
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Run every combination a sweep file names, one row per run in OUT/runs.parquet.

    Finished batches are kept as they come: Ctrl-C (or a crash) loses only the runs in flight,
    and --resume runs only the missing ones.
    """
    from swarmfield import sweep as sweeps

    study = sweeps.load_sweep(spec)
    columns = [*sweeps.RUN_COLUMNS, *study.parameters, *sweeps.FIGURE_TYPES]
    groups = tuple(_names("--by", by, columns))
    if scheduler is not None and executor is not Executor.dask:
        raise OptionError("--scheduler: needs --executor dask")
    total = sweeps.count_runs(study)
    state = sweeps.Progress(total=total, done=0, skipped=0)
    with _progress(f"sweep {escape(study.spec.name)}", quiet) as bar:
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
        _sweep_summary(out, groups, f"{study.spec.name}: {total} runs")
        kept = f", {state.skipped} kept from before" if state.skipped else ""
        console.print(f"wrote {escape(str(out / sweeps.RUNS))} ({total} rows{kept})")


def _sweep_summary(out: Path, by: tuple[str, ...], title: str) -> None:
    from swarmfield.sweep import read_runs
    from swarmfield.traps import bench_table

    rows = read_runs(out).to_pylist()
    missing = [c for c in by if rows and c not in rows[0]]
    if missing:
        raise OptionError(f"--by: unknown column {missing[0]!r}, columns are {list(rows[0])}")
    console.print(_runs_table(f"{escape(title)} (median / p90)", bench_table(rows, by), by))


@_command("sweep-table")
def sweep_table(
    folder: Annotated[Path, typer.Argument(help="A sweep folder.", show_default=False)],
    by: Annotated[
        str, typer.Option("--by", help="Columns to group by, comma-separated.")
    ] = "planner",
) -> None:
    """Summarise a sweep folder's runs grouped by any columns (finished or not)."""
    from swarmfield.sweep import read_runs

    rows = read_runs(folder).num_rows
    _sweep_summary(folder, tuple(p.strip() for p in by.split(",") if p.strip()), f"{rows} runs")


@_command("sweep-plot")
def sweep_plot(
    folder: Annotated[Path, typer.Argument(help="A sweep folder.", show_default=False)],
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
    quiet: QuietOpt = False,
) -> None:
    """Draw success or a figure of a sweep against one parameter (lines) or two (heat maps)."""
    from swarmfield.plot import save_figure
    from swarmfield.plot.sweep import sweep_figure
    from swarmfield.sweep import read_runs

    name = f"sweep-{metric}-{x}" + (f"-{y}" if y else "") + ".png"
    target = folder / name.replace("/", "_") if out is None else out
    check_file(target, "--out", (".png", ".svg", ".pdf"))
    fig = sweep_figure(read_runs(folder), x, y, metric, by)
    save_figure(fig, target, dpi=110)
    if not quiet:
        console.print(f"wrote {escape(str(target))}")


def main() -> None:
    """Console-script entry point."""
    app()
