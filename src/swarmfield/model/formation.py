"""Leader-follower formation (paper section 2): virtual targets and the communication graph."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from swarmfield.model import topology


@dataclass(frozen=True)
class Formation:
    """The formation a scenario asks for.

    Parameters
    ----------
    goal
        ``(d,)`` the leader's fixed target ``X_g1``.
    offsets
        ``(n, d)`` the ``D_i`` of eq. 2, leader first with ``D_1 = 0``.
    edges
        ``(E, 2)`` undirected communication links, 0-based.
    """

    goal: np.ndarray
    offsets: np.ndarray
    edges: np.ndarray
    adjacency: sp.csr_array = field(init=False, repr=False)
    laplacian: sp.csr_array = field(init=False, repr=False)
    directed_edges: np.ndarray = field(init=False, repr=False)
    _cut_laplacians: dict[bytes, sp.csr_array] = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        edges = np.ascontiguousarray(self.edges, dtype=np.intp)
        a, lap, directed = _graph(self.offsets.shape[0], edges.tobytes())
        set_ = object.__setattr__
        set_(self, "adjacency", a)
        set_(self, "laplacian", lap)
        set_(self, "directed_edges", directed)

    @property
    def n(self) -> int:
        """Number of UAVs."""
        return self.offsets.shape[0]

    def laplacian_without(self, cut: np.ndarray) -> sp.csr_array:
        """The Laplacian with the links flagged in ``cut`` (``(E,)``, rows of ``edges``)
        removed; each distinct cut is built once."""
        key = np.packbits(cut).tobytes()
        if key not in self._cut_laplacians:
            lap = topology.laplacian(topology.adjacency(self.n, self.edges[~cut]))
            self._cut_laplacians[key] = lap
        return self._cut_laplacians[key]

    def targets(
        self, X: np.ndarray, goal: np.ndarray | None = None, offsets: np.ndarray | None = None
    ) -> np.ndarray:
        """Virtual targets ``X_gi`` (eq. 2), ``(n, d)``: the leader's goal, else ``X_1 - D_i``;
        ``goal`` and ``offsets`` in place of the formation's (guidance's sub-goal and column)."""
        goals = X[0] - (self.offsets if offsets is None else offsets)
        goals[0] = self.goal if goal is None else goal
        return goals

    def slot_error(self, X: np.ndarray) -> np.ndarray:
        """Each follower's distance from its slot ``X_1 - D_i``, ``(n,)``, zero for the leader."""
        return np.linalg.norm(X + self.offsets - X[..., :1, :], axis=-1)


@lru_cache(maxsize=64)
def _graph(n: int, edges: bytes) -> tuple[sp.csr_array, sp.csr_array, np.ndarray]:
    """The adjacency, Laplacian and directed links of ``n`` UAVs and the 0-based links
    ``edges`` (``intp`` pairs as bytes), built once for the runs of a study that share them
    (shared, so never changed in place; left writeable, as numba compiles read-only arrays
    as a type of their own)."""
    a = topology.adjacency(n, np.frombuffer(edges, dtype=np.intp).reshape(-1, 2))
    # Sparse at every size: its product sums each row in index order, which the compiled
    # engine repeats to the bit (a dense BLAS product may not).
    lap = topology.laplacian(a)
    coo = a.tocoo()
    return a, lap, np.stack([coo.row, coo.col], axis=1).astype(np.intp)
