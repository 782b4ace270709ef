"""Least-squares placement of place cells through every edge of the graph (issue 7's figures)."""

from __future__ import annotations

import numpy as np
import pytest

from predinav.evaluation.global_estimate import GlobalEstimator, relaxed_cell_positions
from predinav.model.graph import NavigationGraph


def _graph(n: int) -> NavigationGraph:
    g = NavigationGraph()
    for _ in range(n):
        g.add_place_cell(np.zeros(1, np.int8), np.zeros((1, 2)))
    return g


def test_a_loop_spreads_its_disagreement_evenly() -> None:
    # a square whose closing edge says 1.2 instead of 1: each of the 4 edges takes 0.05
    g = _graph(4)
    g.link(0, 1, np.array([1.0, 0.0]))
    g.link(1, 2, np.array([0.0, 1.0]))
    g.link(2, 3, np.array([-1.0, 0.0]))
    g.link(3, 0, np.array([0.0, -1.2]))
    p = relaxed_cell_positions(g, 0)
    assert p[0] == pytest.approx([0.0, 0.0])
    assert p[1] == pytest.approx([1.0, 0.05])
    assert p[2] == pytest.approx([1.0, 1.1])
    assert p[3] == pytest.approx([0.0, 1.15])


def test_without_loops_it_is_the_chain_of_edges() -> None:
    rng = np.random.default_rng(0)
    g = _graph(30)
    for k in range(1, 30):  # a tree: each cell linked to an earlier one
        g.link(int(rng.integers(0, k)), k, rng.normal(0.0, 1.0, 2))
    g.add_place_cell(np.zeros(1, np.int8), np.zeros((1, 2)))  # cell 30: not connected
    relaxed = relaxed_cell_positions(g, 0)
    chained = GlobalEstimator(np.zeros(3)).cell_positions(g)
    assert set(relaxed) == set(chained) == set(range(30))
    for k in chained:
        assert relaxed[k] == pytest.approx(chained[k], abs=1e-9)


def test_single_cell_and_unknown_origin() -> None:
    g = _graph(1)
    assert relaxed_cell_positions(g, 0) == {0: pytest.approx([0.0, 0.0])}
    assert relaxed_cell_positions(g, 5) == {}


def test_removed_edges_no_longer_count() -> None:
    g = _graph(3)
    g.link(0, 1, np.array([1.0, 0.0]))
    g.link(1, 2, np.array([1.0, 0.0]))
    g.link(0, 2, np.array([3.0, 0.0]))
    assert relaxed_cell_positions(g, 0)[2][0] == pytest.approx(8.0 / 3.0)
    g.unlink(0, 2)
    assert relaxed_cell_positions(g, 0)[2][0] == pytest.approx(2.0)
    # and the shortest sequences forget the removed edge's length too
    assert g.reach_from(0)[2].length == pytest.approx(2.0)
    g.link(0, 2, np.array([0.5, 0.0]))
    assert g.reach_from(0)[2].length == pytest.approx(0.5)
