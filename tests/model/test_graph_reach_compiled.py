"""The compiled shortest sequences (``reach_from``, ``reach_table``) are those of the plain
Python Dijkstra (``reach_from_reference``): the same place cells in the same order, the same
sums, the same ties, through links replaced, removed and made again."""

from __future__ import annotations

import numpy as np
import pytest

from predinav.model.graph import NavigationGraph


def _graph(rng: np.random.Generator, n: int, edges: int, ties: bool) -> NavigationGraph:
    g = NavigationGraph()
    for _ in range(n):
        g.add_place_cell(np.zeros(0, np.int8), np.zeros((0, 2)))
    for _ in range(edges):
        a, b = (int(v) for v in rng.integers(0, n, 2))
        if a == b:
            continue
        off = np.round(rng.uniform(-2, 2, 2)) if ties else rng.uniform(-2, 2, 2)
        g.link(a, b, off)  # replaces an edge already there
        if rng.random() < 0.15:
            g.unlink(a, b)
            if rng.random() < 0.5:
                g.link(b, a, -off)  # made again, from the other end
    return g


def _assert_same(g: NavigationGraph, source: int) -> None:
    fast, ref = g.reach_from(source), g.reach_from_reference(source)
    assert list(fast) == list(ref)
    for k, r in ref.items():
        f = fast[k]
        np.testing.assert_array_equal(f.position, r.position)
        assert (f.length, f.hops, f.previous) == (r.length, r.hops, r.previous)
        assert type(f.length) is type(r.length) and type(f.hops) is type(r.hops)
        assert type(f.previous) is type(r.previous)
    t = g.reach_table(source)
    assert t.ids.tolist() == list(ref)
    np.testing.assert_array_equal(t.position, np.array([r.position for r in ref.values()]))
    assert t.previous.tolist() == [-1 if r.previous is None else r.previous for r in ref.values()]


@pytest.mark.parametrize("ties", [False, True])
@pytest.mark.parametrize("seed", range(5))
def test_random_graphs_give_the_reference_sequences(seed, ties) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(15):
        n = int(rng.integers(1, 80))
        g = _graph(rng, n, int(rng.integers(0, 4 * n)), ties)
        for source in range(0, n, 5):
            _assert_same(g, source)


def test_the_arrays_follow_every_change() -> None:
    rng = np.random.default_rng(9)
    g = _graph(rng, 40, 120, ties=True)
    for _ in range(200):
        a, b = (int(v) for v in rng.integers(0, len(g), 2))
        if rng.random() < 0.1:
            g.add_place_cell(np.zeros(0, np.int8), np.zeros((0, 2)))
        elif a != b and g.has_edge(a, b) and rng.random() < 0.5:
            g.unlink(a, b)
        elif a != b:
            g.link(a, b, rng.uniform(-1, 1, 2))
        _assert_same(g, int(rng.integers(0, len(g))))


def test_a_lone_place_cell_reaches_itself_only() -> None:
    g = NavigationGraph()
    g.add_place_cell(np.zeros(0, np.int8), np.zeros((0, 2)))
    g.add_place_cell(np.zeros(0, np.int8), np.zeros((0, 2)))
    _assert_same(g, 1)
    assert list(g.reach_from(1)) == [1]
