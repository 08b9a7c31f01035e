"""Figures and animations of runs and scenarios; the only part of swarmfield that imports
matplotlib. ``import swarmfield`` does not import this package."""

from swarmfield.plot.animate import animate
from swarmfield.plot.field import field_map, local_minima
from swarmfield.plot.figures import (
    deviation,
    save_figure,
    save_run_figures,
    speed,
    trajectory,
    trajectory_3d,
    uav_colours,
    view_extent,
)
from swarmfield.plot.tracking import tracking_figure

__all__ = [
    "animate",
    "deviation",
    "field_map",
    "local_minima",
    "save_figure",
    "save_run_figures",
    "speed",
    "tracking_figure",
    "trajectory",
    "trajectory_3d",
    "uav_colours",
    "view_extent",
]
