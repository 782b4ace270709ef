"""The tracking window on steps that stay in one frame (``GridModuleParams.steady_radius``): the
first match in a frame searches ``tracking_radius`` grid cells around the prediction, the steps
after it ``steady_radius``. On the synthetic world of ``model_synth``, whose geometry is exact."""

from dataclasses import replace

import numpy as np
import pytest
from model_synth import observe, scattered_cues

from predinav.context import Context
from predinav.model.navigator import Event, Navigator
from predinav.model.params import (
    GridModuleParams,
    HeadDirectionParams,
    NavigatorParams,
    ParameterError,
)

TYPES, XY = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)


def _params(steady: int | None, tracking: int = 2) -> NavigatorParams:
    base = NavigatorParams()
    grid = replace(base.grid_modules[0], tracking_radius=tracking, steady_radius=steady)
    # no re-anchored frames: a frame then changes exactly when the active place cell does
    return replace(base, grid_modules=(grid,), graph=replace(base.graph, refine_steps=0))


def _record_matches(nav: Navigator) -> list[tuple[int, int, float | None]]:
    """Watch ``nav``'s own match of each step: (step, grid radius, heading window) of each, in
    a list that grows as the Navigator steps (the other matches take the module's radius)."""
    seen: list[tuple[int, int, float | None]] = []
    track = nav._track

    def spy(module, ctx, heading, position, place_cell=None, radius=None, window_deg=None):
        if radius is not None:
            seen.append((nav.step_index, radius, window_deg))
        return track(module, ctx, heading, position, place_cell, radius, window_deg)

    nav._track = spy
    return seen


def _walk(nav: Navigator, steps: int = 160, jump_at: int | None = None, jump: float = 0.0):
    """Walk east along y = 0 at 0.05 BU a step (noise-free views), moved ``jump`` BU further at
    step ``jump_at``. Returns the estimates and, per step, the radius of the step's own match."""
    seen = _record_matches(nav)
    estimates, x = [], -6.0
    for k in range(steps):
        if k == jump_at:
            x += jump
        estimates.append(nav.step(observe(TYPES, XY, (x, 0.0, 0.0))))
        x += 0.05
    return estimates, {step: radius for step, radius, _ in seen}


def test_the_first_match_in_a_frame_searches_the_wide_window_and_the_others_the_steady_one():
    nav = Navigator(_params(steady=1))
    estimates, radii = _walk(nav)
    cells = [e.place_cell for e in estimates]
    assert len(set(cells)) >= 3, "the walk must cross into new place cells"
    for k in range(1, len(estimates)):
        new_frame = cells[k - 1] != cells[k - 2] if k >= 2 else True
        assert radii[k] == (2 if new_frame else 1), k


def test_a_step_after_one_without_a_match_searches_the_wide_window():
    """An empty view leaves the prediction unmeasured: the next match, in the same frame,
    searches tracking_radius, and the one after it steady_radius again."""
    nav = Navigator(_params(steady=1))
    _walk(nav, steps=5)
    empty = Context(np.zeros(0, np.int64), np.zeros((0, 2)))
    seen = _record_matches(nav)
    cell = nav.active_id
    assert Event.NO_ESTIMATE in nav.step(empty).events
    for x in (0.05 * 6, 0.05 * 7):
        assert nav.step(observe(TYPES, XY, (x - 6.0, 0.0, 0.0))).place_cell == cell
    assert [radius for _, radius, _ in seen] == [2, 1]


def test_without_a_steady_radius_every_step_searches_the_tracking_window():
    nav = Navigator(_params(steady=None, tracking=3))
    _, radii = _walk(nav, steps=60)
    assert set(radii.values()) == {3}


def test_a_steady_radius_equal_to_the_tracking_radius_changes_nothing():
    a, _ = _walk(Navigator(_params(steady=None)), steps=100)
    b, _ = _walk(Navigator(_params(steady=2)), steps=100)
    for ea, eb in zip(a, b, strict=True):
        assert ea.place_cell == eb.place_cell
        assert np.array_equal(ea.position, eb.position) and ea.heading == eb.heading


