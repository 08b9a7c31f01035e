"""Moving obstacles: where each obstacle is at time ``t``, as a displacement from ``t = 0``.

An obstacle moves rigidly (translation only), either at a constant velocity or along
time-stamped waypoints of its reference point (a circle's or box's centre, the mean of a
polygon's vertices), linearly between them and holding the first point before the first time
and the last point after the last. :class:`~swarmfield.geometry.World` asks
:meth:`Motion.displacement` for every obstacle at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Track:
    """Waypoints of one obstacle's reference point.

    Attributes
    ----------
    obstacle
        The obstacle's index (scenario order).
    times
        ``(k,)`` increasing times, ``k >= 1``.
    points
        ``(k, d)`` positions at those times.
    """

    obstacle: int
    times: np.ndarray
    points: np.ndarray

    def position(self, t: float) -> np.ndarray:
        """``(d,)``: the reference point at ``t``, piecewise linear, held before and after."""
        return np.array([np.interp(t, self.times, axis) for axis in self.points.T])


@dataclass(frozen=True)
class Motion:
    """How the obstacles of a world move.

    Attributes
    ----------
    velocity
        ``(m, d)`` constant velocities (zero for obstacles that do not move this way).
    tracks
        The obstacles that follow waypoints.
    """

    velocity: np.ndarray
    tracks: tuple[Track, ...]

    def displacement(self, t: float) -> np.ndarray:
        """``(m, d)``: every obstacle's translation from where it is at ``t = 0``."""
        out = self.velocity * t
        for track in self.tracks:
            out[track.obstacle] = track.position(t) - track.position(0.0)
        return out

    def turns(self, until: float) -> np.ndarray:
        """Times in ``[0, until]`` at which some obstacle's motion can change direction
        (``0``, ``until`` and the waypoint times between); between two of them every obstacle
        moves in a straight line, so its extreme positions are at these times."""
        inner = [t for track in self.tracks for t in track.times if 0.0 < t < until]
        return np.unique(np.array([0.0, until, *inner]))
