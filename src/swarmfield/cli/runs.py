"""The commands on one scenario or one run folder: run, plot, field, animate, view, export,
upload, validate, planners."""

from __future__ import annotations

import textwrap
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape

from swarmfield.cli.app import (
    FileForceOpt,
    ForceOpt,
    QuietOpt,
    RunDirArg,
    ScenarioArg,
    SetOpt,
    command,
    console,
    plural,
    progress_bar,
    vec,
    warnings_on_stderr,
)
from swarmfield.errors import OptionError
from swarmfield.io.folders import check_file, check_target, staged

if TYPE_CHECKING:
    from swarmfield.results.result import Result

#: The names of [`swarmfield.method.planners.PLANNERS`][], for the help of ``run --planner``
#: (the table itself loads numpy and scipy, which no command's help needs; the tests check the
#: names against it).
PLANNER_NAMES = ("apf", "aapf", "sa-apf", "dsa-aapf", "orca")


class Format(str, Enum):
    """Figure file formats."""

    png = "png"
    svg = "svg"


FormatOpt = Annotated[Format, typer.Option("--format", help="Figure format.")]
#: The figures ``plot`` draws, ``<name>.<format>`` in the run folder.
FIGURES = ("trajectory", "deviation", "speed")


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
        f"leader final deviation {vec(s['leader_final_deviation'])}  "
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


#: UAV-steps (UAVs times ``t_max / dt``) up to which a run, while the compiled engine is not
#: built, takes the numpy engine and has it built in the background
#: ([`swarmfield.engine.warmup`][]): at most about 30 s of numpy where a compilation takes
#: minutes. Larger runs wait for the compilation.
NUMPY_FIRST = 500_000


