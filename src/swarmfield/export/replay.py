"""An interactive replay of a run: one self-contained HTML page (plotly, embedded).

The page shows the obstacles (moving ones where they are at each frame), every UAV's path,
the formation's communication links and the UAVs themselves, with a time slider and
play/pause; hovering a UAV or a path shows the UAV, time, speed ``|u_i|`` and deviation
``|V_i| = |X_i - X_gi|`` (eq. 12). Escape events (section 3.3) are marked where each began and
ended. 2D runs are drawn in the plane at equal scale, 3D runs in a rotatable scene. When the
run folder holds the paths a vehicle model flew (``RUN_DIR/track/``, ``swarmfield track``:
[`swarmfield.results.flown`][]), each UAV's flown path is drawn dashed beside its planned one.
No server and no network: plotly.js is written into the page. Text that came from the user
(the scenario's name) is HTML-escaped.

Needs the ``view`` extra (plotly).
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from swarmfield.errors import missing_extra
from swarmfield.model.geometry import Boxes, Circles, World
from swarmfield.results.flown import Flown, flown_paths

if TYPE_CHECKING:
    from swarmfield.results.result import Result

#: Most frames on the slider (evenly spaced over the recorded ones, the last included).
MAX_FRAMES = 200
#: Most points of each UAV's drawn path.
PATH_POINTS = 2_000
#: Most UAV positions written in all (paths, and markers over all frames): a page of a few
#: tens of MB at most, which a browser still opens; large swarms get shorter paths and fewer
#: frames.
MAX_POSITIONS = 1_000_000
#: Decimals of the coordinates written into the page.
DIGITS = 6
LINK_COLOUR = "#737373"
OBSTACLE_COLOUR = "#404040"
ZONE_COLOUR = "rgba(0, 0, 0, 0.08)"
#: Escape markers, white with a black edge (no UAV's colour), as in the figures: where an
#: escape began, where it got out, where it gave up (2D symbols, then 3D ones).
ESCAPE_SYMBOLS = {
    "start": ("triangle-down", "diamond"),
    "escaped": ("triangle-up", "square"),
    "failed": ("x", "x"),
}
HOVER = (
    "UAV %{customdata[0]}<br>t = %{customdata[1]:.4g} s<br>speed %{customdata[2]:.4g}"
    "<br>deviation %{customdata[3]:.4g}<extra></extra>"
)
FLOWN_HOVER = "UAV %{customdata[0]}, flown<br>t = %{customdata[1]:.4g} s<extra></extra>"


def _plotly() -> tuple[Any, Any]:
    """plotly's ``graph_objects`` and ``io``, or the one-line error naming the extra."""
    try:
        import plotly.graph_objects as go
        import plotly.io as pio
    except ImportError:
        raise missing_extra("swarmfield view needs plotly", "view") from None
    return go, pio


def uav_colours(n: int) -> list[str]:
    """The UAVs' colours as in the figures ([`swarmfield.plot.figures.uav_colours`][]), as
    hex strings."""
    from matplotlib.colors import to_hex

    from swarmfield.plot.figures import uav_colours as colours

    return [to_hex(c) for c in colours(n)]


def frame_indices(count: int, most: int = MAX_FRAMES) -> np.ndarray:
    """Up to ``most`` recorded frames out of ``count``, evenly spaced, first and last kept."""
    return np.unique(np.linspace(0, count - 1, min(count, most)).round().astype(int))


def _hover_data(result: Result, frames: np.ndarray, i: int) -> np.ndarray:
    """``(len(frames), 4)`` UAV number, time, speed and deviation of UAV ``i``."""
    speed = np.linalg.norm(result.u[frames, i], axis=-1)
    deviation = np.linalg.norm(result.X[frames, i] - result.goals[frames, i], axis=-1)
    return np.column_stack([np.full(len(frames), i + 1), result.t[frames], speed, deviation])


def _gapped(pieces: list[np.ndarray], d: int) -> np.ndarray:
    """Point sequences joined into one array with a row of NaN (a gap) between them."""
    if not pieces:
        return np.zeros((0, d))
    gap = np.full((1, d), np.nan)
    return np.vstack([p for piece in pieces for p in (piece, gap)][:-1])


