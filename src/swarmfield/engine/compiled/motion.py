"""Moving obstacles in the compiled engine: [`swarmfield.model.motion`][]'s displacements and
[`World.at`][swarmfield.model.geometry.World.at]'s translated obstacles, written into the kernel's
obstacle tuple in place.

A run with moving obstacles carries, beside its obstacle tuple, a motion tuple
([`motion_arrays`][]): the step times as the numpy loop computes them, each obstacle's velocity and
waypoints in the tuple's order (circles, boxes, polygons), and the tuple's arrays at ``t = 0``.
[`place`][] moves the obstacles to a time with numpy's arithmetic (the velocity times ``t``, or
``np.interp`` of the waypoints less the point at ``t = 0``, then each shape's
[`moved`][swarmfield.model.geometry.Shape.moved] and the edges as
[`Polygon`][swarmfield.model.geometry.Polygon] derives them), so both engines measure against the
same obstacles to the bit. The grid of [`swarmfield.engine.compiled.shapes`][] is not used for such
a run (it bins the obstacles where they are at ``t = 0``).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from swarmfield.engine.compiled.shapes import (
    BOX,
    CENTRE,
    CIRC,
    EDGE,
    EDGE_A,
    EDGE_AB,
    EDGE_AB2,
    EDGE_B,
    HALF,
    HIGH,
    LOW,
    PPTR,
    inline,
    lean,
)

if TYPE_CHECKING:
    from swarmfield.model.geometry import World
    from swarmfield.model.scenario import Scenario

#: Positions in the motion tuple: the step times ``(T,)`` (empty for a world that does not
#: move); velocities ``(m, d)``; each obstacle's first waypoint ``(m + 1,)``; waypoint times
#: ``(w,)`` and points ``(w, d)``; each waypoint obstacle's point at ``t = 0`` ``(m, d)``;
#: the obstacle tuple's circles, boxes and polygon edges at ``t = 0``.
TIMES, VELOCITY, TRACK_PTR, TRACK_T, TRACK_P, TRACK_ZERO, CIRC0, BOX0, EDGE0 = range(9)


def kernel_order(world: World) -> np.ndarray:
    """The scenario index of each obstacle in the kernel's order (`World.kind_order`,
    as [`swarmfield.engine.compiled.shapes.obstacle_arrays`][] stacks them)."""
    spans = [np.arange(world.offsets[k], world.offsets[k + 1]) for k in world.kind_order]
    return np.concatenate(spans).astype(np.intp) if spans else np.zeros(0, dtype=np.intp)


def motion_arrays(
    scenario: Scenario, obs: tuple[np.ndarray, ...], max_steps: int
) -> tuple[np.ndarray, ...]:
    """The motion tuple of ``scenario``, run for up to ``max_steps`` steps, beside its obstacle
    tuple ``obs`` (which [`place`][] then changes in place); a world that does not move gets
    empty arrays."""
    motion, d = scenario.world.motion, scenario.dim
    if motion is None:
        return _still(d)
    order = kernel_order(scenario.world)
    m = order.shape[0]
    tracks = {track.obstacle: track for track in motion.tracks}
    ptr = np.zeros(m + 1, dtype=np.int64)
    zero = np.zeros((m, d))
    times, points = [np.zeros(0)], [np.zeros((0, d))]
    for j, k in enumerate(order):
        track = tracks.get(int(k))
        if track is not None:
            times.append(track.times)
            points.append(track.points)
            zero[j] = track.position(0.0)
        ptr[j + 1] = ptr[j] + (0 if track is None else track.times.shape[0])
    steps = step_times(scenario.sim.dt, 1, max_steps + 1)  # the safety filter reads k + 1
    return (
        steps, motion.velocity[order], ptr, np.concatenate(times), np.vstack(points), zero,
        obs[CIRC].copy(), obs[BOX].copy(), obs[EDGE].copy(),
    )  # fmt: skip


@functools.lru_cache(maxsize=4)
def _still(d: int) -> tuple[np.ndarray, ...]:
    """The motion tuple of a world that does not move (shared: nothing writes to it; its
    times are read-only like [`step_times`][]', so the kernel has one signature)."""
    none = np.zeros(0)
    none.flags.writeable = False
    return (
        none, np.zeros((0, d)), np.zeros(1, dtype=np.int64), np.zeros(0),
        np.zeros((0, d)), np.zeros((0, d)), np.zeros((0, d + 1)), np.zeros((4, 0, d)),
        np.zeros((4, 0, d)),
    )  # fmt: skip


@functools.lru_cache(maxsize=8)
def step_times(dt: float, every: int, max_steps: int) -> np.ndarray:
    """The times of the steps ``0, every, 2 every, ...`` up to ``max_steps`` as the numpy
    loop computes them (``round(k * dt, 12)``: Python's correctly rounded ``round``; numba's
    differs in the last bit), computed once for a batch of runs; read-only."""
    times = np.array([round(k * dt, 12) for k in range(0, max_steps + 1, every)])
    times.flags.writeable = False
    return times


@inline
def _interp(t, times, points, first, end, a):
    """``np.interp(t, times[first:end], points[first:end, a])`` with numpy's arithmetic."""
    last = end - 1
    if t < times[first]:
        return points[first, a]
    if t >= times[last]:
        return points[last, a]
    j = first
    while times[j + 1] <= t:
        j += 1
    if times[j] == t:
        return points[j, a]
    slope = (points[j + 1, a] - points[j, a]) / (times[j + 1] - times[j])
    return slope * (t - times[j]) + points[j, a]


@inline
def _shift(mo, j, a, t):
    """Obstacle ``j``'s displacement along axis ``a`` at ``t``
    ([`Motion.displacement`][swarmfield.model.motion.Motion.displacement])."""
    ptr = mo[TRACK_PTR]
    if ptr[j + 1] == ptr[j]:
        return mo[VELOCITY][j, a] * t
    return _interp(t, mo[TRACK_T], mo[TRACK_P], ptr[j], ptr[j + 1], a) - mo[TRACK_ZERO][j, a]


@lean
def place(obs, mo, k):
    """Move the obstacles of ``obs`` to where they are at step ``k``
    ([`World.at`][swarmfield.model.geometry.World.at])."""
    t = mo[TIMES][k]
    circ, box, edge, ptr = obs[CIRC], obs[BOX], obs[EDGE], obs[PPTR]
    circ0, box0, edge0 = mo[CIRC0], mo[BOX0], mo[EDGE0]
    mc, mb = circ.shape[0], box.shape[1]
    d = circ.shape[1] - 1
    for j in range(mc):
        for a in range(d):
            circ[j, a] = circ0[j, a] + _shift(mo, j, a, t)
    for j in range(mb):
        for a in range(d):
            off = _shift(mo, mc + j, a, t)
            low, high = box0[LOW, j, a] + off, box0[HIGH, j, a] + off
            box[LOW, j, a], box[HIGH, j, a] = low, high
            box[CENTRE, j, a], box[HALF, j, a] = (low + high) / 2, (high - low) / 2
    for p in range(ptr.shape[0] - 1):
        for a in range(2):
            off = _shift(mo, mc + mb + p, a, t)
            for e in range(ptr[p], ptr[p + 1]):
                edge[EDGE_A, e, a] = edge0[EDGE_A, e, a] + off
                edge[EDGE_B, e, a] = edge0[EDGE_B, e, a] + off
        for e in range(ptr[p], ptr[p + 1]):
            ab2 = 0.0
            for a in range(2):
                ab = edge[EDGE_B, e, a] - edge[EDGE_A, e, a]
                edge[EDGE_AB, e, a] = ab
                ab2 += ab * ab
            for a in range(2):
                edge[EDGE_AB2, e, a] = ab2
