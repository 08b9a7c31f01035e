"""Obstacle geometry behind one interface, vectorized over UAVs.

Every obstacle shape answers two questions for an ``(n, d)`` array of positions: the signed
distance ``rho`` to its surface (negative inside) and the unit normal ``grad rho``, which points
away from the obstacle. The nearest boundary point of eq. 6, ``X_obs``, is then
``X - rho * grad rho``. A [`World`][] holds the shapes of a scenario and turns these answers
into [`Contacts`][], the UAV-obstacle pairs within an influence radius, which is all the
potential fields need.

The dense answer ([`Shape.signed_distance`][], every UAV against every obstacle) is the
specification. A shape with many obstacles asked about many UAVs is searched instead: its
obstacles' bounding spheres sit in a k-d tree (`scipy.spatial.cKDTree`), and only the
pairs the spheres cannot rule out are measured exactly, so a step's memory grows with the
contacts, not with ``n x m`` (`DENSE_PAIRS` sets the switch). Both paths measure a pair
with the same arithmetic, so they give the same contacts, distances and clearances.

Shapes group several obstacles when that vectorizes (``Circles`` holds every circle or sphere of a
scenario); obstacles are numbered globally in scenario order. A world whose obstacles move
([`swarmfield.model.motion`][]) answers for ``t = 0`` and gives a still world for any other time
with [`World.at`][].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.geometry import box as shapely_box

from swarmfield.model.culling import SphereIndex, least_per_row
from swarmfield.model.motion import Motion

#: Smallest advance of [`World.segments_clear`][], as a fraction of the clearance asked for
#: (under 2, so that no advance passes over a segment's part too close to an obstacle it meets).
SEGMENT_LEAST_ADVANCE = 0.25
#: Most obstacles for which [`World.segments_clear`][] tests a segment exactly before tracing
#: it (the exact test measures every obstacle; the tracing's clearances may be culled).
EXACT_FIRST_OBSTACLES = 256
#: Vertices of the polygon that stands in for a grown circle in [`Circles.outlines`][].
CIRCLE_OUTLINE_VERTICES = 32
#: A shape is searched through a k-d tree of its bounding spheres when a query would measure
#: more UAV-obstacle pairs than this densely (and it holds more than one obstacle); below it,
#: the dense ``(n, m)`` distances are faster (``benchmarks/scale.py`` measures the switch).
DENSE_PAIRS = 4096
#: Most UAV-obstacle pairs a culled query may find within its reach in one step (their
#: arrays take about 50 bytes each); more stops the run with an error naming ``rho0``.
MAX_CONTACTS = 20_000_000


class Shape(Protocol):
    """What every obstacle shape provides.

    1. ``dim``: the space dimension (2 or 3); ``count``: how many obstacles the shape holds.
    2. ``signed_distance(X)``: ``(n, count)`` distances from the ``(n, d)`` points to each surface,
       negative inside.
    3. ``normal(X, which)``: for ``(p, d)`` points and ``(p,)`` local obstacle indices, the unit
       gradient of the signed distance, ``(p, d)``; a zero vector where it is undefined.
    4. ``bounds()``: ``(lo, hi)``, each ``(d,)``, a box containing the shape.
    5. ``elements(X, uav, which, rho, radius)``: the repulsion elements closer than
       ``radius``, as ``(uav, local obstacle, distance, normal)`` arrays, given the
       UAV-obstacle pairs ``(uav, which)`` with signed distance ``rho < radius``, sorted by
       UAV, then obstacle. For convex shapes an element is the obstacle itself at its signed
       distance (eq. 9's nearest point); a polygon may split into its edges (see
       [`Polygon`][]).
    6. ``outlines(margin)``: 2D only, each obstacle grown by ``margin`` as a shapely polygon
       that contains the grown shape (for shortest-path estimates, [`swarmfield.model.routes`][]).
    7. ``crossed(start, end)``: ``(p, count)``, whether each straight segment ``start -> end``
       (``(p, d)`` each) meets each obstacle (closed sets: touching counts), exactly.
    8. ``moved(offset)``: the same shape with obstacle ``j`` translated by ``offset[j]``
       (``(count, d)``), for moving obstacles.
    9. ``pair_distance(X, which)``: ``(p,)`` signed distances of the ``(p, d)`` points to the
       obstacles ``which`` ``(p,)``, computed as ``signed_distance`` computes them.
    10. ``spheres()``: ``(centres (count, d), radii (count,))``, a sphere around each
        obstacle, for culling.
    """

    dim: int
    count: int

    def signed_distance(self, X: np.ndarray) -> np.ndarray: ...

    def normal(self, X: np.ndarray, which: np.ndarray) -> np.ndarray: ...

    def bounds(self) -> tuple[np.ndarray, np.ndarray]: ...

    def elements(
        self, X: np.ndarray, uav: np.ndarray, which: np.ndarray, rho: np.ndarray, radius: float
    ) -> Elements: ...

    def pair_distance(self, X: np.ndarray, which: np.ndarray) -> np.ndarray: ...

    def spheres(self) -> tuple[np.ndarray, np.ndarray]: ...

    def outlines(self, margin: float) -> list[ShapelyPolygon]: ...

    def crossed(self, start: np.ndarray, end: np.ndarray) -> np.ndarray: ...

    def moved(self, offset: np.ndarray) -> Shape: ...


Elements = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _nearest_elements(
    shape: Shape, X: np.ndarray, uav: np.ndarray, which: np.ndarray, rho: np.ndarray
) -> Elements:
    """Each obstacle of ``shape`` closer than the radius is one element at its signed distance."""
    return uav, which, rho, shape.normal(X[uav], which)


def _length(v: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis, summed in axis order (as ``np.linalg.norm`` and the
    compiled engine sum; ``einsum`` may not); the one formula of every distance here, so the
    dense, the culled and the compiled paths agree to the bit."""
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def _unit(v: np.ndarray, norm: np.ndarray) -> np.ndarray:
    """``v / norm`` row-wise, zero where ``norm`` is zero."""
    out = np.zeros_like(v)
    ok = norm > 0
    out[ok] = v[ok] / norm[ok, None]
    return out