def _xy(points: np.ndarray) -> dict[str, np.ndarray]:
    """Plotly coordinates (``x``, ``y`` and in 3D ``z``) as arrays, NaN for a gap (written as
    ``null``, which plotly.js draws as a break)."""
    rounded = np.round(points, DIGITS)
    return {a: rounded[:, k] for k, a in enumerate("xyz"[: points.shape[1]])}


def _outlines_2d(world: World, margin: float) -> np.ndarray:
    """Every obstacle's outline (grown by ``margin``) as gapped rings."""
    from shapely.ops import unary_union

    from swarmfield.plot.figures import obstacle_outlines

    shapes = obstacle_outlines(world)
    if margin > 0 and shapes:
        merged = unary_union([g.buffer(margin, 32) for g in shapes])
        shapes = list(getattr(merged, "geoms", [merged]))
    return _gapped([np.asarray(g.exterior.coords) for g in shapes], 2)


def _links(result: Result, k: int) -> np.ndarray:
    X = result.X[k]
    return _gapped([X[[i, j]] for i, j in result.scenario.formation_model.edges], X.shape[1])


def _solids_3d(go: Any, world: World) -> list[Any]:
    """Spheres and boxes of a 3D world as grey surfaces and meshes."""
    traces = []
    u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 13j]
    grey = [[0, OBSTACLE_COLOUR], [1, OBSTACLE_COLOUR]]
    style = {"opacity": 0.45, "showscale": False, "hoverinfo": "skip", "showlegend": False}
    for shape in world.shapes:
        if isinstance(shape, Circles):
            for c, r in zip(shape.centers, shape.radii, strict=True):
                traces.append(
                    go.Surface(
                        x=c[0] + r * np.cos(u) * np.sin(v),
                        y=c[1] + r * np.sin(u) * np.sin(v),
                        z=c[2] + r * np.cos(v),
                        colorscale=grey,
                        name="obstacle",
                        **style,
                    )
                )
        elif isinstance(shape, Boxes):
            for lo, hi in zip(shape.lows, shape.highs, strict=True):
                corner = np.array([[(a >> b) & 1 for b in range(3)] for a in range(8)])
                p = lo + corner * (hi - lo)
                traces.append(
                    go.Mesh3d(
                        x=p[:, 0],
                        y=p[:, 1],
                        z=p[:, 2],
                        alphahull=0,
                        color=OBSTACLE_COLOUR,
                        name="obstacle",
                        **{k: style[k] for k in ("opacity", "hoverinfo", "showlegend")},
                    )
                )
    return traces


def _events(go: Any, result: Result, d: int) -> list[Any]:
    """Markers where each escape began (the trap) and where it ended (got out or gave up)."""
    starts, ends, start_text, end_text, end_kind = [], [], [], [], []
    for e in (e for e in result.events if e.get("kind") == "escape"):
        starts.append(np.asarray(e["trap"], dtype=float)[:d])
        start_text.append(f"UAV {e['uav']} trapped at t = {e['t_start']:.4g} s")
        if e.get("t_end") is not None:
            k = int(min(np.searchsorted(result.t, e["t_end"]), len(result.t) - 1))
            ends.append(result.X[k, e["uav"] - 1])
            end_text.append(f"UAV {e['uav']} {e['outcome']} at t = {e['t_end']:.4g} s")
            end_kind.append("escaped" if e["outcome"] == "escaped" else "failed")
    scatter = go.Scatter if d == 2 else go.Scatter3d
    which = 0 if d == 2 else 1
    traces = []
    for points, text, kinds, name in (
        (starts, start_text, ["start"] * len(starts), "escape start"),
        (ends, end_text, end_kind, "escape end"),
    ):
        if points:
            marker = {
                "symbol": [ESCAPE_SYMBOLS[k][which] for k in kinds],
                "color": "#ffffff",
                "size": 11 if d == 2 else 6,
                "line": {"color": "#000000", "width": 1.5},
            }
            traces.append(
                scatter(
                    **_xy(np.array(points)),
                    mode="markers",
                    marker=marker,
                    name=name,
                    text=text,
                    hovertemplate="%{text}<extra></extra>",
                )
            )
    return traces


