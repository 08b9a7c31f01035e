"""``track``: a saved run's paths flown by a multirotor model."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from swarmfield.cli.app import (
    ForceOpt,
    JobsOpt,
    QuietOpt,
    RunDirArg,
    command,
    console,
    progress_bar,
    warnings_on_stderr,
)
from swarmfield.io.folders import check_target


class Model(str, Enum):
    """Vehicle models ([`swarmfield.flight.track.MODELS`][])."""

    quadrotor = "quadrotor"


@command()
def track(
    run_dir: RunDirArg,
    model: Annotated[
        Model, typer.Option("--model", help="Vehicle model: quadrotor (rotorpy's Hummingbird).")
    ] = Model.quadrotor,
    scale: Annotated[
        float, typer.Option("--scale", help="Metres per scenario unit of length.")
    ] = 1.0,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Folder for the results.", show_default="RUN_DIR/track"),
    ] = None,
    smoothing: Annotated[
        float | None,
        typer.Option(
            "--smoothing",
            help="Seconds: the Gaussian that smooths the plan into a reference.",
            show_default="0.2, swarmfield.flight.track.SMOOTHING",
        ),
    ] = None,
    jobs: JobsOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Fly a saved run's paths on a multirotor model under its SE(3) controller and measure
    the flown paths against the planned ones.

    Exits 0 when every UAV's plan was followed and the flown paths collide nowhere, else 1.
    """
    from swarmfield.flight.track import FIGURE, SMOOTHING, SUMMARY
    from swarmfield.flight.track import track as fly
    from swarmfield.results.flown import FLOWN_FILE, TRACK_FOLDER
    from swarmfield.results.result import Result

    target = run_dir / TRACK_FOLDER if out is None else out
    check_target(target, force)
    result = Result.load(run_dir)
    with progress_bar("flying the UAVs", quiet, runs=False) as bar, warnings_on_stderr(
        "TrackingWarning"
    ):
        task = bar.add_task("fly", total=result.scenario.n)
        tracking = fly(
            result,
            model.value,
            scale,
            jobs,
            smoothing=SMOOTHING if smoothing is None else smoothing,
            progress=lambda done: bar.update(task, completed=done),
        )
    tracking.save(target, force)
    s = tracking.summary
    if not quiet:
        _print_summary(s)
        console.print(f"wrote {escape(str(target))}/ ({SUMMARY}, {FLOWN_FILE}, {FIGURE})")
    clean = s["flown"]["collisions"] == 0 and s["flown"]["uav_collisions"] == 0
    raise typer.Exit(0 if s["followable"] and clean else 1)


def _print_summary(s: dict[str, Any]) -> None:
    """The summary's figures in five lines."""

    def metres(value: float | None) -> str:
        return "-" if value is None else f"{value:.3g} m"

    uavs = s["uavs"]
    rms = max(uavs, key=lambda u: u["rms_error"])
    most = max(uavs, key=lambda u: u["max_error"])
    plane = " (horizontal)" if s["dim"] == 2 else ""
    console.print(
        f"[bold]{escape(s['scenario'])}[/]  {s['n_uavs']} UAVs flown on "
        f"{escape(s['vehicle']['airframe'])} at {s['rate_hz']:g} Hz, scale {s['scale']:g} m "
        f"per unit  ({s['wall_time_s']:.1f} s on {s['jobs']} processes)"
    )
    console.print(
        f"tracking error{plane}: worst RMS {rms['rms_error']:.3g} m (UAV {rms['uav']}), "
        f"worst max {most['max_error']:.3g} m (UAV {most['uav']})"
    )
    for name in ("flown", "planned"):
        f = s[name]
        console.print(
            f"{name}: collisions {f['collisions']}  UAV collisions {f['uav_collisions']}  "
            f"min clearance {metres(f['min_clearance'])}  min UAV gap {metres(f['min_uav_gap'])}"
        )
    colour = "green" if s["followable"] else "red"
    verdict = "followed" if s["followable"] else "not followed (see the warning)"
    console.print(f"[{colour}]plan {verdict}[/]")
