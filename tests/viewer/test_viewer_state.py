"""The viewer's logic without a window: drivers, stepping, controls, the display snapshot."""

import math

import numpy as np
import pytest

from predinav.errors import PredinavError
from predinav.experiments.common import explore
from predinav.sim import load_scenario
from predinav.viewer.layout import Layout
from predinav.viewer.state import (
    DRIVES,
    Drive,
    Mode,
    ViewerParams,
    ViewerState,
    drive_commands,
)


@pytest.fixture(scope="module")
def loop():
    return load_scenario("loop")


def test_drive_commands_turn_then_move_and_opposites_cancel():
    assert drive_commands(set(), 0.05, 0.1) == []
    assert drive_commands({Drive.FORWARD}, 0.05, 0.1) == [("forward", 0.05)]
    assert drive_commands({Drive.BACKWARD}, 0.05, 0.1) == [("forward", -0.05)]
    assert drive_commands({Drive.LEFT}, 0.05, 0.1) == [("turn", 0.1)]
    assert drive_commands({Drive.RIGHT}, 0.05, 0.1) == [("turn", -0.1)]
    assert drive_commands({Drive.FORWARD, Drive.RIGHT}, 0.05, 0.1) == [
        ("turn", -0.1),
        ("forward", 0.05),
    ]
    assert drive_commands({Drive.LEFT, Drive.RIGHT, Drive.FORWARD, Drive.BACKWARD}, 1, 1) == []
    assert DRIVES == (Drive.FORWARD, Drive.BACKWARD, Drive.LEFT, Drive.RIGHT)


def test_manual_keys_move_the_agent_exactly_and_nothing_held_waits(loop):
    st = ViewerState(loop, seed=1)
    assert st.step_count == 0 and len(st.navigator.graph) == 1  # first context at construction
    p0 = st.true_pose
    assert st.step() is False  # nothing held: no step, nothing changes
    assert st.step_count == 0 and st.true_pose == p0
    st.press(Drive.FORWARD)
    for _ in range(4):
        assert st.step()
    p1 = st.true_pose
    # the loop starts at (3, 3) facing north, 0.05 BU per step
    assert p1.x == pytest.approx(p0.x, abs=1e-12)
    assert p1.y == pytest.approx(p0.y + 4 * loop.speed, abs=1e-12)
    assert st.step_count == 4
    st.release(Drive.FORWARD)
    st.press(Drive.LEFT)
    st.step()
    assert st.true_pose.heading == pytest.approx(p0.heading + loop.turn_rate, abs=1e-12)
    st.release(Drive.LEFT)
    assert st.step() is False


def test_route_mode_reproduces_the_experiments_exploration(loop):
    n = 60
    rec = explore(loop, seed=3, max_steps=n)
    st = ViewerState(loop, seed=3, mode=Mode.ROUTE)
    for _ in range(n - 1):
        assert st.step()
    p = st.true_pose
    np.testing.assert_allclose([p.x, p.y, p.heading], rec.ground_truth[-1], atol=1e-12)
    np.testing.assert_allclose(st.global_pose, rec.global_estimate[-1], atol=1e-12)
    assert len(st.navigator.graph) == len(rec.graph)
    trail = st.display().true_trail
    np.testing.assert_allclose(trail, rec.ground_truth[:, :2], atol=1e-12)


def test_pressing_a_key_takes_over_from_the_route(loop):
    st = ViewerState(loop, mode=Mode.ROUTE)
    st.step()
    st.press(Drive.BACKWARD)
    assert st.mode is Mode.MANUAL
    y = st.true_pose.y
    st.step()
    assert st.true_pose.y == pytest.approx(y - loop.speed, abs=1e-12)


def test_speed_pause_and_advance(loop):
    st = ViewerState(loop, mode=Mode.ROUTE, viewer=ViewerParams(steps_per_frame=2))
    assert st.advance() == 2 and st.step_count == 2
    st.faster()
    st.faster()
    assert st.steps_per_frame == 8
    for _ in range(10):
        st.faster()
    assert st.steps_per_frame == st.viewer.max_steps_per_frame
    for _ in range(10):
        st.slower()
    assert st.steps_per_frame == 1
    st.toggle_pause()
    assert st.advance() == 0 and st.step_count == 2
    st.toggle_pause()
    assert st.advance() == 1 and st.step_count == 3


def test_context_update_switch_controls_whether_place_cells_learn(loop):
    def grow(update: bool) -> int:
        st = ViewerState(loop, seed=0)
        st.set_context_update(update)
        assert st.context_update is update
        start = len(st.navigator.graph[0])
        st.press(Drive.LEFT)
        for _ in range(36):  # turn round in place: the south wall comes into view
            st.step()
        return len(st.navigator.graph[0]) - start

    assert grow(False) == 0
    assert grow(True) > 0


def test_select_cell_at_picks_the_nearest_place_cell(loop):
    st = ViewerState(loop, mode=Mode.ROUTE)
    for _ in range(120):
        st.step()
    pos = st.global_estimator.world_cell_positions(st.navigator.graph)
    assert len(pos) >= 2
    target = max(pos)
    assert st.select_cell_at(pos[target] + 0.1) == target
    assert st.selected_cell == target
    assert st.select_cell_at((-50.0, -50.0)) is None
    assert st.selected_cell is None


