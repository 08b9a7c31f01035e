"""Replay a run as a GIF or MP4: trails, formation links, UAV bodies to scale (when they have a
radius), obstacles and their zones (where they are at each frame, when they move) and a clock.

Frames are drawn one at a time into a writer (``grab_frame``): with ``imageio-ffmpeg``
installed (the ``video`` extra) every format is piped to its packaged ffmpeg and memory stays
flat however long the run; without it, GIFs are assembled by Pillow, which keeps the frames
until the end, so their number is capped at `PILLOW_MAX_FRAMES`.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation

from swarmfield.errors import OptionError, OutputError, install_command, missing_extra
from swarmfield.plot.figures import (
    draw_bodies,
    draw_obstacles,
    legend_outside,
    run_label,
    uav_colours,
    uav_label,
)
from swarmfield.results.result import Result

#: Most frames a Pillow-written GIF may hold (Pillow keeps them all in memory).
PILLOW_MAX_FRAMES = 600
#: Most frames of any animation (ten minutes at 20 fps).
MAX_FRAMES = 12_000
#: Most UAVs named one by one in an animation's legend; beyond, the followers share an entry.
LEGEND_UAVS = 10
#: The frame's margins around the axes in inches: left, bottom, right (the legend), top.
MARGINS = (0.75, 0.55, 1.55, 0.6)
#: The longer side of the axes in inches.
AXES_SIZE = 5.2


def _frame(span: np.ndarray) -> tuple[plt.Figure, plt.Axes]:
    """A figure whose axes, at equal scale over a data box of sides ``span``, fill it but for
    the margins of their labels, title and legend."""
    ratio = float(np.clip(span[1] / span[0], 0.3, 3.0))
    width, height = (AXES_SIZE, AXES_SIZE * ratio) if ratio <= 1 else (AXES_SIZE / ratio, AXES_SIZE)
    left, bottom, right, top = MARGINS
    size = (left + width + right, bottom + height + top)
    fig = plt.figure(figsize=size)
    ax = fig.add_axes((left / size[0], bottom / size[1], width / size[0], height / size[1]))
    ax.set_aspect("equal", adjustable="datalim")
    return fig, ax


def _writer(path: Path, fps: int, frames: int) -> animation.AbstractMovieWriter:
    try:
        import imageio_ffmpeg
    except ImportError:
        if path.suffix.lower() != ".gif":
            what = f"{path.name}: writing {path.suffix} needs ffmpeg"
            raise missing_extra(what, "video") from None
        if frames > PILLOW_MAX_FRAMES:
            raise OptionError(
                f"{frames} frames: a GIF without ffmpeg holds at most {PILLOW_MAX_FRAMES}; lower "
                f"--fps, raise --speed, or {install_command('video')}"
            ) from None
        return animation.PillowWriter(fps=fps)
    plt.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    extra = ["-loop", "0"] if path.suffix.lower() == ".gif" else ["-pix_fmt", "yuv420p"]
    return animation.FFMpegWriter(fps=fps, extra_args=extra)


def frame_times(result: Result, fps: int, speed: float) -> np.ndarray:
    """Simulated time of every video frame: ``speed`` simulated seconds per second of video."""
    count = np.floor(result.t[-1] / speed * fps) + 1
    if not count <= MAX_FRAMES:
        raise OptionError(
            f"--speed: {speed:g} simulated s per video second gives {count:.3g} frames at {fps} "
            f"fps, over the limit of {MAX_FRAMES:,}; raise --speed or lower --fps"
        )
    return np.minimum(np.arange(int(count)) * speed / fps, result.t[-1])


def animate(
    result: Result,
    out: str | Path,
    fps: int = 20,
    speed: float | None = None,
    trail: float | None = None,
    dpi: int = 90,
) -> int:
    """Write an animation of a 2D run (the x-y projection of a 3D one).

    Parameters
    ----------
    out
        ``.gif`` or ``.mp4`` file.
    fps
        Frames per second of video.
    speed
        Simulated seconds per second of video; default: the whole run in 8 s.
    trail
        Seconds of path drawn behind each UAV; default: all of it.

    Returns
    -------
    int
        Number of frames written.
    """
    path = Path(out)
    if fps < 1:
        raise OptionError(f"fps: must be at least 1, got {fps}")
    speed = speed if speed is not None else max(result.t[-1], 1e-9) / 8.0
    if not speed > 0:
        raise OptionError(f"speed: must be positive, got {speed}")
    times = frame_times(result, fps, speed)
    writer = _writer(path, fps, len(times))
    sc = result.scenario
    lo = result.X[..., :2].min(axis=(0, 1)) - 1.0
    hi = result.X[..., :2].max(axis=(0, 1)) + 1.0
    if sc.world.moving:  # keep every moving obstacle in view for the whole run
        swept = sc.world.swept_bounds(result.t_end)
        if swept is not None:
            lo, hi = np.minimum(lo, swept[0][:2] - 1.0), np.maximum(hi, swept[1][:2] + 1.0)
    fig, ax = _frame(hi - lo)
    obstacles = draw_obstacles(ax, sc)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    colours = uav_colours(sc.n)
    f = sc.formation_model
    goals = ax.scatter(
        *(f.goal - f.offsets)[:, :2].T, c=colours, marker="*", s=70, zorder=3, label="goal slots"
    )
    trails = [
        ax.plot([], [], color=c, lw=1.4 if i == 0 else 0.9, label=uav_label(i))[0]
        for i, c in enumerate(colours)
    ]
    links = [ax.plot([], [], color="0.4", lw=0.8, ls="--")[0] for _ in f.edges]
    dots = ax.scatter(*result.X[0, :, :2].T, c=colours, s=30, zorder=5)
    bodies = draw_bodies(ax, sc, result.X[0], colours)
    with_body = np.flatnonzero(sc.radius > 0)
    if sc.n > LEGEND_UAVS:  # the leader and one entry for the others
        trails[1].set_label(f"UAV 2-{sc.n}")
        named = trails[:2]
    else:
        named = trails
    legend_outside(ax, handles=[*named, goals])
    heading = f"{run_label(sc)}, {result.status.value}"
    frames = np.searchsorted(result.t, times).clip(0, len(result.t) - 1)
    # Written under a temporary name with a lower-case suffix (ffmpeg and matplotlib pick
    # the format from it), then renamed: the animation appears whole or not at all.
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix.lower()}")
    try:
        with writer.saving(fig, str(tmp), dpi):
            for t, k in zip(times, frames, strict=True):
                first = 0 if trail is None else int(np.searchsorted(result.t, t - trail))
                for i, line in enumerate(trails):
                    line.set_data(result.X[first : k + 1, i, 0], result.X[first : k + 1, i, 1])
                for line, (i, j) in zip(links, f.edges, strict=True):
                    line.set_data(result.X[k, [i, j], 0], result.X[k, [i, j], 1])
                if sc.world.moving:  # redraw the obstacles where they are at this frame
                    for patch in (*obstacles[0], *obstacles[1]):
                        patch.remove()
                    obstacles = draw_obstacles(ax, sc, t=float(t))
                dots.set_offsets(result.X[k, :, :2])
                for body, i in zip(bodies, with_body, strict=True):
                    body.set_center(tuple(result.X[k, i, :2]))
                ax.set_title(f"{heading}\nt = {t:.3f} s", fontsize=9)
                writer.grab_frame()
        os.replace(tmp, path)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from None
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return len(times)
