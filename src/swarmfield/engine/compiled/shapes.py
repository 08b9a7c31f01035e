"""Obstacle geometry for the compiled engine: [`swarmfield.model.geometry`][]'s answers, one point
at a time, numba-compiled.

Every function repeats the arithmetic of its numpy counterpart (named in its docstring) in
the same order, so both engines measure a pair to the bit. Obstacles travel as one tuple of
seven arrays ([`obstacle_arrays`][]): circles or spheres, boxes, then polygons (2D, one row
per edge), and a uniform grid of their bounding spheres for culling ([`grid`][]). Obstacle
``j`` counts circles first, then boxes, then polygons. The tuple is kept short because every
call that passes it to a [`jit`][] kernel updates the reference count of each of its arrays.
"""

from __future__ import annotations

import hashlib
import itertools
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from swarmfield.model import geometry
from swarmfield.model.geometry import (
    EXACT_FIRST_OBSTACLES,
    SEGMENT_LEAST_ADVANCE,
    Boxes,
    Circles,
    Polygon,
)

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

try:
    import numba
except ImportError:  # pragma: no cover - exercised where the extra is absent
    numba = None

#: The modules whose code or constants the compiled kernels hold.
KERNEL_SOURCES = (
    "engine/compiled/loop.py", "engine/compiled/shapes.py", "engine/compiled/fields.py",
    "engine/compiled/escape.py", "engine/compiled/motion.py", "engine/loop.py",
    "method/escape.py", "model/geometry.py", "method/fields/_pairs.py", "method/fields/aapf.py",
    "method/fields/separation.py", "engine/compiled/safety.py", "method/safety.py",
    "engine/compiled/guidance.py", "method/guidance.py",
)  # fmt: skip


def cache_dir() -> Path:
    """Where the kernels' machine code is cached: a folder named by a hash of
    `KERNEL_SOURCES`, under ``NUMBA_CACHE_DIR`` when it is set, else under the user's
    cache folder. numba checks a cached function only against its own file, so a kernel
    calling into a changed module would otherwise load stale code; a new hash is a new,
    empty folder."""
    package = Path(__file__).parents[2]  # src/swarmfield
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        digest.update((package / name).read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache", "swarmfield"
    )
    return Path(base) / f"kernels-{digest.hexdigest()[:16]}"


def _use_cache_dir() -> None:
    """Point numba at [`cache_dir`][] (before any kernel is decorated: numba reads it
    then), unless it cannot be made, where numba's own places stay."""
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    numba.config.CACHE_DIR = str(path)


if numba is not None:
    _use_cache_dir()

#: Most grid cells per obstacle; a sparser grid has wider cells.
CELLS_PER_OBSTACLE = 4
#: Positions in the obstacle tuple: circles ``(m, d + 1)`` (centre, radius); boxes
#: ``(4, m, d)``; polygon edges ``(4, e, 2)``; each polygon's first edge ``(p + 1,)``; the
#: polygon field ``(1,)`` (0 ``edges``, 1 ``nearest``); the grid's reals and integers.
CIRC, BOX, EDGE, PPTR, PFIELD, GRIDF, GRIDI = range(7)
#: Rows of ``BOX``: centres, half sizes, lows, highs.
CENTRE, HALF, LOW, HIGH = range(4)
#: Rows of ``EDGE``: start vertices, end vertices, edge vectors, squared lengths (repeated
#: across the columns).
EDGE_A, EDGE_B, EDGE_AB, EDGE_AB2 = range(4)
#: The grid of a world measured without one ([`grid`][]'s layout: one empty cell, not in
#: use); shared, as nothing writes to a grid.
NO_GRID = (np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]), np.array([1, 1, 1, 0, 0], dtype=np.int64))
#: Positions in ``GRIDF`` after the origin's three: cell size, largest radius, in use.
CELL, R_MAX, GRID_ON = range(3, 6)
#: Where the cell starts begin in ``GRIDI`` (after the cells per axis; the obstacle indices
#: follow them).
STARTS = 3


#: Options of every kernel: cached on disk, no fast-math, releasing the GIL.
_OPTIONS = {"cache": True, "fastmath": False, "nogil": True}


def jit(fn: Callable) -> Callable:
    """``numba.njit`` for a kernel that allocates arrays (or receives new ones from a call):
    with numba's reference counting, which costs an atomic update per array argument and
    per array view at every call. The plain function without numba."""
    return fn if numba is None else numba.njit(**_OPTIONS, _nrt=True)(fn)