def test_display_snapshot_is_consistent(loop):
    st = ViewerState(loop, seed=2, mode=Mode.ROUTE)
    for _ in range(80):
        st.step()
    d = st.display()
    assert d is st.display()  # cached while nothing changed
    n = st.navigator.primary.params.size
    assert d.grid_activity.shape == (n, n)
    assert d.grid_lattice.shape == (n * n, 2)
    assert d.hd_activity.shape == (st.navigator.head_direction.params.n_cells,)
    assert d.cell_ids.tolist() == list(st.navigator.graph.ids)
    assert d.place_activity.shape == d.cell_ids.shape
    assert np.all(np.abs(d.place_activity) <= 1.0)
    assert d.edges.shape == (len(st.navigator.graph.edges()), 2, 2)
    assert d.active_cell == st.navigator.active_id
    # the grid lattice is centred on the active place cell's estimated world position
    active = int(np.flatnonzero(d.cell_ids == d.active_cell)[0])
    np.testing.assert_allclose(d.grid_lattice[(n * n) // 2], d.cell_xy[active], atol=1e-9)
    # the truth in the model's head direction frame, and the errors against ground truth
    p = st.true_pose
    assert d.hd_true == pytest.approx((p.heading - loop.start.heading) % (2 * math.pi))
    err = float(np.hypot(*(d.global_estimate[:2] - [p.x, p.y])))
    assert d.error_bu == pytest.approx(err)
    assert d.error_bu < 0.5
    assert d.cue_types.shape[0] == d.cue_xy.shape[0] == d.cue_depth.shape[0] > 0
    assert np.all((d.cue_depth >= 0) & (d.cue_depth < 1))
    st.step()
    assert st.display() is not d


def test_viewer_params_are_validated():
    with pytest.raises(PredinavError, match="steps_per_frame"):
        ViewerParams(steps_per_frame=0)
    with pytest.raises(PredinavError, match="pick_radius"):
        ViewerParams(pick_radius=0.0)


def test_tasks_need_a_route_or_a_goal(loop):
    st = ViewerState(loop)
    assert st.start_task(Mode.SHORTCUT) is False and "click a place cell" in st.message
    assert st.start_task(Mode.HOMING) is False and "drive a route first" in st.message
    assert st.mode is Mode.MANUAL


def test_layout_round_trip_and_panels_inside_the_window():
    lay = Layout.for_world(32, 22)
    pts = np.array([[0.0, 0.0], [32.0, 22.0], [3.25, 17.5]])
    for p in pts:
        back = lay.to_world(tuple(lay.to_screen(p)))
        np.testing.assert_allclose(back, p, atol=1e-9)
    assert lay.to_world((0, 0)) is None
    rects = lay.panels()
    for name, (x, y, w, h) in rects.items():
        assert x >= 0 and y >= 0 and x + w <= lay.width and y + h <= lay.height, name
    names = list(rects)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ax, ay, aw, ah = rects[a]
            bx, by, bw, bh = rects[b]
            overlap = ax < bx + bw and bx < ax + aw and ay < by + bh and by < ay + ah
            assert not overlap, (a, b)


def test_homing_and_repeat_keys_run_the_task_controllers(loop):
    st = ViewerState(loop, mode=Mode.ROUTE)
    for _ in range(300):  # 15 BU north along the west corridor
        st.step()
    route = st.route_sequence()
    assert len(route) >= 5 and route[0] == 0
    assert st.start_task(Mode.REPEAT) is False and "last place cell" in st.message
    y = st.true_pose.y
    assert st.start_task(Mode.HOMING) and st.mode is Mode.HOMING
    for _ in range(120):  # turn round (36 steps), then head back south
        assert st.step()
    assert st.mode is Mode.HOMING
    assert st.true_pose.y < y - 2.0
    assert st.route_sequence() == route  # task steps do not extend the route
    assert "neighbours" not in vars(st.navigator.graph)  # the inhibition ends with each step
    st.press(Drive.FORWARD)  # the keys take over from the task
    assert st.mode is Mode.MANUAL
    st.release(Drive.FORWARD)
    # S: a shortcut toward the selected place cell
    st.selected_cell = route[1]
    assert st.start_task(Mode.SHORTCUT) and st.mode is Mode.SHORTCUT
    pose = st.true_pose
    for _ in range(5):
        assert st.step()
    assert st.true_pose != pose


def test_place_activity_panel_is_eq1_over_the_heading_window(loop):
    def brute(st):
        nav = st.navigator
        _, hs = nav.head_direction.window(nav.heading, st.viewer.place_activity_window_deg)
        return np.array([nav.graph[c].activities(nav.context, hs).max() for c in nav.graph.ids])

    st = ViewerState(loop, seed=4, mode=Mode.ROUTE)
    for _ in range(120):
        st.step()
    d = st.display()
    assert d.place_activity.size >= 5
    np.testing.assert_allclose(d.place_activity, brute(st), atol=1e-12)
    assert d.place_activity[d.cell_ids == d.active_cell][0] > 0.3  # the active cell fires
    # a small budget: the active cell and its neighbours are always fresh, the others in turn
    small = ViewerState(loop, seed=4, mode=Mode.ROUTE, viewer=ViewerParams(place_activity_budget=3))
    for _ in range(120):
        small.step()
    a = small.display().place_activity
    exact = brute(small)
    k = list(small.navigator.graph.ids).index(small.navigator.active_id)
    assert a[k] == pytest.approx(exact[k], abs=1e-12)
    assert np.count_nonzero(a == exact) < a.size  # not everything was recomputed
