"""Shortest obstacle-free routes: the yardstick of the ``path_ratio`` metric and the routes of
``planner.guidance`` ([`swarmfield.method.guidance`][]).

In 2D the obstacles are grown by a margin and merged (shapely); the shortest path between two
points of the free space then runs straight between convex corners of the grown outlines, so
it is the shortest path in the visibility graph of those corners plus the two end points
(Dijkstra, `scipy.sparse.csgraph.dijkstra`), of which only the edges tangent to the
outlines at their corners can carry a shortest path (the reduced visibility graph), so only
those are tested for sight. Circles are replaced by circumscribed
polygons, so the estimate is never shorter than the true shortest path round the grown
obstacles, and exceeds it by at most ``1 / cos(pi / 32) - 1``, about 0.5 %, on an arc.

In 3D, and in 2D worlds with more than `MAX_CORNERS` convex corners, the route is searched on
a grid ([`grid_route`][]): `GRID_CELLS` cells along the scene's longest side, neighbours
joined in every direction (8 in 2D, 26 in 3D) where the straight step between them keeps the
margin, Dijkstra from the start's cell to the end's, then shortened by string pulling (each
point joined to the farthest later one in sight). The result is an obstacle-free path, so
its length is never shorter than the shortest one; a passage narrower than about a cell may
be missed (then the route is longer, or none is found).
"""

from __future__ import annotations

import itertools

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
#: Grid cells along the scene's longest side for a grid search, by dimension.
GRID_CELLS = {2: 160, 3: 48}
#: Most start-end pairs [`shortest_paths`][] searches on the grid (one search each).
MAX_GRID_PAIRS = 100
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


class TooManyCorners(ValueError):
    """The visibility graph would have more than `MAX_CORNERS` corners."""


def _end_margin(world: World, points: np.ndarray, margin: float) -> float:
    """``margin``, reduced to half the smallest clearance of ``points`` so that they all lie in
    the free space."""
    clearance = world.clearance(points)
    return float(min(margin, 0.5 * clearance.min()))


def _visibility(
    world: World, starts: np.ndarray, ends: np.ndarray, margin: float
) -> tuple[csr_array, np.ndarray, int]:
    """The reduced visibility graph of ``starts`` and ``ends`` (``(p, 2)``) round the
    obstacles grown by ``margin``: nodes are the ``k`` convex corners, then the starts, then
    the ends; returns the graph, the nodes and ``k``.

    One graph for every pair: corners both ways, each start to the corners it sees, the
    corners each end sees to it, and each start straight to its end where that is clear.
    Starts have no way in and ends no way out, so no path runs through another pair's. Only
    edges tangent at their corners (`_tangent`) are tested for sight.
    """
    merged = unary_union([o for s in world.shapes for o in s.outlines(margin)])
    core = merged.buffer(-_GRAZE)
    shapely.prepare(core)
    corners, before, after = _convex_corners(merged)
    k = corners.shape[0]
    if k > MAX_CORNERS:
        raise TooManyCorners(f"{k} obstacle corners, over the {MAX_CORNERS:,} the graph allows")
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
    return csr_array((weight, (rows, cols)), shape=(k + 2 * p, k + 2 * p)), nodes, k


def _walk(predecessors: np.ndarray, source: int, target: int) -> list[int] | None:
    """The nodes of Dijkstra's path from ``source`` to ``target``, or ``None`` without one."""
    if source != target and predecessors[target] < 0:
        return None
    path = [target]
    while path[-1] != source:
        path.append(int(predecessors[path[-1]]))
    return path[::-1]