class Circles:
    """Circles (2D) or spheres (3D): ``rho = ||X - c|| - r``.

    Parameters
    ----------
    centers
        ``(m, d)`` centres.
    radii
        ``(m,)`` radii, positive.
    """

    def __init__(self, centers: np.ndarray, radii: np.ndarray) -> None:
        self.centers = np.asarray(centers, dtype=float)
        self.radii = np.asarray(radii, dtype=float)
        self.count, self.dim = self.centers.shape

    def signed_distance(self, X: np.ndarray) -> np.ndarray:
        return _length(X[:, None, :] - self.centers[None, :, :]) - self.radii

    def pair_distance(self, X: np.ndarray, which: np.ndarray) -> np.ndarray:
        return _length(X - self.centers[which]) - self.radii[which]

    def spheres(self) -> tuple[np.ndarray, np.ndarray]:
        return self.centers, self.radii

    def normal(self, X: np.ndarray, which: np.ndarray) -> np.ndarray:
        v = X - self.centers[which]
        return _unit(v, np.linalg.norm(v, axis=1))

    def moved(self, offset: np.ndarray) -> Circles:
        return Circles(self.centers + offset, self.radii)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        r = self.radii[:, None]
        return (self.centers - r).min(axis=0), (self.centers + r).max(axis=0)

    def elements(
        self, X: np.ndarray, uav: np.ndarray, which: np.ndarray, rho: np.ndarray, radius: float
    ) -> Elements:
        return _nearest_elements(self, X, uav, which, rho)

    def crossed(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """The point of each segment nearest each centre is within the radius."""
        v = end - start
        w = self.centers[None] - start[:, None, :]
        vv = np.einsum("pd,pd->p", v, v)[:, None]
        along = np.divide(
            np.einsum("pmd,pd->pm", w, v), vv, out=np.zeros(w.shape[:2]), where=vv > 0
        )
        gap = w - np.clip(along, 0.0, 1.0)[..., None] * v[:, None, :]
        return np.einsum("pmd,pmd->pm", gap, gap) <= self.radii[None] ** 2

    def outlines(self, margin: float) -> list[ShapelyPolygon]:
        """Circumscribed regular polygons of the grown circles (they contain the circle)."""
        k = CIRCLE_OUTLINE_VERTICES
        grow = 1.0 / np.cos(np.pi / k)
        quad = k // 4
        return [
            ShapelyPoint(c).buffer((r + margin) * grow, quad_segs=quad)
            for c, r in zip(self.centers, self.radii, strict=True)
        ]


class Boxes:
    """Axis-aligned rectangles (2D) or boxes (3D), given by opposite corners.

    Parameters
    ----------
    lows, highs
        ``(m, d)`` minimum and maximum corners, ``highs > lows``.
    """

    def __init__(self, lows: np.ndarray, highs: np.ndarray) -> None:
        self.lows = np.asarray(lows, dtype=float)
        self.highs = np.asarray(highs, dtype=float)
        self.centers = (self.lows + self.highs) / 2
        self.half = (self.highs - self.lows) / 2
        self.count, self.dim = self.centers.shape

    def _excess(self, X: np.ndarray, which: np.ndarray | None = None) -> np.ndarray:
        """``|X - c| - h``: per-axis distance outside each box's slab (negative inside)."""
        if which is None:
            return np.abs(X[:, None, :] - self.centers[None]) - self.half[None]
        return np.abs(X - self.centers[which]) - self.half[which]

    @staticmethod
    def _from_excess(q: np.ndarray) -> np.ndarray:
        """Signed distance from per-axis excesses ``(..., d)``."""
        return _length(np.maximum(q, 0.0)) + np.minimum(q.max(axis=-1), 0.0)

    def signed_distance(self, X: np.ndarray) -> np.ndarray:
        return self._from_excess(self._excess(X))

    def pair_distance(self, X: np.ndarray, which: np.ndarray) -> np.ndarray:
        return self._from_excess(self._excess(X, which))

    def spheres(self) -> tuple[np.ndarray, np.ndarray]:
        return self.centers, _length(self.half)

    def normal(self, X: np.ndarray, which: np.ndarray) -> np.ndarray:
        q = self._excess(X, which)
        side = np.sign(X - self.centers[which])
        out = np.maximum(q, 0.0)
        norm = np.linalg.norm(out, axis=1)
        grad = side * _unit(out, norm)
        inner = norm == 0
        if inner.any():  # inside or on the surface: the nearest face's axis
            axis = np.argmax(q[inner], axis=1)
            g = np.zeros((int(inner.sum()), X.shape[1]))
            g[np.arange(g.shape[0]), axis] = side[inner, axis]
            grad[inner] = g
        return grad

    def moved(self, offset: np.ndarray) -> Boxes:
        return Boxes(self.lows + offset, self.highs + offset)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lows.min(axis=0), self.highs.max(axis=0)

    def elements(
        self, X: np.ndarray, uav: np.ndarray, which: np.ndarray, rho: np.ndarray, radius: float
    ) -> Elements:
        return _nearest_elements(self, X, uav, which, rho)

    def crossed(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Slab test: the parameter ranges in which the segment is inside each axis's slab
        overlap within ``[0, 1]``."""
        v = (end - start)[:, None, :]
        lo = self.lows[None] - start[:, None, :]
        hi = self.highs[None] - start[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = lo / v, hi / v
        still = v == 0  # parallel to the slab: inside it for all t or for none
        inside = (lo <= 0) & (hi >= 0)
        t_in = np.where(still, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
        t_out = np.where(still, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
        enter, leave = t_in.max(axis=-1), t_out.min(axis=-1)
        return (enter <= leave) & (leave >= 0.0) & (enter <= 1.0)

    def outlines(self, margin: float) -> list[ShapelyPolygon]:
        """The grown rectangles, with mitred (square) corners."""
        return [
            shapely_box(*lo, *hi).buffer(margin, join_style="mitre")
            for lo, hi in zip(self.lows, self.highs, strict=True)
        ]


class Polygon:
    """A simple polygon in 2D; the distance is the exact distance to its boundary.

    The repulsion of a polygon can be defined two ways (``field``):

    ``"nearest"``
        The paper's eq. 9 read literally: one element at the nearest boundary point. For a
        concave polygon (a U) the nearest point jumps from one wall to the other across the
        bisector of every inside corner, so the repulsion turns by the corner angle in one step:
        a UAV pushed into the corner chatters across the bisector while only one wall at a time
        holds it off, creeps into the corner and is thrown out when the clearance is tiny.
    ``"edges"`` (default)
        Every edge is an element at its own (unsigned) segment distance, so the repulsion is the
        sum over the walls near the UAV. Each term is smooth outside its edge, so the sum is
        smooth everywhere outside the polygon; in an inside corner both walls push, along the
        bisector. It is the gradient of the summed edge potentials, as eq. 10 sums obstacles.

    Parameters
    ----------
    vertices
        ``(k, 2)`` vertices in order (either orientation), ``k >= 3``, not repeating the first.
    field
        ``"edges"`` or ``"nearest"``, as above.
    """

    dim = 2
    count = 1

    def __init__(self, vertices: np.ndarray, field: str = "edges") -> None:
        if field not in ("edges", "nearest"):
            raise ValueError(f"field: expected 'edges' or 'nearest', got {field!r}")
        self.field = field
        self.vertices = np.asarray(vertices, dtype=float)
        self._a = self.vertices
        self._b = np.roll(self.vertices, -1, axis=0)
        self._ab = self._b - self._a
        self._ab2 = np.einsum("kd,kd->k", self._ab, self._ab)

    def _edge_gaps(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``X`` minus its foot on every edge ``(n, k, 2)``, and the squared lengths ``(n, k)``."""
        ax = X[:, None, :] - self._a[None, :, :]
        s = np.clip(np.einsum("nkd,kd->nk", ax, self._ab) / self._ab2, 0.0, 1.0)
        gap = ax - s[..., None] * self._ab[None]
        return gap, np.einsum("nkd,nkd->nk", gap, gap)

    def _nearest_on_boundary(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest boundary point ``(n, 2)`` and its distance ``(n,)``."""
        gap, d2 = self._edge_gaps(X)
        rows = np.arange(X.shape[0])
        edge = np.argmin(d2, axis=1)
        return X - gap[rows, edge], np.sqrt(d2[rows, edge])

    def _inside(self, X: np.ndarray) -> np.ndarray:
        """Even-odd rule, vectorized over points and edges."""
        a, b = self._a[None], self._b[None]
        x, y = X[:, None, 0], X[:, None, 1]
        straddles = (a[..., 1] > y) != (b[..., 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[..., 0] + (y - a[..., 1]) * (b[..., 0] - a[..., 0]) / (
                b[..., 1] - a[..., 1]
            )
        crossings = np.sum(straddles & (x < x_cross), axis=1)
        return crossings % 2 == 1

    def signed_distance(self, X: np.ndarray) -> np.ndarray:
        _, dist = self._nearest_on_boundary(X)
        return np.where(self._inside(X), -dist, dist)[:, None]

    def pair_distance(self, X: np.ndarray, which: np.ndarray) -> np.ndarray:
        return self.signed_distance(X)[:, 0]

    def spheres(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.bounds()
        centre = (lo + hi) / 2
        return centre[None], np.array([_length(self.vertices - centre).max()])

    def normal(self, X: np.ndarray, which: np.ndarray) -> np.ndarray:
        foot, dist = self._nearest_on_boundary(X)
        sign = np.where(self._inside(X), -1.0, 1.0)
        return sign[:, None] * _unit(X - foot, dist)

    def moved(self, offset: np.ndarray) -> Polygon:
        return Polygon(self.vertices + offset[0], self.field)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def elements(
        self, X: np.ndarray, uav: np.ndarray, which: np.ndarray, rho: np.ndarray, radius: float
    ) -> Elements:
        if self.field == "nearest":
            return _nearest_elements(self, X, uav, which, rho)
        gap, d2 = self._edge_gaps(X[uav])
        sign = np.where(rho < 0, -1.0, 1.0)
        i, e = np.nonzero(d2 < radius**2)
        dist = np.sqrt(d2[i, e])
        normal = sign[i, None] * _unit(gap[i, e], dist)
        return uav[i], np.zeros_like(i), sign[i] * dist, normal

    def crossed(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """The segment starts inside, or meets an edge (orientation test; touching and
        collinear overlap count)."""

        def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
            return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
                r[..., 0] - p[..., 0]
            )

        p, q = start[:, None, :], end[:, None, :]
        a, b = self._a[None], self._b[None]
        o1, o2 = orient(p, q, a), orient(p, q, b)
        o3, o4 = orient(a, b, p), orient(a, b, q)
        boxes = (
            (np.minimum(p, q) <= np.maximum(a, b)) & (np.minimum(a, b) <= np.maximum(p, q))
        ).all(axis=-1)
        meets = (o1 * o2 <= 0) & (o3 * o4 <= 0) & boxes
        return (meets.any(axis=1) | self._inside(start))[:, None]

    def outlines(self, margin: float) -> list[ShapelyPolygon]:
        """The polygon grown with mitred corners (a mitre contains the rounded growth)."""
        return [ShapelyPolygon(self.vertices).buffer(margin, join_style="mitre")]


@dataclass(frozen=True)
class Contacts:
    """Repulsion elements closer than a query radius: one per UAV-obstacle pair, or one per
    UAV-edge pair for polygons with edge fields.

    Attributes
    ----------
    uav, obstacle
        ``(p,)`` indices of the pair (obstacles numbered in scenario order).
    dist
        ``(p,)`` distance ``rho`` of the UAV to the element (negative inside an obstacle).
    normal
        ``(p, d)`` unit vector ``d rho / d X``, pointing away from the obstacle.
    clearance
        ``(n,)`` each UAV's smallest signed distance to any obstacle (``inf`` with none).
    """

    uav: np.ndarray
    obstacle: np.ndarray
    dist: np.ndarray
    normal: np.ndarray
    clearance: np.ndarray


#: The order in which [`World.query`][] visits the shapes, kind by kind (stable within a
#: kind), so each UAV's elements are summed in the order the compiled engine sums them.
KIND_ORDER = (Circles, Boxes, Polygon)


class World:
    """The obstacles of a scenario.

    Every query answers for the obstacles where they are at ``t = 0``; a world with moving
    obstacles gives its state at any other time with [`at`][]. Obstacles are numbered in
    scenario order; `kind_order` lists the shapes circles first, then boxes, then
    polygons.

    Parameters
    ----------
    shapes
        Shapes in scenario order, placed as at ``t = 0``; all of dimension ``dim``.
    dim
        Space dimension, 2 or 3.
    motion
        How the obstacles move ([`swarmfield.model.motion`][]); ``None`` when none does.
    """

    def __init__(self, shapes: Sequence[Shape], dim: int, motion: Motion | None = None) -> None:
        self.shapes = list(shapes)
        self.dim = dim
        self.motion = motion
        counts = [s.count for s in self.shapes]
        self.offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.intp)
        self.n_obstacles = int(self.offsets[-1])
        known = [k for kind in KIND_ORDER for k, s in enumerate(self.shapes) if isinstance(s, kind)]
        # a shape of another kind comes after these, in scenario order, so none is left out
        self.kind_order = known + [k for k in range(len(self.shapes)) if k not in known]
        self._snapshots: dict[float, World] = {}
        self._indexes: dict[int, SphereIndex] = {}

    @property
    def moving(self) -> bool:
        """Whether some obstacle moves."""
        return self.motion is not None

    def at(self, t: float) -> World:
        """The obstacles where they are at time ``t``, as a world that does not move (this
        world itself when nothing moves). The last two times asked for are remembered, which
        is all the simulation loop needs (the step's start and its end)."""
        if self.motion is None:
            return self
        snapshot = self._snapshots.get(t)
        if snapshot is None:
            snapshot = self.translated(self.motion.displacement(t))
            if len(self._snapshots) >= 2:
                self._snapshots.pop(next(iter(self._snapshots)))
            self._snapshots[t] = snapshot
        return snapshot

    def translated(self, offset: np.ndarray) -> World:
        """A world that does not move, with obstacle ``j`` translated by ``offset[j]``
        (``(m, d)``)."""
        return World(
            [
                s.moved(offset[a : a + s.count])
                for s, a in zip(self.shapes, self.offsets, strict=False)
            ],
            self.dim,
        )

    def swept_bounds(self, until: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Box around every obstacle at every time in ``[0, until]``, or ``None`` without
        obstacles (each shape's box moved by its obstacles' extreme displacements,
        [`Motion.extremes`][])."""
        if self.motion is None or not self.shapes:
            return self.bounds()
        lo_move, hi_move = self.motion.extremes(until)
        lows, highs = [], []
        for shape, a in zip(self.shapes, self.offsets, strict=False):
            lo, hi = shape.bounds()
            lows.append(lo + lo_move[a : a + shape.count].min(axis=0))
            highs.append(hi + hi_move[a : a + shape.count].max(axis=0))
        return np.min(lows, axis=0), np.max(highs, axis=0)

    def signed_distance(self, X: np.ndarray) -> np.ndarray:
        """Dense ``(n, m)`` signed distances of every UAV to every obstacle."""
        if not self.shapes:
            return np.zeros((X.shape[0], 0))
        return np.concatenate([s.signed_distance(X) for s in self.shapes], axis=1)

    def _index(self, k: int, n: int) -> SphereIndex | None:
        """The k-d tree of shape ``k`` when a query of ``n`` points should use one (built once
        per world), else ``None`` for the dense path."""
        shape = self.shapes[k]
        if shape.count < 2 or n * shape.count <= DENSE_PAIRS:
            return None
        if k not in self._indexes:
            self._indexes[k] = SphereIndex(shape)
        return self._indexes[k]

    def nearest_obstacle(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each point's nearest obstacle (scenario index, ties to the lowest) and its signed
        distance, ``(n,)`` each: ``argmin`` and ``min`` of [`signed_distance`][], culled
        where that is faster. Requires at least one obstacle."""
        which = np.zeros(X.shape[0], dtype=np.intp)
        rho = np.full(X.shape[0], np.inf)
        for k, (shape, offset) in enumerate(zip(self.shapes, self.offsets, strict=False)):
            index = self._index(k, X.shape[0])
            if index is None:
                dist = shape.signed_distance(X)
                local = np.argmin(dist, axis=1)
                here = dist[np.arange(X.shape[0]), local]
            else:
                local, here = index.nearest(X)
            closer = here < rho
            which[closer] = local[closer] + offset
            rho[closer] = here[closer]
        return which, rho

    def clearance(self, X: np.ndarray) -> np.ndarray:
        """``(n,)``: each point's smallest signed distance to any obstacle (``inf`` with
        none)."""
        if self.n_obstacles == 0:
            return np.full(X.shape[0], np.inf)
        return self.nearest_obstacle(X)[1]

    def query(self, X: np.ndarray, radius: float) -> Contacts:
        """Repulsion elements with ``rho < radius``, their normals, and every UAV's clearance.

        Each shape is answered densely or through its k-d tree (`_index`); the two give
        the same elements in the same order. Shapes come in `kind_order`. A UAV's
        clearance comes from its pairs when it has one (the nearest obstacle is then among
        them), else from a nearest search.
        """
        n = X.shape[0]
        uav, obstacle, dist, normal = [], [], [], []
        clearance = np.full(n, np.inf)
        uavs = None
        for k in self.kind_order:
            shape, offset = self.shapes[k], self.offsets[k]
            index = self._index(k, n)
            if index is None:
                rho = shape.signed_distance(X)
                np.minimum(clearance, rho.min(axis=1), out=clearance)
                i, j = np.nonzero(rho < radius)
                rho_ij = rho[i, j]
            else:
                uavs = cKDTree(X) if uavs is None else uavs
                i, j, rho_ij = index.pairs(X, uavs, radius, MAX_CONTACTS)
                lone = np.ones(n, dtype=bool)
                lone[i] = False
                if i.size:
                    rows, least, _ = least_per_row(i, rho_ij, j)
                    clearance[rows] = np.minimum(clearance[rows], least)
                if lone.any():
                    rows = np.flatnonzero(lone)
                    clearance[rows] = np.minimum(clearance[rows], index.nearest(X[rows])[1])
            i, j, rho_ij, normal_ij = shape.elements(X, i, j, rho_ij, radius)
            if i.size:
                uav.append(i)
                obstacle.append(j + offset)
                dist.append(rho_ij)
                normal.append(normal_ij)
        if not uav:
            empty = np.zeros(0, dtype=np.intp)
            return Contacts(empty, empty, np.zeros(0), np.zeros((0, self.dim)), clearance)
        return Contacts(
            np.concatenate(uav),
            np.concatenate(obstacle),
            np.concatenate(dist),
            np.concatenate(normal),
            clearance,
        )

    def segments_clear(
        self, start: np.ndarray, end: np.ndarray, clearance: float = 0.0
    ) -> np.ndarray:
        """Whether each straight segment ``start[k] -> end[k]`` keeps more than ``clearance``
        from every obstacle, ``(p,)``.

        Sphere tracing: from each point the segment may advance by its clearance less the
        required one without coming closer; it advances by at least
        `SEGMENT_LEAST_ADVANCE` times ``clearance`` (or of the segment, when
        ``clearance`` is 0), so a segment that grazes a wall is settled in finitely many
        steps (an obstacle thinner than that advance could be missed). Memory does not grow
        with the segment's length. With ``clearance`` 0 it is exact: not [`crossed`][].

        With ``clearance`` above 0, among at most `EXACT_FIRST_OBSTACLES` obstacles, a
        segment that meets one ([`crossed`][], exact) is not traced: the tracing would find
        it blocked too. Its points within ``clearance`` of where it meets the obstacle are
        too close; they span ``2 clearance`` of it, or reach one of its ends, which the
        tracing measures, and an advance by the room never passes a point with less while
        the least advance is shorter than ``2 clearance``. This settles most blocked
        segments of an escape (on the trap worlds, 60 % of the points the tracing measured)
        at the cost of one exact test.
        """
        clear = np.ones(start.shape[0], dtype=bool)
        if self.n_obstacles == 0:
            return clear
        if clearance == 0.0:
            return ~self.crossed(start, end)
        if clearance > 0 and self.n_obstacles <= EXACT_FIRST_OBSTACLES:
            clear = ~self.crossed(start, end)
        length = np.linalg.norm(end - start, axis=1)
        direction = np.divide(
            end - start, length[:, None], out=np.zeros_like(start), where=length[:, None] > 0
        )
        least = SEGMENT_LEAST_ADVANCE * np.where(clearance > 0, clearance, length)
        done = np.zeros(start.shape[0])
        active = np.flatnonzero(clear)
        while active.size:
            along = np.minimum(done[active], length[active])
            room = self.clearance(start[active] + along[:, None] * direction[active])
            room = room - clearance
            clear[active[room <= 0]] = False
            finished = done[active] >= length[active]
            done[active] += np.maximum(room, least[active])
            active = active[(room > 0) & ~finished]
        return clear

    def crossed(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """``(p,)``: whether each segment ``start -> end`` meets any obstacle (exact)."""
        hit = np.zeros(start.shape[0], dtype=bool)
        for shape in self.shapes:
            hit |= shape.crossed(start, end).any(axis=1)
        return hit

    def nearest(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each UAV's nearest obstacle: its index ``(n,)``, the signed distance ``rho`` ``(n,)``
        and the nearest boundary point ``X_obs = X - rho grad rho`` ``(n, d)`` (eq. 6).

        Requires at least one obstacle.
        """
        which, rho = self.nearest_obstacle(X)
        normal = np.zeros_like(X)
        for shape, offset in zip(self.shapes, self.offsets, strict=False):
            mine = (which >= offset) & (which < offset + shape.count)
            if mine.any():
                normal[mine] = shape.normal(X[mine], which[mine] - offset)
        return which, rho, X - rho[:, None] * normal

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Box around every obstacle, or ``None`` when there are none."""
        if not self.shapes:
            return None
        if len(self.shapes) == 1:  # most worlds: one shape, its own box
            return self.shapes[0].bounds()
        lows, highs = zip(*(s.bounds() for s in self.shapes), strict=True)
        return np.min(lows, axis=0), np.max(highs, axis=0)