def lean(fn: Callable) -> Callable:
    """``numba.njit`` for a kernel that allocates nothing: without numba's reference
    counting (``_nrt=False``), so its calls, array arguments and views cost nothing extra
    (those updates were a quarter of a trap run's time). A lean kernel calls lean or
    [`inline`][] kernels, or [`jit`][] kernels that return no array (an array made
    there would never be freed); numba refuses to compile an allocation in one. Every
    kernel states its choice: numba lets a kernel that states none inherit its caller's."""
    return fn if numba is None else numba.njit(**_OPTIONS, _nrt=False)(fn)


def inline(fn: Callable) -> Callable:
    """``numba.njit``, inlined into every caller by numba itself (``inline="always"``), for
    small helpers of the hot loops and for the step's large kernels with one or two callers
    (a call passes each array argument's seven to nine words on the stack); in a [`jit`][]
    caller each array argument costs a reference count update, in a [`lean`][] one
    nothing."""
    if numba is None:
        return fn
    return numba.njit(**_OPTIONS, inline="always", _nrt=True)(fn)


@inline
def norm(v):
    """Euclidean norm of a vector, summed in axis order."""
    s = 0.0
    for a in range(v.shape[0]):
        s += v[a] * v[a]
    return np.sqrt(s)


@inline
def distance(u, v):
    """``norm(u - v)`` without the difference array."""
    s = 0.0
    for a in range(u.shape[0]):
        s += (u[a] - v[a]) * (u[a] - v[a])
    return np.sqrt(s)


# The circle and box helpers below are inlined: a call with array arguments cost 14-38 ns
# here, three to nine times the distance it computes.


@inline
def centre_gap(P, i, circ, j):
    """Distance from ``P[i]`` to the centre of circle ``j``."""
    s = 0.0
    for a in range(P.shape[1]):
        g = P[i, a] - circ[j, a]
        s += g * g
    return np.sqrt(s)


@inline
def circle_rho(P, i, circ, j):
    """Signed distance of point ``P[i]`` to circle ``j`` (as [`Circles.signed_distance`][])."""
    return centre_gap(P, i, circ, j) - circ[j, P.shape[1]]


@inline
def box_rho(P, i, box, j):
    """Signed distance of ``P[i]`` to box ``j`` (as [`Boxes.signed_distance`][])."""
    out = 0.0
    most = -np.inf
    for a in range(P.shape[1]):
        q = abs(P[i, a] - box[CENTRE, j, a]) - box[HALF, j, a]
        if q > 0.0:
            out += q * q
        most = max(most, q)
    return np.sqrt(out) + min(most, 0.0)


@inline
def edge_gap(P, i, edge, e):
    """``P[i]`` minus its foot on polygon edge ``e``, as two scalars, and the squared
    distance (as `Polygon._edge_gaps`)."""
    dot = 0.0
    for a in range(2):
        dot += (P[i, a] - edge[EDGE_A, e, a]) * edge[EDGE_AB, e, a]
    s = min(max(dot / edge[EDGE_AB2, e, 0], 0.0), 1.0)
    g0 = (P[i, 0] - edge[EDGE_A, e, 0]) - s * edge[EDGE_AB, e, 0]
    g1 = (P[i, 1] - edge[EDGE_A, e, 1]) - s * edge[EDGE_AB, e, 1]
    return g0 * g0 + g1 * g1, g0, g1


@lean
def poly_inside(P, i, edge, ptr, p):
    """Even-odd rule for ``P[i]`` and polygon ``p`` (as `Polygon._inside`)."""
    pa, pb = edge[EDGE_A], edge[EDGE_B]
    x, y = P[i, 0], P[i, 1]
    crossings = 0
    for e in range(ptr[p], ptr[p + 1]):
        ay, by = pa[e, 1], pb[e, 1]
        if (ay > y) != (by > y):
            x_cross = pa[e, 0] + (y - ay) * (pb[e, 0] - pa[e, 0]) / (by - ay)
            if x < x_cross:
                crossings += 1
    return crossings % 2 == 1


