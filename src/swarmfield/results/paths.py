"""Shortest obstacle-free paths in 2D, the yardstick of the ``path_ratio`` metric.

The obstacles are grown by a small margin and merged (shapely); the shortest path between two
points of the free space then runs straight between convex corners of the grown outlines, so
it is the shortest path in the visibility graph of those corners plus the two end points
(Dijkstra, `scipy.sparse.csgraph.dijkstra`), of which only the edges tangent to the
outlines at their corners can carry a shortest path (the reduced visibility graph), so only
those are tested for sight. Circles are replaced by circumscribed
polygons, so the estimate is never shorter than the true shortest path round the grown
obstacles, and exceeds it by at most ``1 / cos(pi / 32) - 1``, about 0.5 %, on an arc.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra
from shapely.ops import unary_union

from swarmfield.model.geometry import World

#: How far the obstacles are grown, in scene units; the same as the trap scenarios' guard.
PATH_MARGIN = 0.05
#: Most convex corners the visibility graph is built over (its pairs grow as the square).
MAX_CORNERS = 3_000
#: Tolerance of the visibility test: a segment may graze a grown outline by this much.
_GRAZE = 1e-9


def _convex_corners(merged: shapely.Geometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices of the merged outlines where the obstacle is locally convex, ``(k, 2)``, with
    the vertex before and the vertex after each on its outline (both ``(k, 2)``).

    A shortest path bends only at such corners (it wraps round an obstacle, never into a
    dent), so the other vertices are left out of the graph.
    """
    corners, before, after = [], [], []
    for poly in getattr(merged, "geoms", [merged]):
        rings = [shapely.geometry.polygon.orient(poly, 1.0).exterior]
        rings += list(shapely.geometry.polygon.orient(poly, 1.0).interiors)
        for k, ring in enumerate(rings):
            v = np.asarray(ring.coords)[:-1]
            prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
            a, b = v - prev, nxt - v
            turn = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
            # The exterior runs counter-clockwise (left turns are convex), holes clockwise.
            keep = turn > 0 if k == 0 else turn < 0
            corners.append(v[keep])
            before.append(prev[keep])
            after.append(nxt[keep])
    if not corners:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2))
    return np.vstack(corners), np.vstack(before), np.vstack(after)


def _tangent(
    corner: np.ndarray, before: np.ndarray, after: np.ndarray, to: np.ndarray
) -> np.ndarray:
    """Whether the line from each corner towards ``to`` touches its outline there without
    entering it: both neighbours of the corner on one side of the line (or on it). A
    shortest path leaves a corner only along such a line (else a path hugging the outline
    is shorter), so no other edge can be on one (the reduced visibility graph)."""
    way = to - corner
    side_before = way[:, 0] * (before - corner)[:, 1] - way[:, 1] * (before - corner)[:, 0]
    side_after = way[:, 0] * (after - corner)[:, 1] - way[:, 1] * (after - corner)[:, 0]
    scale = np.einsum("ij,ij->i", way, way) + 1.0
    return side_before * side_after >= -_GRAZE * scale


def _visible(merged_core: shapely.Geometry, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each segment ``a[k] -> b[k]`` stays out of the (slightly shrunk) obstacles."""
    segments = shapely.linestrings(np.stack([a, b], axis=1))
    return ~shapely.intersects(merged_core, segments)


def shortest_paths(
    world: World, starts: np.ndarray, ends: np.ndarray, margin: float = PATH_MARGIN
) -> np.ndarray:
    """Length of the shortest path from each start to its end round the grown obstacles.

    Parameters
    ----------
    world
        2D obstacles.
    starts, ends
        ``(p, 2)`` end points. Where one lies within ``margin`` of an obstacle, the margin is
        reduced to half its clearance, so every end point is in the free space.
    margin
        How far the obstacles are grown.

    Returns
    -------
    numpy.ndarray
        ``(p,)`` lengths; ``inf`` where no obstacle-free path exists.

    Raises
    ------
    ValueError
        The world has more than `MAX_CORNERS` convex corners (the graph is quadratic).
    """
    starts, ends = np.asarray(starts, float), np.asarray(ends, float)
    if world.dim != 2:
        raise ValueError("shortest_paths: 2D worlds only")
    straight = np.linalg.norm(ends - starts, axis=1)
    if world.n_obstacles == 0:
        return straight
    clearance = world.clearance(np.vstack([starts, ends]))
    margin = float(min(margin, 0.5 * clearance.min()))
    merged = unary_union([o for s in world.shapes for o in s.outlines(margin)])
    core = merged.buffer(-_GRAZE)
    shapely.prepare(core)
    corners, before, after = _convex_corners(merged)
    k = corners.shape[0]
    if k > MAX_CORNERS:
        raise ValueError(f"{k} obstacle corners, over the {MAX_CORNERS:,} the graph allows")
    # One graph for every pair: corners both ways, each start to the corners it sees, the
    # corners each end sees to it, and each start straight to its end where that is clear.
    # Starts have no way in and ends no way out, so no path runs through another pair's.
    # Only edges tangent at their corners (`_tangent`) are tested for sight.
    p = starts.shape[0]
    i, j = np.triu_indices(k, 1)
    tangent = _tangent(corners[i], before[i], after[i], corners[j])
    tangent &= _tangent(corners[j], before[j], after[j], corners[i])
    i, j = i[tangent], j[tangent]
    see = _visible(core, corners[i], corners[j])
    i, j = i[see], j[see]
    pair, corner = np.repeat(np.arange(p), k), np.tile(np.arange(k), p)
    c, b, a = corners[corner], before[corner], after[corner]
    from_start = _tangent(c, b, a, starts[pair])
    from_start[from_start] = _visible(core, starts[pair][from_start], c[from_start])
    to_end = _tangent(c, b, a, ends[pair])
    to_end[to_end] = _visible(core, ends[pair][to_end], c[to_end])
    direct = np.flatnonzero(_visible(core, starts, ends))
    rows = np.concatenate([i, j, k + pair[from_start], corner[to_end], k + direct])
    cols = np.concatenate([j, i, corner[from_start], k + p + pair[to_end], k + p + direct])
    nodes = np.vstack([corners, starts, ends])
    weight = np.linalg.norm(nodes[rows] - nodes[cols], axis=1)
    graph = csr_array((weight, (rows, cols)), shape=(k + 2 * p, k + 2 * p))
    dist = dijkstra(graph, directed=True, indices=k + np.arange(p))
    return dist[np.arange(p), k + p + np.arange(p)]
