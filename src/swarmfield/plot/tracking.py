"""The figure of a tracked run: planned paths against flown ones, and the tracking error.

It takes arrays (and the scenario, for its obstacles), not the tracking itself, so that this
layer knows nothing of how the paths were flown ([`swarmfield.flight.track`][] calls it).
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from swarmfield.model.scenario import Scenario
from swarmfield.plot.figures import draw_obstacles, legend_outside, uav_colours


def tracking_figure(
    scenario: Scenario,
    t: np.ndarray,
    planned: np.ndarray,
    flown: np.ndarray,
    error: np.ndarray,
    title: str = "",
) -> tuple[Figure, dict[str, Any]]:
    """Planned (solid) and flown (dashed) paths over the obstacles where they are at
    ``t = 0``, seen from above and framed on the paths, beside each UAV's tracking error
    over time.

    Parameters
    ----------
    scenario
        The run's scenario (its obstacles and UAV count).
    t
        ``(T,)`` sample times, seconds.
    planned, flown
        ``(T, n, d)`` positions in scenario units; 3D runs are drawn in the x-y plane.
    error
        ``(T, n)`` distance of the flown from the planned position, metres.
    title
        The figure's title.

    Returns
    -------
    Figure, dict
        The figure, and its artists: ``planned`` and ``flown`` (a line per UAV each),
        ``error`` (a line per UAV) and ``obstacles``.
    """
    fig, (top, err) = plt.subplots(1, 2, figsize=(13, 4.8), width_ratios=(1.2, 1))
    patches, _ = draw_obstacles(top, scenario, zones=False)
    colours = uav_colours(scenario.n)
    planned_lines, flown_lines, error_lines = [], [], []
    for i in range(scenario.n):
        name = "UAV 1 (leader)" if i == 0 else f"UAV {i + 1}"
        planned_lines += top.plot(
            planned[:, i, 0], planned[:, i, 1], color=colours[i], lw=1.0, zorder=4
        )
        flown_lines += top.plot(
            flown[:, i, 0], flown[:, i, 1], color=colours[i], lw=1.0, ls="--", zorder=4
        )
        error_lines += err.plot(t, error[:, i], color=colours[i], lw=1.0, label=name)
    top.plot([], [], color="0.3", lw=1.0, label="planned")
    top.plot([], [], color="0.3", lw=1.0, ls="--", label="flown")
    points = np.concatenate([planned[..., :2], flown[..., :2]]).reshape(-1, 2)
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 0.15 * max(float((hi - lo).max()), 1e-9)
    top.set_xlim(lo[0] - pad, hi[0] + pad)
    top.set_ylim(lo[1] - pad, hi[1] + pad)
    top.set_aspect("equal")
    top.set_xlabel("x")
    top.set_ylabel("y")
    top.legend(fontsize=7, loc="best")
    err.set_xlabel("t (s)")
    err.set_ylabel("|flown - planned| (m)")
    err.set_ylim(bottom=0.0)
    err.grid(True, lw=0.4, alpha=0.5)
    legend_outside(err)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig, {
        "planned": planned_lines,
        "flown": flown_lines,
        "error": error_lines,
        "obstacles": patches,
    }
