"""Figures of a run: trajectories, deviations and speeds (the paper's Figs. 13-22 and more).

Every function takes a [`Result`][swarmfield.results.result.Result] and an optional matplotlib
``ax`` (or ``axes``), draws, and returns the figure with a dict of the artists it made, so callers
and tests can inspect them. Nothing here calls ``show()``.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Circle, PathPatch
from matplotlib.path import Path as MplPath
from matplotlib.ticker import MaxNLocator
from shapely.geometry import Point, box
from shapely.geometry import Polygon as ShapelyPolygon

from swarmfield.method.planners import PLANNERS
from swarmfield.model.geometry import Boxes, Circles, Polygon, World
from swarmfield.model.scenario import Scenario
from swarmfield.results.result import Result

LEADER_COLOUR = "black"
OBSTACLE_COLOUR = "0.25"
ZONE_COLOUR = "0.88"
#: Escape markers: white with a black edge, so no UAV's colour means anything else.
ESCAPE_STYLE = {"facecolor": "white", "edgecolor": "black", "linewidths": 1.0, "s": 50, "zorder": 6}
#: Escape markers by outcome: where it began, where it got out, where it gave up.
ESCAPE_MARKERS = {"start": "v", "escaped": "^", "failed": "X"}
ESCAPE_LABELS = {"start": "escape start", "escaped": "escaped", "failed": "escape gave up"}
#: The smallest height, as a fraction of its panel's range, at which the deviation figure's
#: tolerance band is drawn: a thinner one could not be seen.
BAND_MIN = 0.02
#: The shortest side of a 3D panel's box, as a fraction of its longest ([`box_aspect`][]).
ASPECT_MIN = 1 / 3


def uav_colours(n: int) -> list[Any]:
    """One colour per UAV, the leader black: tab10 for up to ten followers, else evenly
    spaced along ``turbo``; no two UAVs share one, and no other marker uses them (escape
    markers are white with a black edge)."""
    leader = to_rgba(LEADER_COLOUR)
    if n - 1 <= 10:
        cmap = plt.get_cmap("tab10")
        return [leader] + [cmap(i) for i in range(n - 1)]
    cmap = plt.get_cmap("turbo")
    return [leader] + [cmap(x) for x in np.linspace(0.05, 0.95, n - 1)]


def obstacle_outlines(world: World, axes: tuple[int, int] = (0, 1)) -> list[Any]:
    """Every obstacle of ``world`` as a shapely geometry in the plane of coordinates ``axes``."""
    out: list[Any] = []
    for shape in world.shapes:
        if isinstance(shape, Circles):
            out += [
                Point(c[list(axes)]).buffer(r, 64)
                for c, r in zip(shape.centers, shape.radii, strict=True)
            ]
        elif isinstance(shape, Boxes):
            out += [
                box(*lo[list(axes)], *hi[list(axes)])
                for lo, hi in zip(shape.lows, shape.highs, strict=True)
            ]
        elif isinstance(shape, Polygon):
            out.append(ShapelyPolygon(shape.vertices))
    return out


def _patch(geom: Any, **style: Any) -> PathPatch:
    """A matplotlib patch for a shapely polygon (holes included)."""
    rings = [geom.exterior, *geom.interiors]
    vertices = np.concatenate([np.asarray(r.coords) for r in rings])
    codes = np.concatenate(
        [
            [MplPath.MOVETO] + [MplPath.LINETO] * (len(r.coords) - 2) + [MplPath.CLOSEPOLY]
            for r in rings
        ]
    )
    return PathPatch(MplPath(vertices, codes), **style)


def view_extent(result: Result) -> tuple[np.ndarray, np.ndarray]:
    """The box a run is viewed in: every path, goal slot and obstacle where it starts, with its
    influence zone, and 5 % more on each side."""
    sc = result.scenario
    f = sc.formation_model
    points = np.vstack([result.X.reshape(-1, sc.dim), f.goal - f.offsets])
    lo, hi = points.min(axis=0), points.max(axis=0)
    box = sc.world.bounds()
    if box is not None:
        grow = getattr(sc.planner, "rho0", 0.0)
        lo, hi = np.minimum(lo, box[0] - grow), np.maximum(hi, box[1] + grow)
    pad = 0.05 * np.maximum(hi - lo, 1e-9).max()
    return lo - pad, hi + pad


def legend_outside(ax: Axes, **options: Any) -> Any:
    """The legend of ``ax`` beside it on the right, where it covers no data (figures are saved
    with a tight bounding box, so it is kept whole)."""
    style = {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0.0}
    return ax.legend(**{**style, "fontsize": 7, **options})


def _frame_at(result: Result, t: float) -> int:
    return int(min(np.searchsorted(result.t, t), len(result.t) - 1))


def run_label(scenario: Scenario) -> str:
    """The scenario's name and its planner, with the controller (``s/phi`` and the mode when it
    is not ``componentwise``) for a planner that uses one: every setting a reproduced
    experiment varies."""
    planner = scenario.planner
    label = f"{scenario.name}: {planner.name}"
    if "controller" not in PLANNERS[planner.name].uses:
        return label
    c = planner.controller
    if c.mode == "cruise":
        return f"{label} (cruise)"
    mode = "" if c.mode == "componentwise" else f", {c.mode}"
    return f"{label} ({c.s}/{c.phi}{mode})"


def _title(result: Result) -> str:
    return f"{run_label(result.scenario)}, {result.status.value}, t_end = {result.t_end:.4g} s"


def draw_obstacles(
    ax: Axes,
    scenario: Scenario,
    axes: tuple[int, int] = (0, 1),
    zones: bool = True,
    t: float = 0.0,
) -> tuple[list[PathPatch], list[PathPatch]]:
    """Obstacles to scale where they are at time ``t``, with their influence zones (radius
    ``rho0``) shaded if ``zones``."""
    rho0 = scenario.planner.rho0
    outlines = obstacle_outlines(scenario.world.at(t), axes)
    zone_patches = []
    if outlines and zones:
        from shapely.ops import unary_union

        merged = unary_union([g.buffer(rho0, 32) for g in outlines])
        for g in getattr(merged, "geoms", [merged]):
            zone_patches.append(ax.add_patch(_patch(g, color=ZONE_COLOUR, lw=0, zorder=0)))
    patches = [ax.add_patch(_patch(g, color=OBSTACLE_COLOUR, lw=0, zorder=2)) for g in outlines]
    return patches, zone_patches


def draw_bodies(ax: Axes, scenario: Scenario, X: np.ndarray, colours: list[Any]) -> list[Circle]:
    """Each UAV's body (``uavs.radius``) to scale at the 2D positions ``X``, as an outline in
    its colour; nothing for the paper's point UAVs."""
    return [
        ax.add_patch(Circle(tuple(x[:2]), r, fill=False, ec=c, lw=0.9, zorder=5))
        for x, r, c in zip(X, scenario.radius, colours, strict=True)
        if r > 0
    ]


