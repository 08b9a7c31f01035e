"""Culling UAV-obstacle pairs with a k-d tree of the obstacles' bounding spheres.

An obstacle inside a sphere of centre ``c`` and radius ``R`` is at least ``||X - c|| - R`` from a
point ``X``, so a query within ``radius`` need only measure the obstacles whose sphere centre is
within ``radius + R_max``, and the nearest obstacle is among those whose centre is within ``rho_1 +
R_max`` of ``X``, ``rho_1`` the distance to any one obstacle. The pairs that survive are measured
exactly by the shape ([`pair_distance`][swarmfield.model.geometry.Shape.pair_distance]), so the
answers equal the dense ones; the work and the memory grow with the pairs found, not with ``n x m``.
[`World`][swarmfield.model.geometry.World] decides when to use it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from swarmfield.errors import ScenarioError

if TYPE_CHECKING:
    from swarmfield.model.geometry import Shape

#: Neighbours asked for first by [`SphereIndex.nearest`][]; rows that need more ask again
#: with four times as many.
FIRST_NEIGHBOURS = 4
#: Relative widening of the search bounds, so a candidate whose sphere distance equals the
#: bound to the last bits is still measured.
BOUND_SLACK = 1e-9


def least_per_row(
    row: np.ndarray, value: np.ndarray, index: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For entries sorted by ``row``: each row present, its smallest ``value`` and the
    ``index`` there (ties to the smallest index), what ``argmin`` over a dense row picks."""
    starts = np.flatnonzero(np.r_[True, row[1:] != row[:-1]])
    least = np.minimum.reduceat(value, starts)
    counts = np.diff(np.r_[starts, row.size])
    at_least = value == np.repeat(least, counts)
    pick = np.minimum.reduceat(np.where(at_least, index, np.iinfo(np.intp).max), starts)
    return row[starts], least, pick


class SphereIndex:
    """A k-d tree over one shape's bounding spheres ([`Shape.spheres`][]).

    Parameters
    ----------
    shape
        The shape whose obstacles are indexed; it does not change afterwards.
    """

    def __init__(self, shape: Shape) -> None:
        self.shape = shape
        centres, self.radii = shape.spheres()
        self.tree = cKDTree(centres)
        self.r_max = float(self.radii.max())

    def pairs(
        self, X: np.ndarray, uavs: cKDTree, radius: float, limit: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """UAV-obstacle pairs with signed distance ``rho < radius``: ``(uav, obstacle, rho)``,
        sorted by UAV, then obstacle (the order of ``np.nonzero`` on the dense matrix).

        Parameters
        ----------
        X
            ``(n, d)`` UAV positions.
        uavs
            ``cKDTree(X)``, shared between the shapes of one query.
        radius
            Query radius.
        limit
            Most pairs within reach; more raise [`ScenarioError`][] (counted first, only
            when ``n x m`` is above it, so the memory is never spent).
        """
        reach = (radius + self.r_max) * (1.0 + BOUND_SLACK)
        if X.shape[0] * self.shape.count > limit:
            found = int(uavs.count_neighbors(self.tree, reach))
            if found > limit:
                raise ScenarioError(
                    f"planner.rho0: {found:,} UAV-obstacle pairs within rho0 plus the largest "
                    f"obstacle in one step, over the limit of {limit:,}; lower rho0"
                )
        found = uavs.sparse_distance_matrix(self.tree, reach, output_type="ndarray")
        i = found["i"].astype(np.intp)
        j = found["j"].astype(np.intp)
        maybe = found["v"] - self.radii[j] < radius * (1.0 + BOUND_SLACK) + BOUND_SLACK
        i, j = i[maybe], j[maybe]
        order = np.argsort(i * self.shape.count + j)
        i, j = i[order], j[order]
        rho = self.shape.pair_distance(X[i], j)
        near = rho < radius
        return i[near], j[near], rho[near]

    def nearest(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each point's nearest obstacle (ties to the lowest index) and its signed distance,
        ``(n,)`` each, equal to ``argmin`` and ``min`` of the dense distances."""
        count = self.shape.count
        _, which = self.tree.query(X, k=1)
        which = np.asarray(which, dtype=np.intp)
        rho = self.shape.pair_distance(X, which)
        # A nearer obstacle has its sphere centre within ``rho + R_max``.
        bound = (rho + self.r_max) * (1.0 + BOUND_SLACK) + BOUND_SLACK
        rows = np.arange(X.shape[0])
        k = min(FIRST_NEIGHBOURS, count)
        while rows.size:
            dist, cand = self.tree.query(
                X[rows], k=k, distance_upper_bound=float(bound[rows].max())
            )
            dist = dist.reshape(rows.size, k)
            cand = cand.reshape(rows.size, k)
            r, c = np.nonzero(dist <= bound[rows, None])
            obstacle = cand[r, c].astype(np.intp)
            value = self.shape.pair_distance(X[rows[r]], obstacle)
            found, least, pick = least_per_row(r, value, obstacle)
            which[rows[found]] = pick
            rho[rows[found]] = least
            # All k found lie within the row's bound: more may, unless all were asked for.
            more = (dist[:, -1] <= bound[rows]) & (k < count)
            rows = rows[more]
            k = min(4 * k, count)
        return which, rho