def _flown_traces(go: Any, flown: Flown, colours: list[str]) -> list[Any]:
    """Each UAV's flown path, dashed in its colour, grouped with its planned path."""
    n, d = flown.X.shape[1:]
    scatter = go.Scatter if d == 2 else go.Scatter3d
    points = frame_indices(len(flown.t), min(PATH_POINTS, max(2, MAX_POSITIONS // n)))
    return [
        scatter(
            **_xy(flown.X[points, i]),
            mode="lines",
            line={"color": colours[i], "width": 2, "dash": "dash"},
            name=f"UAV {i + 1} flown",
            legendgroup=f"uav{i}",
            customdata=np.column_stack([np.full(len(points), i + 1), flown.t[points]]),
            hovertemplate=FLOWN_HOVER,
        )
        for i in range(n)
    ]


def replay_figure(result: Result, max_frames: int = MAX_FRAMES, flown: Flown | None = None) -> Any:
    """The replay of ``result`` as a plotly figure with frames, a slider and play/pause.

    Dynamic traces (updated by each frame): the obstacles and their zones when they move, the
    links and the UAV markers. Everything else is drawn once. ``flown`` paths (by default
    those in the run folder's ``track/``, when the result was read from a folder that has
    one) are drawn dashed beside the planned ones.
    """
    go, _ = _plotly()
    sc = result.scenario
    n, d = sc.n, sc.dim
    if flown is None:
        flown = flown_paths(result.folder, n, d)
    colours = uav_colours(n)
    frames = frame_indices(len(result.t), min(max_frames, max(2, MAX_POSITIONS // n)))
    scatter = go.Scatter if d == 2 else go.Scatter3d
    moving = sc.world.motion is not None
    rho0 = getattr(sc.planner, "rho0", 0.0)
    traces: list[Any] = []
    dynamic: list[int] = []

    def obstacles_at(t: float) -> list[Any]:
        world = sc.world.at(t)
        if d == 3:
            return _solids_3d(go, world)
        zone = go.Scatter(
            **_xy(_outlines_2d(world, rho0)),
            fill="toself",
            fillcolor=ZONE_COLOUR,
            line={"width": 0},
            mode="lines",
            name=f"influence zone (rho0 = {rho0:g})",
            hoverinfo="skip",
        )
        solid = go.Scatter(
            **_xy(_outlines_2d(world, 0.0)),
            fill="toself",
            fillcolor=OBSTACLE_COLOUR,
            line={"color": OBSTACLE_COLOUR, "width": 1},
            mode="lines",
            name="obstacle",
            hoverinfo="skip",
        )
        return [zone, solid] if rho0 > 0 else [solid]

    start = obstacles_at(float(result.t[0]))
    if moving:
        dynamic += list(range(len(start)))
    traces += start
    path_frames = frame_indices(len(result.t), min(PATH_POINTS, max(2, MAX_POSITIONS // n)))
    for i in range(n):
        traces.append(
            scatter(
                **_xy(result.X[path_frames, i]),
                mode="lines",
                line={"color": colours[i], "width": 3 if i == 0 else 2},
                name="UAV 1 (leader)" if i == 0 else f"UAV {i + 1}",
                legendgroup=f"uav{i}",
                customdata=_hover_data(result, path_frames, i),
                hovertemplate=HOVER,
            )
        )
    if flown is not None:
        traces += _flown_traces(go, flown, colours)
    f = sc.formation_model
    traces.append(
        scatter(
            **_xy(f.goal - f.offsets),
            mode="markers",
            marker={"symbol": "star" if d == 2 else "cross", "color": colours, "size": 12},
            name="goal slots",
            hoverinfo="skip",
        )
    )

    def moving_traces(k: int) -> list[Any]:
        link = scatter(
            **_xy(_links(result, k)),
            mode="lines",
            line={"color": LINK_COLOUR, "width": 1.5, "dash": "dash"},
            name="links",
            hoverinfo="skip",
        )
        uavs = scatter(
            **_xy(result.X[k]),
            mode="markers",
            marker={"color": colours, "size": 11 if d == 2 else 5, "line": {"width": 0}},
            name="UAVs",
            customdata=np.vstack([_hover_data(result, np.array([k]), i) for i in range(n)]),
            hovertemplate=HOVER,
        )
        return [link, uavs]

    dynamic += [len(traces), len(traces) + 1]
    traces += moving_traces(int(frames[0]))
    traces += _events(go, result, d)

    animation = []
    for k in frames:
        data = obstacles_at(float(result.t[k])) if moving else []
        animation.append(go.Frame(data=data + moving_traces(int(k)), traces=dynamic, name=str(k)))
    redraw = d == 3  # 3D traces are only redrawn whole
    play = {"frame": {"duration": 50, "redraw": redraw}, "fromcurrent": True}
    play["transition"] = {"duration": 0}
    steps = [
        {
            "method": "animate",
            "label": f"{result.t[k]:.3g}",
            "args": [
                [str(k)],
                {"mode": "immediate", "frame": {"duration": 0, "redraw": redraw}},
            ],
        }
        for k in frames
    ]
    title = (
        f"{html.escape(sc.name)}: {sc.planner.name}, {result.status}, t_end = {result.t_end:.4g} s"
    )
    if flown is not None:
        title += " (dashed: flown by the vehicle model)"
    fig = go.Figure(data=traces, frames=animation)
    fig.update_layout(
        title={"text": title, "font": {"size": 15}},
        template="plotly_white",
        legend={"x": 1.02, "y": 1, "xanchor": "left"},
        margin={"l": 60, "r": 20, "t": 60, "b": 20},
        updatemenus=[
            {
                "type": "buttons",
                "direction": "left",
                "x": 0,
                "y": -0.08,
                "xanchor": "left",
                "yanchor": "top",
                "buttons": [
                    {"label": "Play", "method": "animate", "args": [None, play]},
                    {
                        "label": "Pause",
                        "method": "animate",
                        "args": [
                            [None],
                            {"mode": "immediate", "frame": {"duration": 0, "redraw": redraw}},
                        ],
                    },
                ],
            }
        ],
        sliders=[
            {
                "active": 0,
                "x": 0.16,
                "len": 0.84,
                # plotly labels every k-th step, k chosen so the labels do not overlap, and
                # draws the others' ticks as minor ones: those go, or 2,000 merge into a bar
                "font": {"color": "#555", "size": 10},
                "ticklen": 4,
                "minorticklen": 0,
                "y": -0.05,
                "yanchor": "top",
                "currentvalue": {
                    "prefix": "t = ",
                    "suffix": " s",
                    "font": {"color": "#222", "size": 13},
                },
                "steps": steps,
            }
        ],
    )
    from swarmfield.plot.figures import view_extent

    lo, hi = view_extent(result)
    if d == 2:
        fig.update_xaxes(
            title_text="x", range=[lo[0], hi[0]], scaleanchor="y", scaleratio=1, constrain="domain"
        )
        fig.update_yaxes(title_text="y", range=[lo[1], hi[1]])
    else:  # equal scale on every axis, fixed while obstacles move
        span = hi - lo
        scene = {
            "aspectmode": "manual",
            "aspectratio": dict(zip("xyz", span / span.max(), strict=True)),
        }
        for a, name in enumerate("xyz"):
            scene[f"{name}axis"] = {"title": {"text": name}, "range": [lo[a], hi[a]]}
        fig.update_layout(scene=scene)
    return fig


def replay_html(result: Result, max_frames: int = MAX_FRAMES) -> str:
    """The replay page of ``result``: one HTML document with plotly.js inside."""
    _, pio = _plotly()
    page = pio.to_html(
        replay_figure(result, max_frames),
        include_plotlyjs=True,
        full_html=True,
        auto_play=False,
        default_height="100vh",
        div_id="replay",
        config={"displaylogo": False, "responsive": True, "scrollZoom": True},
    )
    title = f"<title>{html.escape(result.scenario.name)}: swarmfield replay</title>"
    fit = "<style>html, body { margin: 0; height: 100%; overflow: hidden; }</style>"
    return page.replace("<head>", f"<head>{title}{fit}", 1)


def write_replay(result: Result, out: str | Path, max_frames: int = MAX_FRAMES) -> Path:
    """Write the replay page of ``result`` to ``out`` (whole or not at all)."""
    from swarmfield.io.folders import write_file

    write_file(Path(out), replay_html(result, max_frames).encode("utf-8"))
    return Path(out)
