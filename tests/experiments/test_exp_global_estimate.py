"""The global estimate (evaluation only): edges chained from the first place cell, anchored."""

import numpy as np
import pytest

from predinav.evaluation.global_estimate import GlobalEstimator, anchor, pose_errors
from predinav.model.graph import NavigationGraph


def test_anchor_rotates_and_translates_into_the_world():
    # the model's frame: x along the first heading (north here), y to its left (west)
    pose = anchor(np.array([3.0, 3.0, np.pi / 2]), np.array([1.0, 0.5]), 0.1)
    np.testing.assert_allclose(pose, [3.0 - 0.5, 3.0 + 1.0, np.pi / 2 + 0.1])


def test_chained_edges_plus_local_estimate():
    g = NavigationGraph()
    for _ in range(3):
        g.add_place_cell(np.zeros(1, int), np.zeros((1, 2)))
    g.link(0, 1, np.array([1.5, 0.0]))
    g.link(1, 2, np.array([1.5, 0.3]))
    est = GlobalEstimator(np.array([10.0, 5.0, 0.0]))
    np.testing.assert_allclose(est(g, 2, np.array([0.1, -0.1]), 0.2), [13.1, 5.2, 0.2])
    assert np.all(np.isnan(est(g, None, np.zeros(2), 0.0)))
    g.add_place_cell(np.zeros(1, int), np.zeros((1, 2)))  # not connected
    assert np.all(np.isnan(est(g, 3, np.zeros(2), 0.0)))
    assert set(est.world_cell_positions(g)) == {0, 1, 2}


def test_pose_errors():
    gt = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, np.pi - 0.01]])
    est = np.array([[0.3, 0.4, np.deg2rad(2.0)], [1.0, 1.0, -np.pi + 0.01]])
    e = pose_errors(gt, est)
    np.testing.assert_allclose(e.position_bu, [0.5, 0.0])
    np.testing.assert_allclose(e.heading_deg, [2.0, np.rad2deg(0.02)], atol=1e-9)
    assert e.mean_position == pytest.approx(0.25) and e.max_position == pytest.approx(0.5)
