"""Communication graph (eq. 3): adjacency, degree and Laplacian properties."""

from __future__ import annotations

import numpy as np

from swarmfield.model import topology

PAPER_EDGES = [(0, 1), (0, 3), (0, 4), (1, 2), (2, 3), (3, 4)]


def test_paper_graph_adjacency_and_degrees():
    a = topology.adjacency(5, PAPER_EDGES).toarray()
    assert (a == a.T).all() and np.diag(a).sum() == 0
    assert a.sum() == 2 * len(PAPER_EDGES)
    np.testing.assert_array_equal(
        topology.degree(topology.adjacency(5, PAPER_EDGES)), [3, 2, 2, 3, 2]
    )


def test_duplicate_edges_count_once():
    a = topology.adjacency(3, [(0, 1), (1, 0), (0, 1), (1, 2)]).toarray()
    np.testing.assert_array_equal(a, [[0, 1, 0], [1, 0, 1], [0, 1, 0]])


def test_laplacian_is_symmetric_psd_with_zero_row_sums(rng):
    for _ in range(20):
        n = int(rng.integers(2, 12))
        edges = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.4]
        lap = topology.laplacian(topology.adjacency(n, edges)).toarray()
        np.testing.assert_allclose(lap, lap.T)
        np.testing.assert_allclose(lap.sum(axis=1), 0.0, atol=1e-12)
        eig = np.linalg.eigvalsh(lap)
        assert eig.min() > -1e-10
        # Multiplicity of the zero eigenvalue = number of connected components.
        zero = int(np.sum(np.abs(eig) < 1e-9))
        connected = topology.is_connected(topology.adjacency(n, edges))
        assert connected == (zero == 1)


def test_connectivity():
    assert topology.is_connected(topology.adjacency(5, PAPER_EDGES))
    assert not topology.is_connected(topology.adjacency(5, [(0, 1), (2, 3), (3, 4)]))


def test_laplacian_without_cut_links_drops_them():
    from swarmfield.model.formation import Formation

    f = Formation(np.zeros(2), np.zeros((5, 2)), np.array(PAPER_EDGES))
    cut = np.array([True, False, False, False, True, False])  # links 1-2 and 3-4
    kept = [e for e, c in zip(PAPER_EDGES, cut, strict=True) if not c]
    want = topology.laplacian(topology.adjacency(5, kept)).toarray()
    np.testing.assert_array_equal(f.laplacian_without(cut).toarray(), want)
    assert want[0, 1] == 0 and want[0, 3] == -1
    uncut = f.laplacian_without(np.zeros(6, dtype=bool)).toarray()
    np.testing.assert_array_equal(uncut, f.laplacian.toarray())