def obstacle_tracks(
    result: Result, ax: Axes, axes: tuple[int, int] = (0, 1)
) -> tuple[list[Any], list[PathPatch]]:
    """For moving obstacles: the path of each one's centre over the run (dotted) and its
    outline where it is at ``t_end`` (dashed). Nothing for a world that does not move."""
    world = result.scenario.world
    if world.motion is None:
        return [], []
    moving = np.flatnonzero([o.motion is not None for o in result.scenario.obstacles])
    centres = np.array([g.centroid.coords[0] for g in obstacle_outlines(world, axes)])
    shift = np.array([world.motion.displacement(t) for t in result.t])[..., list(axes)]
    paths = []
    for j in moving:
        track = centres[j] + shift[:, j]
        paths += ax.plot(*track.T, color=OBSTACLE_COLOUR, lw=0.9, ls=":", zorder=2)
    final = obstacle_outlines(world.at(result.t_end), axes)
    outlines = [
        ax.add_patch(_patch(final[j], fill=False, ec=OBSTACLE_COLOUR, lw=1.0, ls="--", zorder=2))
        for j in moving
    ]
    ax.plot([], [], color=OBSTACLE_COLOUR, lw=0.9, ls=":", label="obstacle path")
    return paths, outlines


def trajectory(result: Result, ax: Axes | None = None, instants: int = 5) -> tuple[Figure, dict]:
    """Paths of every UAV (leader in black) with its body to scale where it ends (when
    ``uavs.radius`` is set), obstacles and zones, start and goal markers, the
    formation's communication links at ``instants`` evenly spaced times, and escape events
    (where each began and ended). Moving obstacles are drawn at ``t = 0`` with their paths and
    their outlines at ``t_end`` ([`obstacle_tracks`][]). 2D runs; see [`trajectory_3d`][]
    for 3D.
    """
    sc = result.scenario
    fig, ax = _figure(ax, (7, 6))
    patches, zones = draw_obstacles(ax, sc)
    tracks, finals = obstacle_tracks(result, ax)
    colours = uav_colours(sc.n)
    lines = []
    for i in range(sc.n):
        label = "UAV 1 (leader)" if i == 0 else f"UAV {i + 1}"
        lines += ax.plot(
            result.X[:, i, 0],
            result.X[:, i, 1],
            color=colours[i],
            lw=1.6 if i == 0 else 1.0,
            label=label,
            zorder=4,
        )
    starts = ax.scatter(*result.X[0].T, c=colours, marker="o", s=25, zorder=5, label="start")
    bodies = draw_bodies(ax, sc, result.X[-1], colours)
    f = sc.formation_model
    slots = f.goal - f.offsets
    goals = ax.scatter(*slots.T, c=colours, marker="*", s=90, zorder=5, label="goal slots")
    links = []
    frames = np.unique(np.linspace(0, len(result.t) - 1, instants).round().astype(int))
    for k in frames:
        for i, j in f.edges:
            links += ax.plot(*result.X[k, [i, j]].T, color="0.45", lw=0.7, ls="--", zorder=3)
    events = []
    shown = set()
    for e in (e for e in result.events if e.get("kind") == "escape"):
        i = e["uav"] - 1
        ends = [("start", e["trap"])]
        if e["t_end"] is not None:
            outcome = "escaped" if e["outcome"] == "escaped" else "failed"
            ends.append((outcome, result.X[_frame_at(result, e["t_end"]), i]))
        for what, where in ends:
            label = None if what in shown else ESCAPE_LABELS[what]
            shown.add(what)
            events.append(
                ax.scatter(*where[:2], marker=ESCAPE_MARKERS[what], label=label, **ESCAPE_STYLE)
            )
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(_title(result), fontsize=10)
    legend_outside(ax)
    return fig, {
        "uav_lines": lines,
        "obstacles": patches,
        "zones": zones,
        "links": links,
        "events": events,
        "starts": starts,
        "goals": goals,
        "obstacle_tracks": tracks,
        "obstacles_at_end": finals,
        "bodies": bodies,
    }


