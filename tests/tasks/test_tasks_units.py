"""Unit tests of the tasks' building blocks: steering, reachability, sequences, parameters."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from predinav.experiments.repeat import trajectory_deviation
from predinav.tasks import (
    Outcome,
    TaskError,
    TaskParams,
    reachable,
    route_sequence,
    steer,
    view_points,
)
from predinav.tasks.base import inhibit_switching


def test_steer_turns_toward_target_clipped_to_turn_rate() -> None:
    p = TaskParams(turn_rate_deg=5.0, heading_tolerance_deg=4.0, speed=0.05)
    kind, value = steer(np.array([0.0, 1.0]), p)  # 90 degrees to the left
    assert kind == "turn" and value == pytest.approx(math.radians(5.0))
    kind, value = steer(np.array([1.0, -0.05]), p)  # 2.9 degrees right: within tolerance
    assert kind == "forward" and value == pytest.approx(0.05)
    kind, value = steer(np.array([1.0, -0.2]), p)  # 11.3 degrees right
    assert kind == "turn" and value == pytest.approx(-math.radians(5.0))


def test_steer_never_moves_past_the_target() -> None:
    p = TaskParams(speed=0.05)
    assert steer(np.array([0.02, 0.0]), p) == ("forward", pytest.approx(0.02))


def test_reachable_field_of_view_distance_and_obstacles() -> None:
    p = TaskParams(clearance=0.5, fov_deg=180.0, fov_margin_deg=5.0, max_target_distance=25.0)
    targets = np.array([[5.0, 0.0], [-3.0, 0.0], [0.2, -3.0], [30.0, 0.0], [0.0, 5.0]])
    free = reachable(targets, np.zeros((0, 2)), p)
    # ahead: yes; behind: no; 86 degrees right (outside the margin): no; too far: no; 90 left: no
    assert free.tolist() == [True, False, False, False, False]
    wall = np.array([[2.5, y] for y in np.arange(-3.0, 3.01, 1.0)])  # a wall across the way
    assert not reachable(np.array([[5.0, 0.0]]), wall, p)[0]
    # a cue beside the way, farther than the clearance, does not block it
    assert reachable(np.array([[5.0, 0.0]]), np.array([[2.5, 0.6]]), p)[0]
    # nor a cue beyond the target
    assert reachable(np.array([[5.0, 0.0]]), np.array([[5.7, 0.0]]), p)[0]


def test_view_points_inverts_the_tanh_depth() -> None:
    angles = np.array([-0.5, 0.0, 0.5])
    depth = np.tanh(np.array([2.0, 4.0, 1.0]) / 10.0)
    depth[2] = 1.0  # nothing seen along that ray
    pts = view_points(depth, angles, 10.0)
    assert pts.shape == (2, 2)
    np.testing.assert_allclose(pts[0], [2.0 * math.cos(-0.5), 2.0 * math.sin(-0.5)], atol=1e-9)
    np.testing.assert_allclose(pts[1], [4.0, 0.0], atol=1e-9)


def test_route_sequence_collapses_back_and_forth_switches() -> None:
    cells = np.array([-1, 0, 0, 1, 1, 2, 1, 2, 3, 3, 0])
    assert route_sequence(cells) == [0, 1, 2, 3, 0]


def test_task_params_validation_names_the_field() -> None:
    with pytest.raises(TaskError, match="goal_radius"):
        TaskParams(goal_radius=0.0)
    with pytest.raises(TaskError, match="max_steps"):
        TaskParams(max_steps=0)
    with pytest.raises(TaskError, match="improvement"):
        TaskParams(improvement=-1.0)
    assert str(Outcome.REACHED) == "reached"


def test_trajectory_deviation_matches_brute_force() -> None:
    rng = np.random.default_rng(3)
    ref = np.cumsum(rng.normal(size=(30, 2)), axis=0)
    pts = ref[rng.integers(0, 30, 50)] + rng.normal(scale=0.5, size=(50, 2))
    fine = np.concatenate(
        [
            a + np.linspace(0, 1, 2001)[:, None] * (b - a)
            for a, b in zip(ref[:-1], ref[1:], strict=True)
        ]
    )
    brute = np.min(np.hypot(*(pts[:, None, :] - fine[None]).transpose(2, 0, 1)), axis=1)
    np.testing.assert_allclose(trajectory_deviation(pts, ref), brute, atol=2e-3)
    assert np.all(trajectory_deviation(ref, ref) < 1e-9)


def test_inhibit_switching_restricts_tracking_through_the_navigator_hook() -> None:
    """The restriction is the Navigator's declared hook: the graph is left as it is, the
    tracking step sees only the allowed neighbours, and the hook is restored afterwards."""
    from predinav import Context
    from predinav.model.navigator import Event, Navigator

    nav = Navigator()
    rng = np.random.default_rng(3)
    cues = rng.uniform(-4, 4, size=(40, 2))
    types = rng.integers(0, 4, size=40).astype(np.int8)
    nav.step(Context(types, cues))  # place cell 0 at the origin
    g = nav.graph
    # a neighbour 0.6 BU ahead storing the same cues in its own frame
    g.add_place_cell(types, cues - np.array([0.6, 0.0]))
    g.link(0, 1, np.array([0.6, 0.0]))
    seen = Context(types, cues - np.array([0.5, 0.0]))  # the agent moved 0.5 BU ahead

    restricted = Navigator()
    restricted.step(Context(types, cues))
    restricted.graph.add_place_cell(types, cues - np.array([0.6, 0.0]))
    restricted.graph.link(0, 1, np.array([0.6, 0.0]))
    calls: list[int] = []

    def nothing(active: int) -> set[int]:
        calls.append(active)
        return set()

    with inhibit_switching(restricted, nothing):
        assert restricted.switch_filter is nothing
        est_r = restricted.step(seen)
        assert set(restricted.graph.neighbours(0)) == {1}  # the graph itself is untouched
    assert restricted.switch_filter is None
    assert calls == [0]
    est = nav.step(seen)
    assert Event.SWITCHED in est.events and est.place_cell == 1
    assert Event.SWITCHED not in est_r.events and est_r.place_cell == 0
    assert "neighbours" not in vars(g) and "neighbours" not in vars(restricted.graph)


def test_controllers_do_not_import_the_simulator() -> None:
    code = "import sys, predinav.tasks; print('predinav.sim' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
