"""UAV-UAV collisions: bodies of radius ``uavs.radius`` that overlap (not in the paper).

Two UAVs collide when their centres are closer than the sum of their radii. With every radius
0 (the paper's points) no pair can collide and nothing is computed. Pairs come from a k-d tree
query ([`pairs_within`][]), never an ``n x n`` matrix; a pair
counts once per entry into overlap, like an obstacle entry.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def pairs_within(X: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)``, ``i < j``, of UAVs whose centres are at most ``cutoff`` apart,
    in lexicographic order (so the sums over them have one order, whatever the tree's)."""
    if X.shape[0] < 2 or cutoff <= 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    pairs = cKDTree(X).query_pairs(cutoff, output_type="ndarray")
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return pairs[:, 0].astype(np.intp), pairs[:, 1].astype(np.intp)


class BodyContacts:
    """Overlapping UAV pairs, step after step."""

    def __init__(self, radii: np.ndarray) -> None:
        self.radii = radii
        self.reach = 2.0 * float(radii.max(initial=0.0))
        self.before = np.zeros(0, dtype=np.int64)

    def update(self, X: np.ndarray) -> tuple[int, tuple[int, int] | None]:
        """New overlaps at positions ``X`` (pairs not overlapping the step before) and one
        overlapping pair ``(i, j)`` (0-based), or ``None``."""
        if self.reach == 0.0:
            return 0, None
        i, j = pairs_within(X, self.reach)
        gap = np.linalg.norm(X[i] - X[j], axis=1) - self.radii[i] - self.radii[j]
        over = gap < 0
        codes = i[over].astype(np.int64) * X.shape[0] + j[over]
        new = np.setdiff1d(codes, self.before).size
        self.before = codes
        first = (int(i[over][0]), int(j[over][0])) if over.any() else None
        return new, first