@lean
def _poly_nearest(P, i, edge, ptr, p):
    """The squared distance from ``P[i]`` to the nearest edge of polygon ``p`` (the first of
    equals, as ``argmin``) and that edge's gap (two scalars)."""
    best, g0, g1 = np.inf, 0.0, 0.0
    for e in range(ptr[p], ptr[p + 1]):
        d2, h0, h1 = edge_gap(P, i, edge, e)
        if d2 < best:
            best, g0, g1 = d2, h0, h1
    return best, g0, g1


@lean
def poly_rho(P, i, edge, ptr, p):
    """Signed distance of ``P[i]`` to polygon ``p`` (as
    [`Polygon.signed_distance`][swarmfield.model.geometry.Polygon.signed_distance])."""
    d2, _, _ = _poly_nearest(P, i, edge, ptr, p)
    dist = np.sqrt(d2)
    return -dist if poly_inside(P, i, edge, ptr, p) else dist


@inline
def circle_normal(P, i, circ, j, gap, normal):
    """``grad rho`` of circle ``j`` at ``P[i]``, whose centre is ``gap`` away
    ([`centre_gap`][]), into ``normal`` (as [`Circles.normal`][])."""
    for a in range(P.shape[1]):
        normal[a] = (P[i, a] - circ[j, a]) / gap if gap > 0 else 0.0


@inline
def box_normal(P, i, box, j, normal):
    """``grad rho`` of box ``j`` at ``P[i]`` into ``normal`` (as [`Boxes.normal`][])."""
    d = P.shape[1]
    s = 0.0
    axis, most = 0, -np.inf
    for a in range(d):
        q = abs(P[i, a] - box[CENTRE, j, a]) - box[HALF, j, a]
        if q > most:
            axis, most = a, q
        if q > 0.0:
            s += q * q
    out_norm = np.sqrt(s)
    for a in range(d):
        q = abs(P[i, a] - box[CENTRE, j, a]) - box[HALF, j, a]
        side = np.sign(P[i, a] - box[CENTRE, j, a])
        if out_norm > 0:
            normal[a] = side * (max(q, 0.0) / out_norm)
        else:
            normal[a] = side if a == axis else 0.0


@lean
def poly_normal(P, i, edge, ptr, p, normal):
    """``grad rho`` of polygon ``p`` at ``P[i]`` into ``normal`` (as
    [`Polygon.normal`][swarmfield.model.geometry.Polygon.normal])."""
    d2, g0, g1 = _poly_nearest(P, i, edge, ptr, p)
    dist = np.sqrt(d2)
    sign = -1.0 if poly_inside(P, i, edge, ptr, p) else 1.0
    v0 = P[i, 0] - (P[i, 0] - g0)  # the point minus its foot, as numpy computes it
    v1 = P[i, 1] - (P[i, 1] - g1)
    normal[0] = sign * (v0 / dist) if dist > 0 else 0.0
    normal[1] = sign * (v1 / dist) if dist > 0 else 0.0


@inline
def normal_of(P, i, obs, j, normal):
    """``grad rho`` of obstacle ``j`` at ``P[i]`` into ``normal``."""
    mc, mb = obs[CIRC].shape[0], obs[BOX].shape[1]
    if j < mc:
        circle_normal(P, i, obs[CIRC], j, centre_gap(P, i, obs[CIRC], j), normal)
    elif j < mc + mb:
        box_normal(P, i, obs[BOX], j - mc, normal)
    else:
        poly_normal(P, i, obs[EDGE], obs[PPTR], j - mc - mb, normal)


@inline
def n_obstacles(obs):
    """How many obstacles the tuple holds."""
    return obs[CIRC].shape[0] + obs[BOX].shape[1] + obs[PPTR].shape[0] - 1


@lean
def cell_of(P, i, gridf, c):
    """The grid cell of ``P[i]`` into ``c`` (three coordinates, unclamped; the third stays 0
    in 2D)."""
    for a in range(P.shape[1]):
        c[a] = np.int64(np.floor((P[i, a] - gridf[a]) / gridf[CELL]))