def uav_label(i: int) -> str:
    """The legend's name of UAV ``i`` (0-based)."""
    return "UAV 1 (leader)" if i == 0 else f"UAV {i + 1}"


def box_aspect(spans: np.ndarray) -> np.ndarray:
    """The sides of a 3D panel's box for coordinate ranges ``spans``: at equal scale, except
    that no side is shorter than `ASPECT_MIN` of the longest (a flat world stays a box one can
    see into; the projections beside it keep the true scale)."""
    spans = np.maximum(spans, 1e-9)
    return np.maximum(spans / spans.max(), ASPECT_MIN)


def trajectory_3d(result: Result, fig: Figure | None = None) -> tuple[Figure, dict]:
    """A 3D view of the paths with spheres and boxes (its box at near-equal scale,
    [`box_aspect`][]), and the top (x-y) and side (x-z) projections at equal scale stacked
    beside it, each as tall as its extent; the legend to their right."""
    sc = result.scenario
    lo, hi = view_extent(result)
    spans = hi - lo
    width = 4.8  # of the projections' column, in inches
    height = float(np.clip(width * (spans[1] + spans[2]) / spans[0] + 1.4, 4.2, 8.0))
    fig = fig or plt.figure(figsize=(height + width + 1.9, height))
    grid = fig.add_gridspec(
        2, 2, width_ratios=[height, width], height_ratios=spans[1:], wspace=0.2, hspace=0.45
    )
    ax3 = fig.add_subplot(grid[:, 0], projection="3d")
    colours = uav_colours(sc.n)
    lines = []
    for i in range(sc.n):
        lines += ax3.plot(
            *result.X[:, i].T, color=colours[i], lw=1.5 if i == 0 else 0.9, label=uav_label(i)
        )
    starts = ax3.scatter(
        *result.X[0].T, c=colours, marker="o", s=20, depthshade=False, label="start"
    )
    solids = []
    u, v = np.mgrid[0 : 2 * np.pi : 16j, 0 : np.pi : 9j]
    for shape in sc.world.shapes:
        if isinstance(shape, Circles):
            for c, r in zip(shape.centers, shape.radii, strict=True):
                solids.append(
                    ax3.plot_wireframe(
                        c[0] + r * np.cos(u) * np.sin(v),
                        c[1] + r * np.sin(u) * np.sin(v),
                        c[2] + r * np.cos(v),
                        color="0.4",
                        lw=0.4,
                    )
                )
        elif isinstance(shape, Boxes):
            for lo_, hi_ in zip(shape.lows, shape.highs, strict=True):
                solids.append(ax3.bar3d(*lo_, *(hi_ - lo_), color="0.6", alpha=0.35, shade=False))
    f = sc.formation_model
    goals = ax3.scatter(
        *(f.goal - f.offsets).T, marker="*", c=colours, s=70, depthshade=False, label="goal slots"
    )
    aspect = box_aspect(spans)
    for k, axis in enumerate("xyz"):
        getattr(ax3, f"set_{axis}lim")(lo[k], hi[k])
        getattr(ax3, f"set_{axis}label")(axis)
        ticks = MaxNLocator(nbins=max(2, round(6 * aspect[k])), steps=[1, 2, 2.5, 5, 10])
        getattr(ax3, f"{axis}axis").set_major_locator(ticks)
    ax3.set_box_aspect(aspect, zoom=0.9)
    ax3.set_title(_title(result), fontsize=9)
    projections = []
    panels = []
    for k, (axes, name) in enumerate((((0, 1), "top (x-y)"), ((0, 2), "side (x-z)"))):
        ax = fig.add_subplot(grid[k, 1])
        panels.append(ax)
        draw_obstacles(ax, sc, axes)
        obstacle_tracks(result, ax, axes)
        for i in range(sc.n):
            projections += ax.plot(
                result.X[:, i, axes[0]],
                result.X[:, i, axes[1]],
                color=colours[i],
                lw=1.4 if i == 0 else 0.8,
            )
        ax.set_xlim(lo[axes[0]], hi[axes[0]])
        ax.set_ylim(lo[axes[1]], hi[axes[1]])
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("xyz"[axes[0]])
        ax.set_ylabel("xyz"[axes[1]])
    tracks = panels[0].get_legend_handles_labels()[0]  # the obstacles' paths, if they move
    legend_outside(panels[0], handles=[*lines, starts, goals, *tracks])
    return fig, {
        "uav_lines": lines,
        "obstacles": solids,
        "projection_lines": projections,
        "axes_3d": ax3,
        "projections": panels,
    }


