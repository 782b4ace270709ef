"""The navigation graph: edges with relative positions, Dijkstra shortest sequences, Eq. 3 sums."""

import itertools

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from predinav.model.graph import GraphError, NavigationGraph


def _random_graph(seed: int, n: int = 12, p: float = 0.3):
    rng = np.random.default_rng(seed)
    g = NavigationGraph()
    pos = rng.uniform(-5, 5, (n, 2))
    for _ in range(n):
        g.add_place_cell(np.zeros(1, int), np.zeros((1, 2)))
    for a, b in itertools.combinations(range(n), 2):
        if rng.random() < p:
            g.link(a, b, pos[b] - pos[a] + rng.normal(0, 0.05, 2))
    return g


@pytest.mark.parametrize("seed", range(5))
def test_shortest_paths_match_scipy(seed):
    g = _random_graph(seed)
    n = len(g)
    w = np.zeros((n, n))
    for a, b, off in g.edges():
        w[a, b] = w[b, a] = np.hypot(*off)
    dist = dijkstra(csr_matrix(w), directed=False)
    for a in range(n):
        reach = g.reach_from(a)
        for b in range(n):
            if np.isinf(dist[a, b]):
                assert b not in reach and g.shortest_path(a, b) is None
                continue
            assert reach[b].length == pytest.approx(dist[a, b])
            path = g.shortest_path(a, b)
            assert path[0] == a and path[-1] == b
            # Eq. 3: the relative position is the sum of the edges along the sequence
            total = sum((g.neighbours(u)[v] for u, v in itertools.pairwise(path)), np.zeros(2))
            np.testing.assert_allclose(g.relative_position(a, b), total)
            assert reach[b].hops == len(path) - 1


def test_edges_are_antisymmetric_and_removable():
    g = NavigationGraph()
    for _ in range(3):
        g.add_place_cell(np.zeros(1, int), np.zeros((1, 2)))
    g.link(0, 1, np.array([1.5, 0.0]))
    g.link(1, 2, np.array([0.0, 1.5]))
    np.testing.assert_array_equal(g.neighbours(1)[0], [-1.5, 0.0])
    np.testing.assert_allclose(g.relative_position(2, 0), [-1.5, -1.5])
    v = g.version
    g.unlink(0, 1)
    assert g.version > v and not g.has_edge(1, 0) and g.relative_position(0, 2) is None
    with pytest.raises(GraphError):
        g.unlink(0, 1)
    with pytest.raises(GraphError):
        g.link(0, 0, np.zeros(2))
    with pytest.raises(GraphError):
        g[7]