@lean
def gather(gridi, c, ring, buf):
    """Obstacles of the grid cells at Chebyshev distance ``ring`` from cell ``c`` (``ring``
    0: the cell itself; a negative ``-r``: every cell within ``r``, -1 the 3^d cells around
    it), into ``buf``; how many."""
    dims = gridi[:STARTS]
    reach = -ring if ring < 0 else ring
    count = 0
    for x in range(max(c[0] - reach, 0), min(c[0] + reach, dims[0] - 1) + 1):
        for y in range(max(c[1] - reach, 0), min(c[1] + reach, dims[1] - 1) + 1):
            for z in range(max(c[2] - reach, 0), min(c[2] + reach, dims[2] - 1) + 1):
                if ring >= 0 and max(abs(x - c[0]), abs(y - c[1]), abs(z - c[2])) != ring:
                    continue
                count = cell_items(gridi, (x * dims[1] + y) * dims[2] + z, buf, count)
    return count


@inline
def cell_items(gridi, cell, buf, count):
    """The obstacles of grid cell ``cell`` (flat index) into ``buf`` after its first ``count``;
    how many it then holds."""
    dims = gridi[:STARTS]
    items = STARTS + dims[0] * dims[1] * dims[2] + 1  # where the obstacle indices begin
    start = STARTS + cell
    for e in range(gridi[start], gridi[start + 1]):
        buf[count] = gridi[items + e]
        count += 1
    return count


@lean
def sort_small(buf, count):
    """Insertion sort of ``buf[:count]`` in place (a few candidates; no allocation)."""
    for e in range(1, count):
        v = buf[e]
        f = e - 1
        while f >= 0 and buf[f] > v:
            buf[f + 1] = buf[f]
            f -= 1
        buf[f + 1] = v


# Inlined: in a sight line's tracing a call passing the obstacle tuple cost about as much as
# the polygon distance it asked for (the kernel of a trap run took 9 % less inlined).
@inline
def clearance(P, i, obs, c, buf):
    """Smallest signed distance of ``P[i]`` to any obstacle (as
    [`World.clearance`][swarmfield.model.geometry.World.clearance]): the polygons, then every circle
    and box without the grid (or from outside it; plain minimum loops, which the compiler
    vectorizes); else the grid's circles and boxes ring by ring of cells around it until no farther
    ring can hold a nearer one (cells of ring ``r + 1`` and beyond are ``r`` cell widths away)."""
    circ, box, edge, ptr, gridf, gridi = (
        obs[CIRC], obs[BOX], obs[EDGE], obs[PPTR], obs[GRIDF], obs[GRIDI]
    )  # fmt: skip
    h, r_max, on = gridf[CELL], gridf[R_MAX], gridf[GRID_ON]
    dims = gridi[:STARTS]
    mc = circ.shape[0]
    best = np.inf
    for p in range(ptr.shape[0] - 1):
        best = min(best, poly_rho(P, i, edge, ptr, p))
    c[:] = 0
    outside = False
    if on != 0.0:
        cell_of(P, i, gridf, c)
        for a in range(3):
            outside = outside or c[a] < 0 or c[a] >= dims[a]
    if on == 0.0 or outside:
        for j in range(mc):
            best = min(best, circle_rho(P, i, circ, j))
        for j in range(box.shape[1]):
            best = min(best, box_rho(P, i, box, j))
        return best
    ring = 0
    while True:
        for e in range(gather(gridi, c, ring, buf)):
            j = buf[e]
            rho = circle_rho(P, i, circ, j) if j < mc else box_rho(P, i, box, j - mc)
            best = min(best, rho)
        covered = True
        for a in range(3):
            covered = covered and c[a] - ring <= 0 and c[a] + ring >= dims[a] - 1
        if ring * h - r_max >= best or covered:
            return best
        ring += 1


@lean
def nearest(P, i, obs):
    """The obstacle nearest ``P[i]`` (the lowest of equals, as
    [`World.nearest_obstacle`][swarmfield.model.geometry.World.nearest_obstacle]) and its signed
    distance, over every obstacle (only escapes sliding along a wall ask); ``(inf, -1)`` without
    obstacles."""
    circ, box, edge, ptr = obs[CIRC], obs[BOX], obs[EDGE], obs[PPTR]
    mc, mb = circ.shape[0], box.shape[1]
    best, which = np.inf, -1
    for j in range(mc + mb):
        r = circle_rho(P, i, circ, j) if j < mc else box_rho(P, i, box, j - mc)
        if r < best:
            best, which = r, j
    for p in range(ptr.shape[0] - 1):
        r = poly_rho(P, i, edge, ptr, p)
        if r < best:
            best, which = r, mc + mb + p
    return best, which