def deviation(result: Result, axes: np.ndarray | None = None) -> tuple[Figure, dict]:
    """``v_x(t)``, ``v_y(t)`` (and ``v_z``) of ``V_i = X_i - X_gi`` per UAV, as the paper's
    Figs. 14, 16, 18 and 20, with ``t_end`` marked and the tolerance band on the panels where
    it is at least `BAND_MIN` of the range (named in the legend only when drawn)."""
    sc = result.scenario
    d = sc.dim
    if axes is None:
        fig, axes = plt.subplots(d, 1, figsize=(7, 2.4 * d), sharex=True)
    else:
        fig = axes[0].figure
    V = result.X - result.goals
    colours = uav_colours(sc.n)
    lines = []
    for k, ax in enumerate(axes):
        for i in range(sc.n):
            lines += ax.plot(
                result.t,
                V[:, i, k],
                color=colours[i],
                lw=1.0,
                label="UAV 1 (leader)" if i == 0 else f"UAV {i + 1}",
            )
        ax.axvline(result.t_end, color="0.2", ls=":", lw=1, label="t_end")
        ax.set_ylabel(f"$v_{'xyz'[k]}$")
    tol = sc.sim.tol
    bands = [  # drawn, and named, only on the panels where it can be seen
        ax.axhspan(-tol, tol, color="0.8", alpha=0.6, lw=0, label=f"tolerance (±{tol:g})")
        for k, ax in enumerate(axes)
        if 2 * tol >= BAND_MIN * np.ptp(V[..., k])
    ]
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(_title(result), fontsize=10)
    handles = [*lines[: sc.n], axes[0].lines[sc.n], *bands[:1]]
    legend_outside(axes[0], handles=handles)
    return fig, {"lines": lines, "bands": bands}


