"""Obstacle geometry behind one interface, vectorized over UAVs.

Every obstacle shape answers two questions for an ``(n, d)`` array of positions: the signed
distance ``rho`` to its surface (negative inside) and the unit normal ``grad rho``, which points
away from the obstacle. The nearest boundary point of eq. 6, ``X_obs``, is then
``X - rho * grad rho``. A :class:`World` holds the shapes of a scenario and turns these answers
into :class:`Contacts`, the UAV-obstacle pairs within an influence radius, which is all the
potential fields need.

Shapes group several obstacles when that vectorizes (``Circles`` holds every circle or sphere of a
scenario); obstacles are numbered globally in scenario order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class Shape(Protocol):
    """What every obstacle shape provides.

    1. ``dim``: the space dimension (2 or 3); ``count``: how many obstacles the shape holds.
    2. ``signed_distance(X)``: ``(n, count)`` distances from the ``(n, d)`` points to each surface,
       negative inside.
    3. ``normal(X, which)``: for ``(p, d)`` points and ``(p,)`` local obstacle indices, the unit
       gradient of the signed distance, ``(p, d)``; a zero vector where it is undefined.
    4. ``bounds()``: ``(lo, hi)``, each ``(d,)``, a box containing the shape.
    """

    dim: int
    count: int

    def signed_distance(self, X: np.ndarray) -> np.ndarray: ...

    def normal(self, X: np.ndarray, which: np.ndarray) -> np.ndarray: ...

    def bounds(self) -> tuple[np.ndarray, np.ndarray]: ...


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
        diff = X[:, None, :] - self.centers[None, :, :]
        return np.sqrt(np.einsum("nmd,nmd->nm", diff, diff)) - self.radii

    def normal(self, X: np.ndarray, which: np.ndarray) -> np.ndarray:
        v = X - self.centers[which]
        return _unit(v, np.linalg.norm(v, axis=1))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        r = self.radii[:, None]
        return (self.centers - r).min(axis=0), (self.centers + r).max(axis=0)


class Polygon:
    """A simple polygon in 2D; the distance is the exact distance to its boundary.

    Parameters
    ----------
    vertices
        ``(k, 2)`` vertices in order (either orientation), ``k >= 3``, not repeating the first.
    """

    dim = 2
    count = 1

    def __init__(self, vertices: np.ndarray) -> None:
        self.vertices = np.asarray(vertices, dtype=float)
        self._a = self.vertices
        self._b = np.roll(self.vertices, -1, axis=0)
        self._ab = self._b - self._a
        self._ab2 = np.einsum("kd,kd->k", self._ab, self._ab)

    def _nearest_on_boundary(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest boundary point ``(n, 2)`` and its distance ``(n,)``."""
        ax = X[:, None, :] - self._a[None, :, :]
        s = np.clip(np.einsum("nkd,kd->nk", ax, self._ab) / self._ab2, 0.0, 1.0)
        foot = self._a[None] + s[..., None] * self._ab[None]
        gap = X[:, None, :] - foot
        d2 = np.einsum("nkd,nkd->nk", gap, gap)
        edge = np.argmin(d2, axis=1)
        rows = np.arange(X.shape[0])
        return foot[rows, edge], np.sqrt(d2[rows, edge])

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

    def normal(self, X: np.ndarray, which: np.ndarray) -> np.ndarray:
        foot, dist = self._nearest_on_boundary(X)
        sign = np.where(self._inside(X), -1.0, 1.0)
        return sign[:, None] * _unit(X - foot, dist)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


@dataclass(frozen=True)
class Contacts:
    """UAV-obstacle pairs closer than a query radius.

    Attributes
    ----------
    uav, obstacle
        ``(p,)`` indices of the pair (obstacles numbered in scenario order).
    dist
        ``(p,)`` signed distance ``rho`` of the UAV to the obstacle surface.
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


class World:
    """The obstacles of a scenario.

    Parameters
    ----------
    shapes
        Shapes in scenario order; all of dimension ``dim``.
    dim
        Space dimension, 2 or 3.
    """

    def __init__(self, shapes: Sequence[Shape], dim: int) -> None:
        self.shapes = list(shapes)
        self.dim = dim
        counts = [s.count for s in self.shapes]
        self.offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.intp)
        self.n_obstacles = int(self.offsets[-1])

    def signed_distance(self, X: np.ndarray) -> np.ndarray:
        """Dense ``(n, m)`` signed distances of every UAV to every obstacle."""
        if not self.shapes:
            return np.zeros((X.shape[0], 0))
        return np.concatenate([s.signed_distance(X) for s in self.shapes], axis=1)

    def query(self, X: np.ndarray, radius: float) -> Contacts:
        """Pairs with ``rho < radius``, with their normals, and every UAV's clearance."""
        n = X.shape[0]
        uav, obstacle, dist, normal = [], [], [], []
        clearance = np.full(n, np.inf)
        for shape, offset in zip(self.shapes, self.offsets, strict=False):
            rho = shape.signed_distance(X)
            np.minimum(clearance, rho.min(axis=1), out=clearance)
            i, j = np.nonzero(rho < radius)
            if i.size:
                uav.append(i)
                obstacle.append(j + offset)
                dist.append(rho[i, j])
                normal.append(shape.normal(X[i], j))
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

    def nearest(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each UAV's nearest obstacle: its index ``(n,)``, the signed distance ``rho`` ``(n,)``
        and the nearest boundary point ``X_obs = X - rho grad rho`` ``(n, d)`` (eq. 6).

        Requires at least one obstacle.
        """
        dist = self.signed_distance(X)
        which = np.argmin(dist, axis=1)
        rho = dist[np.arange(X.shape[0]), which]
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
        lows, highs = zip(*(s.bounds() for s in self.shapes), strict=True)
        return np.min(lows, axis=0), np.max(highs, axis=0)