@lean
def _orient(p0, p1, q0, q1, r0, r1):
    return (q0 - p0) * (r1 - p1) - (q1 - p1) * (r0 - p0)


@lean
def _poly_crossed(p, q, edge, ptr, poly):
    """Whether segment ``p -> q`` starts inside polygon ``poly`` or meets an edge (as
    [`Polygon.crossed`][swarmfield.model.geometry.Polygon.crossed])."""
    pa, pb = edge[EDGE_A], edge[EDGE_B]
    for e in range(ptr[poly], ptr[poly + 1]):
        a0, a1, b0, b1 = pa[e, 0], pa[e, 1], pb[e, 0], pb[e, 1]
        o1 = _orient(p[0], p[1], q[0], q[1], a0, a1)
        o2 = _orient(p[0], p[1], q[0], q[1], b0, b1)
        o3 = _orient(a0, a1, b0, b1, p[0], p[1])
        o4 = _orient(a0, a1, b0, b1, q[0], q[1])
        boxes = True
        for a in range(2):
            lo_pq, hi_pq = min(p[a], q[a]), max(p[a], q[a])
            lo_ab, hi_ab = min(pa[e, a], pb[e, a]), max(pa[e, a], pb[e, a])
            boxes = boxes and lo_pq <= hi_ab and lo_ab <= hi_pq
        if o1 * o2 <= 0 and o3 * o4 <= 0 and boxes:
            return True
    return poly_inside(p.reshape(1, 2), 0, edge, ptr, poly)


@lean
def crossed(p, q, obs):
    """Whether segment ``p -> q`` meets any obstacle (closed sets), exactly (as
    [`World.crossed`][swarmfield.model.geometry.World.crossed])."""
    circ, box, edge, ptr = obs[CIRC], obs[BOX], obs[EDGE], obs[PPTR]
    d = p.shape[0]
    vv = 0.0
    for a in range(d):
        vv += (q[a] - p[a]) * (q[a] - p[a])
    for j in range(circ.shape[0]):
        wv = 0.0
        for a in range(d):
            wv += (circ[j, a] - p[a]) * (q[a] - p[a])
        along = wv / vv if vv > 0 else 0.0
        along = min(max(along, 0.0), 1.0)
        g = 0.0
        for a in range(d):
            e = circ[j, a] - p[a] - along * (q[a] - p[a])
            g += e * e
        if g <= circ[j, d] ** 2:
            return True
    for j in range(box.shape[1]):
        enter, leave = -np.inf, np.inf
        for a in range(d):
            lo = box[LOW, j, a] - p[a]
            hi = box[HIGH, j, a] - p[a]
            v = q[a] - p[a]
            if v == 0.0:
                if lo <= 0 and hi >= 0:
                    t_in, t_out = -np.inf, np.inf
                else:
                    t_in, t_out = np.inf, -np.inf
            else:
                t1, t2 = lo / v, hi / v
                t_in, t_out = min(t1, t2), max(t1, t2)
            enter = max(enter, t_in)
            leave = min(leave, t_out)
        if enter <= leave and leave >= 0.0 and enter <= 1.0:
            return True
    for poly in range(ptr.shape[0] - 1):
        if _poly_crossed(p, q, edge, ptr, poly):
            return True
    return False


@lean
def segment_clear(p, q, keep, obs, cell, buf, here):
    """Whether segment ``p -> q`` keeps more than ``keep`` from every obstacle, by sphere
    tracing (as [`World.segments_clear`][swarmfield.model.geometry.World.segments_clear]: exact,
    [`crossed`][], for ``keep`` 0; for ``keep`` above 0 among few obstacles, not traced where it
    meets one); ``here`` is scratch for one point, shape ``(1, d)``."""
    m = n_obstacles(obs)
    if m == 0:
        return True
    if keep == 0.0:
        return not crossed(p, q, obs)
    if keep > 0 and m <= EXACT_FIRST_OBSTACLES and crossed(p, q, obs):
        return False
    d = p.shape[0]
    length = distance(q, p)
    least = SEGMENT_LEAST_ADVANCE * keep
    done = 0.0
    while True:
        along = min(done, length)
        for a in range(d):
            here[0, a] = p[a] + along * ((q[a] - p[a]) / length if length > 0 else 0.0)
        room = clearance(here, 0, obs, cell, buf) - keep
        if room <= 0:
            return False
        if done >= length:
            return True
        done += max(room, least)