def speed(result: Result, ax: Axes | None = None) -> tuple[Figure, dict]:
    """Each UAV's speed ``||u_i||`` over time (log scale): the adaptive gain of eq. 18
    accelerating outside influence zones and slowing inside them. The leader's time inside a
    zone and every escape interval are shaded."""
    sc = result.scenario
    fig, ax = _figure(ax, (7, 3.5))
    colours = uav_colours(sc.n)
    v = np.linalg.norm(result.u, axis=2)
    lines = []
    for i in range(sc.n):
        lines += ax.plot(
            result.t,
            np.maximum(v[:, i], 1e-6),
            color=colours[i],
            lw=1.0,
            label="UAV 1 (leader)" if i == 0 else f"UAV {i + 1}",
        )
    zones = []
    inside = result.in_zone[:, 0]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        zones.append(ax.axvspan(result.t[a], result.t[b - 1], color="0.85", lw=0, zorder=0))
    escapes = []
    for e in (e for e in result.events if e.get("kind") == "escape"):
        end = e["t_end"] if e["t_end"] is not None else result.t_end
        escapes.append(
            ax.axvspan(e["t_start"], end, facecolor="none", edgecolor="0.45", hatch="///", lw=0)
        )
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("speed")
    ax.set_title(
        _title(result) + "\n(grey: leader in an influence zone; hatched: escapes)", fontsize=9
    )
    legend_outside(ax)
    return fig, {"lines": lines, "zones": zones, "escapes": escapes}


def _figure(ax: Axes | None, size: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax
    fig, ax = plt.subplots(figsize=size)
    return fig, ax


def save_run_figures(
    result: Result,
    out_dir: Any,
    fmt: str = "png",
    names: tuple[str, ...] = ("trajectory", "deviation", "speed"),
) -> list[Any]:
    """Write the named figures of a run (``trajectory``, ``deviation``, ``speed``) into
    ``out_dir`` as ``<name>.<fmt>``."""
    from pathlib import Path

    out = Path(out_dir)
    written = []
    makers = {
        "trajectory": trajectory_3d if result.scenario.dim == 3 else trajectory,
        "deviation": deviation,
        "speed": speed,
    }
    for name in names:
        fig, _ = makers[name](result)
        path = out / f"{name}.{fmt}"
        save_figure(fig, path, dpi=110)
        written.append(path)
    return written


def save_figure(fig: Figure, path: Any, dpi: int = 110) -> None:
    """Save and close ``fig``; the file appears whole or not at all
    ([`swarmfield.io.folders.write_file`][]), its format given by the suffix."""
    import io
    from pathlib import Path

    from swarmfield.io.folders import write_file

    path = Path(path)
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=dpi, format=path.suffix.lower().lstrip("."), bbox_inches="tight")
    plt.close(fig)
    write_file(path, buffer.getvalue())
