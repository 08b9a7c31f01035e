"""Moving obstacles: where each obstacle is at time ``t``, as a displacement from ``t = 0``.

An obstacle moves rigidly (translation only), either at a constant velocity or along
time-stamped waypoints of its reference point (a circle's or box's centre, the mean of a
polygon's vertices), linearly between them and holding the first point before the first time
and the last point after the last. [`World`][swarmfield.model.geometry.World] asks
[`Motion.displacement`][] for every obstacle at once.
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

    def extremes(self, until: float) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, each ``(m, d)``: every obstacle's smallest and largest displacement
        over ``[0, until]`` per axis. Motion is straight between waypoints, so the extremes
        are at ``0``, ``until`` and the waypoint times between; the cost is linear in the
        waypoints."""
        ends = self.velocity * until
        lo, hi = np.minimum(ends, 0.0), np.maximum(ends, 0.0)
        for track in self.tracks:
            inner = track.points[(track.times > 0.0) & (track.times < until)]
            here = np.vstack([inner, track.position(0.0), track.position(until)])
            lo[track.obstacle] = here.min(axis=0) - track.position(0.0)
            hi[track.obstacle] = here.max(axis=0) - track.position(0.0)
        return lo, hi