def _length(points: np.ndarray) -> float:
    """Length of the polyline through ``points`` (``(m, d)``)."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def grid_route(
    world: World, start: np.ndarray, end: np.ndarray, margin: float, cells: int | None = None
) -> np.ndarray | None:
    """An obstacle-free route from ``start`` to ``end`` keeping ``margin`` from the obstacles,
    found on a grid (see the module docstring), ``(m, d)`` from ``start`` to ``end``; ``None``
    where the grid holds none. ``cells`` along the longest side (`GRID_CELLS` by default)."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    d = start.shape[0]
    cells = GRID_CELLS[d] if cells is None else cells
    if bool(world.segments_clear(start[None], end[None], margin)[0]):
        return np.stack([start, end])
    lo, hi = np.minimum(start, end), np.maximum(start, end)
    box = world.bounds()
    if box is not None:
        lo, hi = np.minimum(lo, box[0]), np.maximum(hi, box[1])
    size = float((hi - lo).max()) / cells
    pad = 2 * size + margin
    lo, hi = lo - pad, hi + pad
    shape = np.maximum(np.ceil((hi - lo) / size).astype(int), 1) + 1
    axes = [lo[a] + size * np.arange(shape[a]) for a in range(d)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
    free = world.clearance(centres) > margin
    index = np.arange(centres.shape[0]).reshape(shape)
    rows, cols = [], []
    steps = [s for s in itertools.product((-1, 0, 1), repeat=d) if any(s) and s > (0,) * d]
    for step in steps:
        # cells c and c + step, both inside the grid
        here = tuple(slice(max(0, -s), shape[a] - max(0, s)) for a, s in enumerate(step))
        there = tuple(slice(max(0, s), shape[a] - max(0, -s)) for a, s in enumerate(step))
        a, b = index[here].ravel(), index[there].ravel()
        both = free[a] & free[b]
        a, b = a[both], b[both]
        mid = world.clearance(0.5 * (centres[a] + centres[b])) > margin
        rows.append(a[mid])
        cols.append(b[mid])
    # the ends join the free cells of their own cell's neighbourhood that they see
    ends = np.stack([start, end])
    near = np.rint((ends - lo) / size).astype(int)
    joins = []
    for e in range(2):
        around = [np.clip(near[e, a] + np.arange(-1, 2), 0, shape[a] - 1) for a in range(d)]
        cand = np.unique(index[np.ix_(*around)].ravel())
        cand = cand[free[cand]]
        seen = world.segments_clear(np.repeat(ends[e : e + 1], cand.size, 0), centres[cand], margin)
        joins.append(cand[seen])
    m = centres.shape[0]
    r = np.concatenate([*rows, np.full(joins[0].size, m), joins[1]])
    c = np.concatenate([*cols, joins[0], np.full(joins[1].size, m + 1)])
    nodes = np.vstack([centres, ends])
    w = np.linalg.norm(nodes[r] - nodes[c], axis=1)
    # the grid's links both ways; the start only out, the end only in
    grid = r < m
    grid &= c < m
    rr = np.concatenate([r, c[grid]])
    cc = np.concatenate([c, r[grid]])
    graph = csr_array((np.concatenate([w, w[grid]]), (rr, cc)), shape=(m + 2, m + 2))
    _, pred = dijkstra(graph, directed=True, indices=m, return_predecessors=True)
    walk = _walk(pred, m, m + 1)
    if walk is None:
        return None
    return _pulled(world, nodes[walk], margin)


def _pulled(world: World, points: np.ndarray, margin: float) -> np.ndarray:
    """String pulling: from each kept point, straight to the farthest later point in sight
    (a segment keeping ``margin``), so the route keeps only the corners it needs."""
    kept = [0]
    while kept[-1] < points.shape[0] - 1:
        here = kept[-1]
        later = np.arange(here + 1, points.shape[0])
        seen = world.segments_clear(np.repeat(points[here : here + 1], later.size, 0),
                                    points[later], margin)  # fmt: skip
        seen[0] = True  # the next grid point is joined by a checked link
        kept.append(int(later[np.flatnonzero(seen)[-1]]))
    return points[kept]


def route(world: World, start: np.ndarray, end: np.ndarray, margin: float) -> np.ndarray | None:
    """The shortest route from ``start`` to ``end`` round the obstacles grown by ``margin``
    (reduced where an end is closer, as in [`shortest_paths`][]), ``(m, d)`` from ``start``
    to ``end``: the visibility graph in 2D, the grid beyond `MAX_CORNERS` corners and in 3D;
    ``None`` where there is none."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    if world.n_obstacles == 0:
        return np.stack([start, end])
    ends = np.stack([start, end])
    margin = _end_margin(world, ends, margin)
    if world.dim == 2:
        try:
            graph, nodes, k = _visibility(world, ends[:1], ends[1:], margin)
        except TooManyCorners:
            pass
        else:
            _, pred = dijkstra(graph, directed=True, indices=k, return_predecessors=True)
            walk = _walk(pred, k, k + 1)
            return None if walk is None else nodes[walk]
    return grid_route(world, start, end, margin)


def shortest_paths(
    world: World, starts: np.ndarray, ends: np.ndarray, margin: float = PATH_MARGIN
) -> np.ndarray:
    """Length of the shortest path from each start to its end round the grown obstacles.

    Parameters
    ----------
    world
        2D or 3D obstacles.
    starts, ends
        ``(p, d)`` end points. Where one lies within ``margin`` of an obstacle, the margin is
        reduced to half its clearance, so every end point is in the free space.
    margin
        How far the obstacles are grown.

    Returns
    -------
    numpy.ndarray
        ``(p,)`` lengths; ``inf`` where no obstacle-free path exists (or, on the grid, none
        was found).

    Raises
    ------
    ValueError
        A grid search would be needed for more than `MAX_GRID_PAIRS` pairs.
    """
    starts, ends = np.asarray(starts, float), np.asarray(ends, float)
    straight = np.linalg.norm(ends - starts, axis=1)
    if world.n_obstacles == 0:
        return straight
    margin = _end_margin(world, np.vstack([starts, ends]), margin)
    if world.dim == 2:
        try:
            graph, _, k = _visibility(world, starts, ends, margin)
        except TooManyCorners:
            pass
        else:
            p = starts.shape[0]
            dist = dijkstra(graph, directed=True, indices=k + np.arange(p))
            return dist[np.arange(p), k + p + np.arange(p)]
    if starts.shape[0] > MAX_GRID_PAIRS:
        raise ValueError(f"{starts.shape[0]} paths on the grid, over the {MAX_GRID_PAIRS} allowed")
    out = np.empty(starts.shape[0])
    for q in range(starts.shape[0]):
        way = grid_route(world, starts[q], ends[q], margin)
        out[q] = np.inf if way is None else _length(way)
    return out