def obstacle_arrays(scenario: Scenario) -> tuple[np.ndarray, ...]:
    """The obstacles of ``scenario`` at ``t = 0`` as the kernels' tuple (positions named by this
    module's constants): circles (centre and radius per row), boxes (centres, half sizes,
    lows and highs), the polygons' edges (start and end vertices, edge vectors, squared
    lengths), each polygon's first edge, the polygon field (0 ``edges`` or 1 ``nearest``)
    and the grid of the circles and boxes ([`grid`][]; not in use where obstacles move)."""
    d, rho0 = scenario.dim, scenario.planner.rho0
    shapes = scenario.world.shapes
    circles = [s for s in shapes if isinstance(s, Circles)]
    boxes = [s for s in shapes if isinstance(s, Boxes)]
    polygons = [s for s in shapes if isinstance(s, Polygon)]
    circ = np.zeros((0, d + 1))  # a kind the world has none of costs no stacking
    if circles:
        circ = _rows([np.hstack([s.centers, s.radii[:, None]]) for s in circles])
    box = np.zeros((4, 0, d))
    if boxes:
        lows, highs = _rows([s.lows for s in boxes]), _rows([s.highs for s in boxes])
        box = np.stack([(lows + highs) / 2, (highs - lows) / 2, lows, highs])
    edge = np.zeros((4, 0, d))
    if polygons:
        ab2 = _rows([s._ab2 for s in polygons])
        rows = [_rows([getattr(s, k) for s in polygons]) for k in ("_a", "_b", "_ab")]
        edge = np.stack([*rows, np.repeat(ab2[:, None], d, axis=1)])
    pptr = np.array([0, *itertools.accumulate(s.vertices.shape[0] for s in polygons)])
    field = np.array([int(scenario.planner.polygon_field == "nearest")], dtype=np.int64)
    m = circ.shape[0] + box.shape[1]  # polygons are measured apart
    culled = m >= 2 and scenario.n * m > geometry.DENSE_PAIRS and not scenario.world.moving
    if culled:
        spheres = [s.spheres() for s in [*circles, *boxes]]
        centres = np.vstack([c for c, _ in spheres])
        radii = np.concatenate([r for _, r in spheres])
        return (circ, box, edge, pptr, field, *grid(centres, radii, rho0))
    return (circ, box, edge, pptr, field, *NO_GRID)


def _rows(parts: list[np.ndarray]) -> np.ndarray:
    """``parts`` (at least one) stacked along their first axis (the only part itself when
    there is one)."""
    return np.concatenate(parts) if len(parts) > 1 else parts[0]


def grid(centres: np.ndarray, radii: np.ndarray, rho0: float) -> tuple[np.ndarray, np.ndarray]:
    """A uniform grid of the obstacles' bounding spheres (centre binned), as two arrays: the
    reals ``[origin (three), cell size, largest radius, in use]`` and the integers ``[cells
    per axis (three, the last 1 in 2D), CSR cell starts, obstacle indices (ascending in each
    cell)]``. Cells are at least
    ``rho0`` plus the largest radius wide, so the 3^d cells around a UAV hold every obstacle
    within ``rho0`` of it; at most `CELLS_PER_OBSTACLE` cells per obstacle."""
    m, d = centres.shape
    origin = np.zeros(3)
    dims = np.ones(3, dtype=np.int64)
    r_max = float(radii.max())
    h = rho0 + r_max
    origin[:d] = centres.min(axis=0)
    span = centres.max(axis=0) - origin[:d]
    while True:
        dims[:d] = np.floor(span / h).astype(np.int64) + 1
        if dims.prod() <= max(64, CELLS_PER_OBSTACLE * m):
            break
        h *= 2.0
    cell = np.floor((centres - origin[:d]) / h).astype(np.int64)
    cell = np.minimum(cell, dims[:d] - 1)
    padded = np.zeros((m, 3), dtype=np.int64)
    padded[:, :d] = cell
    flat = (padded[:, 0] * dims[1] + padded[:, 1]) * dims[2] + padded[:, 2]
    items = np.argsort(flat, kind="stable").astype(np.int64)
    start = np.searchsorted(flat[items], np.arange(dims.prod() + 1)).astype(np.int64)
    return np.array([*origin, h, r_max, 1.0]), np.concatenate([dims, start, items])