@command()
def run(
    scenario: ScenarioArg,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Folder for summary.json, result.npz.")
    ] = None,
    planner: Annotated[
        str | None, typer.Option("--planner", "-p", help=f"Planner: {', '.join(PLANNER_NAMES)}.")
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
    from swarmfield.engine.simulate import simulate
    from swarmfield.model.scenario import load_scenario

    sets = list(overrides or [])
    if planner is not None:
        sets.append(f"planner.name={planner}")
    if plot and out is None:
        raise OptionError("--plot: give --out DIR for the figures")
    sc = load_scenario(scenario, sets)
    if out is not None:
        check_target(out, force)
    from swarmfield.engine.compiled import loop as compiled  # numba, which only a run needs

    if compiled.chosen(sc) and not compiled.cached():
        if sc.sim.engine == "auto" and sc.n * sc.sim.t_max / sc.sim.dt <= NUMPY_FIRST:
            from swarmfield.engine import warmup

            warmup.start()
            sc = sc.model_copy(update={"sim": sc.sim.model_copy(update={"engine": "numpy"})})
            if not quiet:
                console.print(
                    "the compiled engine is not built on this machine yet: this run takes the "
                    "numpy engine (the same result), while it is built in the background for "
                    "the next runs (a few minutes, once)"
                )
        elif not quiet:
            console.print("compiling the engine (once after an install or upgrade; a few minutes)")
    with progress_bar(f"{sc.name} (simulated s)", quiet, runs=False) as bar:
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


@command("plot")
def plot_run(
    run_dir: RunDirArg,
    fmt: FormatOpt = Format.png,
    force: Annotated[
        bool, typer.Option("--force", "-f", help="Replace the figures the folder holds.")
    ] = False,
    quiet: QuietOpt = False,
) -> None:
    """Draw a saved run's trajectory, deviation and speed figures into its folder."""
    from swarmfield.results.result import Result

    for name in FIGURES:
        check_file(run_dir / f"{name}.{fmt.value}", "plot", (f".{fmt.value}",), force)
    result = Result.load(run_dir)
    from swarmfield.plot import save_run_figures

    paths = save_run_figures(result, run_dir, fmt.value, FIGURES)
    if not quiet:
        console.print(f"wrote {escape(str(run_dir))}/ ({', '.join(p.name for p in paths)})")


@command()
def field(
    scenario: ScenarioArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Image file (.png, .svg, .pdf).")] = Path(
        "field.png"
    ),
    resolution: Annotated[int, typer.Option(min=20, max=1000, help="Grid points per side.")] = 200,
    overrides: SetOpt = None,
    force: FileForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Map the leader's potential, its force and the field's local minima (2D scenarios)."""
    from swarmfield.model.scenario import load_scenario

    check_file(out, "--out", (".png", ".svg", ".pdf"), force)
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
        minima = ", ".join(vec(m.tolist()) for m in handles["minima"]) or "none"
        console.print(f"wrote {escape(str(out))} (local minima: {minima})")


def _from_run_folder(
    run_dir: Path, out: Path | None, default: str, suffixes: tuple[str, ...], force: bool
) -> tuple[Path, Result]:
    """A command's output file (``--out``, or ``default`` inside the run folder), checked
    ([`swarmfield.io.folders.check_file`][]) before the run folder it reads is loaded."""
    from swarmfield.results.result import Result

    target = run_dir / default if out is None else out
    check_file(target, "--out", suffixes, force)
    return target, Result.load(run_dir)


@command()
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
    force: FileForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Replay a saved run as an animation."""
    from swarmfield.plot import animate as make_animation

    out, result = _from_run_folder(run_dir, out, "run.gif", (".gif", ".mp4"), force)
    frames = make_animation(result, out, fps=fps, speed=speed, trail=trail)
    if not quiet:
        console.print(f"wrote {escape(str(out))} ({frames} frames at {fps} fps)")


@command()
def view(
    run_dir: RunDirArg,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="HTML file.", show_default="RUN_DIR/replay.html"),
    ] = None,
    frames: Annotated[
        int, typer.Option("--frames", min=2, max=2000, help="Most frames on the time slider.")
    ] = 200,
    force: FileForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Write an interactive replay of a saved run: one HTML file that opens in any browser."""
    from swarmfield.export.replay import write_replay

    out, result = _from_run_folder(run_dir, out, "replay.html", (".html", ".htm"), force)
    write_replay(result, out, frames)
    if not quiet:
        size = out.stat().st_size / 1e6
        console.print(f"wrote {escape(str(out))} ({size:.1f} MB; open it in a browser)")


class MissionFormat(str, Enum):
    """Mission file formats ([`swarmfield.export.missions`][])."""

    csv = "csv"
    qgc_plan = "qgc-plan"
    qgc_wpl = "qgc-wpl"


@command()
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
    speed_step: Annotated[
        float,
        typer.Option(
            "--speed-step", help="Smallest change of planned speed (m/s) given its own item."
        ),
    ] = 0.1,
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
    from swarmfield.export.missions import Origin, mission_files, waypoints
    from swarmfield.results.result import Result

    where = Origin.parse(origin)
    target = run_dir / f"missions-{fmt.value}" if out is None else out
    check_target(target, force)
    result = Result.load(run_dir)
    with warnings_on_stderr("SpeedWarning"):
        missions = waypoints(result, where, tolerance, spacing, scale, altitude, speed_step)
    files = mission_files(missions, fmt.value)
    with staged(target, force, {"kind": "missions", "format": fmt.value}) as stage:
        for name, text in files.items():
            (stage / name).write_text(text, encoding="utf-8")
    if not quiet:
        counts = ", ".join(str(len(m.t)) for m in missions)
        console.print(
            f"wrote {escape(str(target))}/ ({plural(len(files), f'{fmt.value} file')}; waypoints "
            f"per UAV: {counts})"
        )


@command()
def upload(
    folder: Annotated[
        Path,
        typer.Argument(
            help="A run folder with missions-qgc-plan/ or missions-qgc-wpl/ (written by "
            "export), or a folder export --out wrote.",
            metavar="DIR",
            show_default=False,
        ),
    ],
    uav: Annotated[int, typer.Option("--uav", min=1, help="The UAV whose mission to send.")],
    connection: Annotated[
        str,
        typer.Option(
            "--connection",
            metavar="URL",
            help="udpin:HOST:PORT (listen, e.g. udpin:0.0.0.0:14550), udpout:HOST:PORT, "
            "tcp:HOST:PORT (e.g. tcp:127.0.0.1:5760) or tcpin:HOST:PORT.",
        ),
    ],
    timeout: Annotated[
        float,
        typer.Option(
            "--timeout",
            min=0.001,
            max=60,
            help="Seconds without an answer before a message is sent again (items wait at "
            "most 0.25); the heartbeat is waited for (retries + 1) times this.",
        ),
    ] = 1.5,
    retries: Annotated[
        int, typer.Option("--retries", min=0, max=20, help="Most times a message is resent.")
    ] = 5,
    quiet: QuietOpt = False,
) -> None:
    """Send one UAV's exported mission to a vehicle over MAVLink, read it back and compare."""
    from swarmfield.export.upload import find_mission, parse_connection, read_mission
    from swarmfield.export.upload import upload as send

    url = parse_connection(connection)
    path = find_mission(folder, uav)
    mission = read_mission(path)
    with warnings_on_stderr("SpeedWarning"):
        report = send(mission, url, timeout=timeout, retries=retries)
    if not quiet:
        home = "; item 0 is its own home" if report.home_is_vehicles else ""
        again = f", {report.resends} resent" if report.resends else ""
        console.print(
            f"sent {escape(str(path))} ({plural(len(report.sent), 'item')}{again}) to vehicle "
            f"{report.system} ({escape(report.autopilot)}) on {escape(url)}; read back "
            f"{plural(len(report.received), 'item')}, as sent{home}"
        )


@command()
def validate(scenario: ScenarioArg, overrides: SetOpt = None) -> None:
    """Check a scenario file without running it."""
    from swarmfield.model.scenario import load_scenario

    sc = load_scenario(scenario, list(overrides or []))
    console.print(
        f"{escape(str(scenario))}: ok ({plural(sc.n, 'UAV')}, {sc.dim}D, "
        f"{plural(sc.world.n_obstacles, 'obstacle')}, planner {sc.planner.name})"
    )


@command()
def planners() -> None:
    """List the planners and the parameters each uses."""
    from swarmfield.method.planners import PLANNERS

    indent = {"width": min(console.width, 96), "subsequent_indent": "  "}
    for name, cls in PLANNERS.items():
        text = textwrap.fill(cls.describe(), initial_indent="  ", **indent)
        uses = textwrap.fill(", ".join(cls.uses), initial_indent="  uses: ", **indent)
        console.print(f"[bold]{name}[/]\n{escape(text)}\n{uses}")