def test_a_jump_within_a_frame_is_followed_by_the_wide_window_only():
    """The agent moves 0.6 BU further in one step, inside the first place cell: the truth lies
    0.55 BU past the prediction, beyond every grid cell of the steady window (1 cell around the
    cell nearest the prediction: at most 0.45 BU away) and within the wide one (0.75 BU). The
    barycentre and the refinement move the estimate a little past the window's cells, not to
    the truth."""
    jump_at, jump = 14, 0.6
    wide, _ = _walk(Navigator(_params(steady=None)), steps=jump_at + 1, jump_at=jump_at, jump=jump)
    steady, _ = _walk(Navigator(_params(steady=1)), steps=jump_at + 1, jump_at=jump_at, jump=jump)
    truth = 0.05 * jump_at + jump  # east of the first pose, which is the first frame's origin
    assert wide[-1].place_cell == steady[-1].place_cell == wide[0].place_cell
    assert abs(wide[-1].position[0] - truth) < 0.02
    assert truth - steady[-1].position[0] > 0.05


@pytest.mark.parametrize("value", [0, 3, 1.0, "1"])
def test_steady_radius_is_validated(value):
    with pytest.raises(ParameterError, match="steady_radius"):
        GridModuleParams(tracking_radius=2, steady_radius=value)


def test_a_view_of_fewer_cues_than_min_heading_cues_keeps_the_predicted_heading():
    """Three cues seen from a pose turned by 8 degrees: matched over the heading window, the
    view measures the turn; below ``min_heading_cues`` only the predicted heading is searched,
    and the refinement's passes around it (1 + 0.25 degrees), so the estimate turns by at most
    that."""
    three = (np.array([0, 1, 2]), np.array([[2.0, 1.0], [3.0, -1.5], [4.0, 0.5]]))
    turned = np.deg2rad(8.0)
    out = {}
    for min_cues in (0, 4):
        base = _params(steady=None)
        hd = replace(base.head_direction, min_heading_cues=min_cues)
        nav = Navigator(replace(base, head_direction=hd))
        nav.step(observe(*three, (0.0, 0.0, 0.0), max_range=10.0))
        out[min_cues] = nav.step(observe(*three, (0.0, 0.0, turned), max_range=10.0)).heading
    assert abs(out[0] - turned) < np.deg2rad(0.5)
    reach = sum(level[0] for level in GridModuleParams().refine_levels)
    assert abs(out[4]) <= np.deg2rad(reach) + 1e-9


def test_min_heading_cues_is_validated():
    with pytest.raises(ParameterError, match="min_heading_cues"):
        HeadDirectionParams(min_heading_cues=-1)


def test_a_saved_state_resumes_with_the_window_the_run_would_have_searched():
    """``navigator_state`` keeps ``measured``: restored, the next step searches the steady
    window, as the uninterrupted run does, and gives its estimate; a pose placed from outside
    (``set_pose`` without it) searches the wide one."""
    import copy

    from predinav.store.mapfile import navigator_state, restore_navigator_state

    nav = Navigator(_params(steady=1))
    _walk(nav, steps=20)
    assert nav.measured
    state = navigator_state(nav)
    resumed = copy.deepcopy(nav)
    resumed.set_pose(nav.active_id, nav.position, nav.heading)
    assert not resumed.measured
    restore_navigator_state(resumed, state)
    assert resumed.measured
    view = observe(TYPES, XY, (-6.0 + 0.05 * 20, 0.0, 0.0))
    a, b = nav.step(view), resumed.step(view)
    assert np.array_equal(a.position, b.position) and a.heading == b.heading


def test_a_stored_measured_flag_that_is_not_a_bool_is_refused(tmp_path):
    from predinav.store.mapfile import MapFileError, _check_state

    with pytest.raises(MapFileError, match="measured must be true or false"):
        _check_state(tmp_path / "x.map", {"active": 0, "measured": "yes"})
