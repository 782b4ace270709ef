"""A deterministic synthetic stream of place cells (no model run needed), for the store tests.

Iteration i adds place cell i with a context drawn from a generator seeded by i, links it to
place cell i - 1 and, every third iteration, adds cues to place cell i - 1 (the context update)
and every fifth unlinks an older edge. ``build(k)`` replays k iterations.
"""

from __future__ import annotations

import numpy as np

from predinav.model.graph import NavigationGraph


def iterate(graph: NavigationGraph, i: int) -> None:
    """Apply iteration ``i`` to ``graph`` (which must hold place cells 0..i-1)."""
    rng = np.random.default_rng([7, i])
    n = int(rng.integers(0, 30))
    types = rng.integers(0, 8, n).astype(np.int8)
    xy = rng.normal(0.0, 2.0, (n, 2))
    grid = ((int(rng.integers(-5, 6)), int(rng.integers(-5, 6))),)
    pc = graph.add_place_cell(types, xy, grid)
    assert pc.id == i
    if i >= 1:
        graph.link(i - 1, i, rng.normal(0.0, 1.0, 2))
    if i >= 1 and i % 3 == 0:
        graph[i - 1].add_cues(rng.integers(0, 8, 5).astype(np.int8), rng.normal(5.0, 3.0, (5, 2)))
    if i >= 4 and i % 5 == 0 and graph.has_edge(i - 4, i - 3):
        graph.unlink(i - 4, i - 3)
    if i >= 6 and i % 7 == 0:
        graph.link(i - 6, i, rng.normal(0.0, 1.0, 2))  # a loop closure


def build(k: int) -> NavigationGraph:
    """The graph after iterations 0..k-1."""
    graph = NavigationGraph()
    for i in range(k):
        iterate(graph, i)
    return graph


def assert_same_graph(a: NavigationGraph, b: NavigationGraph) -> None:
    """Place cells (ids, contexts, grid cells) and edges exactly equal."""
    assert a.ids == b.ids
    for pa, pb in zip(a.place_cells, b.place_cells, strict=True):
        assert pa.id == pb.id
        assert pa.types.dtype == pb.types.dtype == np.int8
        np.testing.assert_array_equal(pa.types, pb.types)
        np.testing.assert_array_equal(pa.xy, pb.xy)
        assert pa.grid_cells == pb.grid_cells
        ca, cb = getattr(pa, "_counts", None), getattr(pb, "_counts", None)
        if ca is not None or cb is not None:  # context update by averaging keeps counts
            np.testing.assert_array_equal(ca, cb)
    ea, eb = a.edges(), b.edges()
    assert [(x, y) for x, y, _ in ea] == [(x, y) for x, y, _ in eb]
    for (_, _, oa), (_, _, ob) in zip(ea, eb, strict=True):
        np.testing.assert_array_equal(oa, ob)
