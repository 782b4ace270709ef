"""The Killian Court pose graph through the project's pose-graph relaxation: both back ends, and the
chi-square gate on the log's own loop closures."""

from __future__ import annotations

import numpy as np
import pytest

from predinav.evaluation.trajectory import se2_relative, wrap_angle
from predinav.model.posegraph import PoseGraph, RelaxParams
from predinav.sensors.g2o import optimize, parse_g2o
from predinav.sensors.killian import killian_path, read_g2o_bytes


@pytest.fixture(scope="module")
def graph():
    return parse_g2o(read_g2o_bytes(killian_path()).decode().splitlines()).graph


@pytest.fixture(scope="module")
def reference(graph):
    res = optimize(graph, method="gauss-newton")
    assert res.success
    return res.poses


def test_gtsam_reaches_the_reference(graph, reference) -> None:
    pytest.importorskip("gtsam")
    # the same objective up to GTSAM's logarithmic residual: measured 32 um apart at most
    g = PoseGraph.from_arrays(
        graph.poses,
        graph.edges,
        graph.measurements,
        graph.information,
        params=RelaxParams(backend="gtsam", gate_probability=None),
    )
    assert g.relax().success
    assert np.linalg.norm(g.poses[:, :2] - reference[:, :2], axis=1).max() < 1e-4
    assert np.abs(wrap_angle(g.poses[:, 2] - reference[:, 2])).max() < 1e-5


def test_the_gate_keeps_the_logs_closures_and_rejects_a_false_one(graph, reference) -> None:
    g = PoseGraph.from_arrays(
        graph.poses, graph.edges, graph.measurements, graph.information, loop=~graph.sequential
    )
    # scans 100 and 2000 are about 100 m apart; this closure claims they are 1 m apart
    assert np.linalg.norm(reference[100, :2] - reference[2000, :2]) > 50.0
    fake = se2_relative(reference[100], reference[100]) + [1.0, 0.0, 0.0]
    false = g.add_loop_closure(100, 2000, fake, information=graph.information[-1])
    res = g.relax()
    assert [r.edge for r in res.rejected] == [false]
    assert np.linalg.norm(g.poses[:, :2] - reference[:, :2], axis=1).max() < 1e-6
