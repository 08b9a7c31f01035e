"""Communication graph of the formation (paper section 2.2, eq. 3).

The graph is undirected; UAVs are numbered from 0 in code and from 1 in scenario files.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components


def adjacency(n: int, edges: Sequence[tuple[int, int]]) -> sp.csr_array:
    """Symmetric 0/1 adjacency matrix ``A`` of eq. 3.

    Parameters
    ----------
    n
        Number of UAVs.
    edges
        Undirected edges as 0-based index pairs ``(i, j)``, ``i != j``.

    Returns
    -------
    scipy.sparse.csr_array
        ``(n, n)`` with ``a_ij = a_ji = 1`` for every edge.
    """
    e = np.asarray(edges, dtype=np.intp).reshape(-1, 2)
    rows = np.concatenate([e[:, 0], e[:, 1]])
    cols = np.concatenate([e[:, 1], e[:, 0]])
    a = sp.csr_array((np.ones(rows.size), (rows, cols)), shape=(n, n))
    a.data[:] = 1.0  # duplicate edges must not count twice
    return a


def degree(a: sp.csr_array) -> np.ndarray:
    """Degrees ``lambda_i = sum_j a_ij``: the diagonal of ``D(G)`` in section 2.2."""
    return np.asarray(a.sum(axis=1)).ravel()


def laplacian(a: sp.csr_array) -> sp.csr_array:
    """Graph Laplacian ``L = D(G) - A(G)`` (section 2.2)."""
    return (sp.diags_array(degree(a)) - a).tocsr()


def is_connected(a: sp.csr_array) -> bool:
    """Whether the undirected graph with adjacency ``a`` is connected."""
    n_components, _ = connected_components(a, directed=False)
    return n_components == 1
