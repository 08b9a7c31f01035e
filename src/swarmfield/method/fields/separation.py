"""UAV-UAV separation: a repulsion between UAV bodies closer than a radius (not in the paper).

The paper's UAVs are points that never meet. ``planner.separation: {radius: R, gain: K}`` adds,
for every pair whose gap ``s = ||X_i - X_j|| - r_i - r_j`` (``r`` the body radii of
``uavs.radius``) is below ``R``, the potential of the classical obstacle repulsion (eq. 6) with
the gap in place of the obstacle distance,

``U_ij = K / 2 (1 / s - 1 / R)^2``, and the force on ``i`` ``-grad_i U_ij =
K (1 / s - 1 / R) / s^2 (X_i - X_j) / ||X_i - X_j||``,

equal and opposite on ``j``. Pairs come from a k-d tree query
([`swarmfield.model.bodies.pairs_within`][]), never an ``n x n`` matrix. Two UAVs at the same point
(4.3's paper starts put two pairs there) are pushed apart along a direction fixed by their indices,
so the run stays deterministic.
"""

from __future__ import annotations

import numpy as np

from swarmfield.method.fields._pairs import RHO_FLOOR, sum_by_uav
from swarmfield.model.bodies import pairs_within

#: Below this centre distance two UAVs count as coincident (no direction between them).
COINCIDENT = 1e-12
GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def _directions(X: np.ndarray, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors from ``j`` to ``i`` and the centre distances; coincident pairs get a
    direction set by their indices (a golden-angle sequence, in the x-y plane)."""
    v = X[i] - X[j]
    d = np.linalg.norm(v, axis=1)
    unit = np.divide(v, d[:, None], out=np.zeros_like(v), where=d[:, None] > COINCIDENT)
    same = d <= COINCIDENT
    if same.any():
        angle = 2.0 * np.pi * ((i[same] * X.shape[0] + j[same]) * GOLDEN % 1.0)
        unit[same] = 0.0
        unit[same, 0], unit[same, 1] = np.cos(angle), np.sin(angle)
    return unit, d


def _gaps(d: np.ndarray, radii: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    return np.maximum(d - radii[i] - radii[j], RHO_FLOOR)


def separation(X: np.ndarray, radii: np.ndarray, radius: float, gain: float) -> np.ndarray:
    """Separation forces ``(n, d)`` on UAVs at ``X`` with body radii ``radii`` ``(n,)``."""
    i, j = pairs_within(X, radius + 2.0 * float(radii.max(initial=0.0)))
    unit, d = _directions(X, i, j)
    s = _gaps(d, radii, i, j)
    near = s < radius
    i, j, unit, s = i[near], j[near], unit[near], s[near]
    push = (gain * (1.0 / s - 1.0 / radius) / s**2)[:, None] * unit
    n = X.shape[0]
    return sum_by_uav(i, push, n) - sum_by_uav(j, push, n)


def separation_potential(X: np.ndarray, radii: np.ndarray, radius: float, gain: float) -> float:
    """The total separation potential ``sum_{i<j} U_ij``; [`separation`][] is minus its
    gradient."""
    i, j = pairs_within(X, radius + 2.0 * float(radii.max(initial=0.0)))
    _, d = _directions(X, i, j)
    s = _gaps(d, radii, i, j)
    s = s[s < radius]
    return float(np.sum(0.5 * gain * (1.0 / s - 1.0 / radius) ** 2))
