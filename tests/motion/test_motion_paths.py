"""Dense paths in the block world: resampling, freeing, and following with arrow-key commands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from predinav.motion import FollowerParams, FreeSpace, MotionError, PathFollower, free_path
from predinav.motion.paths import resample
from predinav.motion.sources import box_mapping
from predinav.sim import Agent, Pose, load_scenario


@pytest.fixture(scope="module")
def arena():
    return load_scenario("arena")


@pytest.fixture(scope="module")
def space(arena):
    fp = FollowerParams()
    return FreeSpace(arena.world, arena.radius, fp.margin, fp.grid_resolution)


def test_resample_keeps_the_polyline_at_equal_arc_length():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 1.0], [0.0, 1.0]])  # a pause
    pts = resample(square, 0.1)
    assert len(pts) == 30  # 3 BU of length, the end point excluded
    # every point lies on the polyline, at arc length 0.1 k
    s = np.arange(30) * 0.1
    expected = np.where(
        s[:, None] <= 1,
        np.stack([s, 0 * s], 1),
        np.where(s[:, None] <= 2, np.stack([1 + 0 * s, s - 1], 1), np.stack([3 - s, 1 + 0 * s], 1)),
    )
    np.testing.assert_allclose(pts, expected, atol=1e-12)


def test_projection_moves_points_out_of_blocks_only(arena, space):
    rng = np.random.default_rng(1)
    pts = rng.uniform(0.0, 22.0, (2000, 2))
    out = space.project(pts)
    r = arena.radius
    free_before = np.array([arena.world.is_free(x, y, r + space.margin + 0.05) for x, y in pts])
    np.testing.assert_array_equal(out[free_before], pts[free_before])  # clear points stay
    assert all(arena.world.is_free(x, y, r) for x, y in out)  # and every point is now free
    # a point in the middle of the red pillar (15..16, 5..6) goes to its nearest side
    (moved,) = space.project(np.array([[15.5, 5.9]]))
    assert moved[1] == pytest.approx(6.0 + r + space.margin, abs=space.res)
    assert 15.0 <= moved[0] <= 16.0


def test_free_path_is_free_and_evenly_spaced(arena, space):
    # a path straight through two pillars
    raw = np.stack([np.linspace(2.0, 20.0, 400), np.full(400, 5.5)], axis=1)
    path = free_path(space, raw, arena.speed)
    assert all(arena.world.is_free(x, y, arena.radius) for x, y in path)
    steps = np.hypot(*np.diff(path, axis=0).T)
    # dense, except where the way jumps across a pillar to its other side (the follower then
    # plans a detour): those jumps are exactly the segments that are not free
    jumps = steps > arena.speed + space.res
    assert 0 < np.count_nonzero(jumps) <= 4
    for k in np.flatnonzero(jumps):
        assert not space.segment_free(path[k], path[k + 1])
    assert path[0] == pytest.approx([2.0, 5.5]) and path[-1][0] > 19.9


def test_follower_plays_a_path_with_turns_and_moves_without_collision(arena, space):
    raw = np.stack([np.linspace(2.0, 20.0, 400), np.full(400, 5.5)], axis=1)
    path = free_path(space, raw, arena.speed)
    agent = Agent(arena.world, Pose(2.0, 5.5, 0.0), arena.speed, arena.turn_rate, arena.radius)
    follower = PathFollower(path[1:], space, arena.speed, arena.turn_rate)
    xs, blocked = [], 0
    for _ in range(5000):
        command = follower.next_command(agent.pose)
        if command is None:
            break
        kind, value = command
        assert kind in ("turn", "forward")
        assert abs(value) <= (arena.turn_rate if kind == "turn" else arena.speed) + 1e-12
        result = agent.apply(command)
        blocked += result.blocked
        xs.append((agent.pose.x, agent.pose.y))
    assert follower.done and blocked == 0
    xs = np.array(xs)
    assert all(arena.world.is_free(x, y, arena.radius) for x, y in xs)
    # the agent ends near the path's end and never strays far from the path
    assert np.hypot(*(xs[-1] - path[-1])) <= FollowerParams().lookahead + arena.speed
    dist_to_path = np.min(np.hypot(*(xs[:, None, :] - path[None, :, :]).transpose(2, 0, 1)), 1)
    assert np.median(dist_to_path) < 0.02 and dist_to_path.max() < 0.6  # detours: pillar corners
    assert follower.detours >= 2  # one around each pillar crossed


def test_box_mapping_puts_the_rat_box_on_the_arena_interior(arena):
    m = box_mapping(arena.world, arena.radius)
    r = arena.radius
    np.testing.assert_allclose(m.to_world(np.array([0.0, 0.0])), [1 + r, 1 + r])
    np.testing.assert_allclose(m.to_world(np.array([1.0, 1.0])), [21 - r, 21 - r])
    np.testing.assert_allclose(m.to_box(m.to_world(np.array([0.3, 0.7]))), [0.3, 0.7])


def test_follower_params_are_validated():
    with pytest.raises(MotionError, match="lookahead"):
        FollowerParams(lookahead=0.0)
    with pytest.raises(MotionError, match="smoothing_s"):
        FollowerParams(smoothing_s=math.nan)


def test_local_error_is_the_drift_since_the_place_cell_was_created():
    """A synthetic record: place cell 0's frame is the world turned by 30 degrees about (5, 5)
    (the estimated heading is 30 degrees less than the true one); the estimates are exact but
    for a 0.3 BU error at step 2 and a cell without a known origin at step 3."""
    from predinav.evaluation.global_estimate import anchor
    from predinav.experiments.common import ExplorationRecord
    from predinav.model.graph import NavigationGraph
    from predinav.motion import TrackResult

    theta = np.deg2rad(30.0)
    origin = np.array([5.0, 5.0])
    local = np.array([[0.0, 0.0, 0.1], [0.4, 0.1, 0.2], [0.8, -0.2, 0.3], [0.0, 0.0, 0.0]])
    truth = anchor(np.array([*origin, theta]), local[:, :2], local[:, 2])  # (T, 3)
    truth[2, :2] += [0.3 * np.cos(1.0), 0.3 * np.sin(1.0)]
    record = ExplorationRecord(
        scenario="synthetic",
        seed=0,
        start_pose=truth[0],
        ground_truth=truth,
        local=local,
        place_cell=np.array([0, 0, 0, 1]),
        global_estimate=truth.copy(),
        quality=np.ones(4),
        events=[()] * 4,
        graph=NavigationGraph(),
        cell_true_origin={0: origin},
    )
    result = TrackResult("sargolini", record, np.zeros((2, 2)), 1.0, 1.0, 0, 0, 0, "test")
    err = result.local_errors()
    np.testing.assert_allclose(err[:3], [0.0, 0.0, 0.3], atol=1e-12)
    assert np.isnan(err[3])
