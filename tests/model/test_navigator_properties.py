"""Properties of the whole Navigator (Sec. 4.2-4.7) on synthetic worlds of typed point cues.

A world is a handful of typed cues at known positions; a view is what a 180 degree eye sees of
them from a pose (``model_synth.observe``: cues within 90 degrees of the heading, in the agent's
frame, x forward, y left). The first view makes the first place cell, so the model's frame is
that view's: every estimate is a pose relative to the first pose, and the expectations below
are exact poses of the world, independent of the model.

The cues sit on a 1.5 BU lattice, each jittered by at most 0.25 BU: any two are at least 1 BU
apart, more than twice alpha' (0.4 BU), so near the true pose each observed cue has one partner
of Eq. 5 only, and the true pose is the unique best one. Without perception noise, an estimate
can then be checked against the true pose to the model's own resolution.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from model_synth import observe

from predinav import Context, CueType
from predinav.model import Estimate, GridModuleParams, Navigator, NavigatorParams

SPACING = GridModuleParams().spacing  # 0.3 BU between grid cells
HD_RESOLUTION_DEG = 360.0 / NavigatorParams().head_direction.n_cells  # 1 degree
TRACKING_RADIUS = GridModuleParams().tracking_radius  # grid cells around the prediction
FIRST_LEVEL = GridModuleParams().refine_levels[0]  # (deg span, deg step, BU span, BU step)
EXACT = 1e-9
"""Where the true pose is a point the model searches, only rounding separates the two."""
RANGE = 10.0
"""The eye's range (BU): beyond every cue of the worlds below, so that only the 180 degree field
of view limits what is seen."""

_AHEAD = [(x, y) for x in (1.5, 3.0, 4.5, 6.0) for y in np.arange(-4.5, 4.6, 1.5)]
_BEHIND = [(-1.5, y) for y in (-3.0, 0.0, 3.0)]
_FAR_AHEAD = [(x, y) for x in np.arange(1.5, 9.1, 1.5) for y in np.arange(-6.0, 6.1, 1.5)]
_FAR_BEHIND = [(x, y) for x in np.arange(-4.5, 0.1, 1.5) for y in np.arange(-6.0, 6.1, 1.5)]
_TYPES = st.sampled_from(list(CueType))
_JITTER = st.floats(-0.25, 0.25, allow_nan=False)
_PROPERTY = settings(max_examples=30, deadline=None)
_WALK_PROPERTY = settings(max_examples=15, deadline=None)
"""Bounded so that the file runs in about 20 s (a walk example steps two or three navigators
32 times)."""


@st.composite
def _cues(draw, cells: list, min_size: int, max_size: int) -> tuple[np.ndarray, np.ndarray]:
    chosen = draw(
        st.lists(st.sampled_from(cells), unique=True, min_size=min_size, max_size=max_size)
    )
    n = len(chosen)
    types = draw(st.lists(_TYPES, min_size=n, max_size=n))
    jitter = draw(st.lists(st.tuples(_JITTER, _JITTER), min_size=n, max_size=n))
    xy = np.asarray(chosen, float) + np.asarray(jitter, float)
    return np.asarray(types, int), xy


@st.composite
def worlds(draw) -> tuple[np.ndarray, np.ndarray]:
    """8-14 cues ahead of the first pose (x in [1.25, 6.25] BU, so every one stays in view from
    within 0.6 BU of it and after a turn of up to 14 degrees) and up to 3 behind (never seen)."""
    ta, xa = draw(_cues(_AHEAD, 8, 14))
    tb, xb = draw(_cues(_BEHIND, 0, 3))
    return np.concatenate([ta, tb]), np.concatenate([xa, xb.reshape(-1, 2)])


@st.composite
def walks(draw) -> list[Context]:
    """Noisy views along a walk through a larger world (20-30 cues ahead of the start, up to 10
    behind it) that crosses a border cell: 32 steps in a drawn direction, each 0.05 BU along the
    nearer lattice axis (1.6 BU of toric Chebyshev distance; the border is at 1.35 BU), the
    heading turning up to 1 degree per step, with the simulator's default perception noise
    (0.5 degree bearing, 1 % depth)."""
    ta, xa = draw(_cues(_FAR_AHEAD, 20, 30))
    tb, xb = draw(_cues(_FAR_BEHIND, 0, 10))
    types, xy = np.concatenate([ta, tb]), np.concatenate([xa, xb.reshape(-1, 2)])
    direction = draw(st.floats(-math.pi, math.pi, allow_nan=False))
    turn = math.radians(draw(st.floats(-1.0, 1.0, allow_nan=False)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    unit = np.array([math.cos(direction), math.sin(direction)])
    step = 0.05 * unit / np.max(np.abs(unit))
    poses = [(k * step[0], k * step[1], k * turn) for k in range(32)]
    return [observe(types, xy, p, rng, 0.5, 0.01, max_range=RANGE) for p in poses]


def _view(world: tuple[np.ndarray, np.ndarray], x: float, y: float, heading: float) -> Context:
    return observe(world[0], world[1], (x, y, heading), max_range=RANGE)


def _angle_between(a: float, b: float) -> float:
    """a - b wrapped into (-pi, pi]."""
    return math.remainder(a - b, 2.0 * math.pi)


def _mapped(world: tuple[np.ndarray, np.ndarray], params: NavigatorParams | None = None):
    """A navigator that has seen the first view (its first place cell, at the origin)."""
    nav = Navigator(params)
    est = nav.step(_view(world, 0.0, 0.0, 0.0))
    assert est.place_cell == 0 and est.heading == 0.0
    return nav


_PURE_ARGMAX = NavigatorParams(grid_modules=(GridModuleParams(heading_weight=0.0),))


def _same_but_pose(a: Estimate, b: Estimate) -> None:
    """The discrete parts of two estimates agree exactly."""
    assert (a.step, a.place_cell, a.events, a.linked, a.previous_place_cell) == (
        b.step,
        b.place_cell,
        b.events,
        b.linked,
        b.previous_place_cell,
    )


def _same_edges(a: Navigator, b: Navigator, atol: float) -> None:
    """The two graphs hold the same place cells and links, with offsets within ``atol``."""
    assert a.graph.ids == b.graph.ids
    ea, eb = a.graph.edges(), b.graph.edges()
    assert [(i, j) for i, j, _ in ea] == [(i, j) for i, j, _ in eb]
    for (_, _, oa), (_, _, ob) in zip(ea, eb, strict=True):
        np.testing.assert_allclose(ob, oa, rtol=0, atol=atol)


# --- turning --------------------------------------------------------------------------------


@_PROPERTY
@given(world=worlds(), cells=st.integers(-10, 10))
def test_turning_on_the_spot_by_whole_head_direction_cells_is_exact(world, cells):
    """Turned by k head direction cells (within the 12 degree tracking window), the agent sees
    the stored view rotated by an angle one cell stands for, from a grid cell's position (the
    origin): Eq. 2's search holds the true pose, and the estimate is it, to rounding."""
    nav = _mapped(world)
    turn = math.radians(cells * HD_RESOLUTION_DEG)
    est = nav.step(_view(world, 0.0, 0.0, turn))
    assert est.events == () and est.place_cell == 0
    assert abs(_angle_between(est.heading, turn)) < EXACT
    np.testing.assert_allclose(est.position, [0.0, 0.0], atol=EXACT)
    assert abs(est.quality - 1.0) < EXACT


_LATTICE_WORLD = (
    np.zeros(8, np.int64),
    np.array([[6.0, -1.5], [1.5, -4.5], [4.5, -3.0], [1.5, -3.0], [3.0, -3.0], [3.0, -1.5],
              [6.0, -4.5], [1.5, 0.0]]),
)  # fmt: skip


@_PROPERTY
@given(world=worlds(), turn_deg=st.floats(-10.0, 10.0, allow_nan=False))
@example(world=_LATTICE_WORLD, turn_deg=0.5)
def test_turning_on_the_spot_by_any_angle_turns_the_estimate_by_it(world, turn_deg):
    """Between two head direction cells the coarse search (Eq. 2) takes the nearest cell and the
    refinement searches around it in steps of 0.25 then 0.05 degree (and 0.05 then 0.01 BU).
    Its best grid point may trade a little heading for a little position, so the tolerance is
    one step of the first refinement level: 0.25 degree and 0.05 BU (measured worst over 200
    random worlds of 12 cues at least 1 BU apart: 0.1 degree, 0.007 BU). One step exactly is
    reached in a world of one cue type on a 1.5 BU lattice (0.5 degree turned, 0.75 found): the
    comparison allows rounding (EXACT) beyond it."""
    nav = _mapped(world)
    est = nav.step(_view(world, 0.0, 0.0, math.radians(turn_deg)))
    assert est.events == () and est.place_cell == 0
    error_deg = abs(math.degrees(_angle_between(est.heading, math.radians(turn_deg))))
    assert error_deg <= FIRST_LEVEL[1] + EXACT
    assert np.max(np.abs(est.position)) <= FIRST_LEVEL[3] + EXACT


@_PROPERTY
@given(world=worlds(), turn_deg=st.floats(-10.0, 10.0, allow_nan=False))
def test_without_refinement_the_heading_is_the_nearest_head_direction_cell(world, turn_deg):
    """With the refinement off, the heading is the most active head direction cell (Eq. 2):
    within half a cell (0.5 degree) of the true turn. The position, the 3 x 3 barycenter of Sec.
    5.1 around the origin, stays within half a grid spacing of it."""
    params = NavigatorParams(grid_modules=(GridModuleParams(refinement=False),))
    nav = _mapped(world, params)
    est = nav.step(_view(world, 0.0, 0.0, math.radians(turn_deg)))
    err = abs(math.degrees(_angle_between(est.heading, math.radians(turn_deg))))
    assert err <= HD_RESOLUTION_DEG / 2 + EXACT
    assert np.max(np.abs(est.position)) <= SPACING / 2


@_PROPERTY
@given(
    world=worlds(),
    cells=st.integers(-6, 6),
    moves=st.lists(
        st.tuples(
            st.floats(-0.1, 0.1, allow_nan=False),
            st.floats(-0.1, 0.1, allow_nan=False),
            st.floats(-3.0, 3.0, allow_nan=False),
        ),
        min_size=1,
        max_size=5,
    ),
)
def test_rotating_every_later_view_turns_the_heading_estimate_and_nothing_else(world, cells, moves):
    """The world turning by theta about the agent (every view after the first rotated by theta)
    is the agent turning by -theta: every heading estimate moves by -theta, and the positions,
    place cells, events and qualities stay as they were, to rounding.

    Narrowed to what the model guarantees: theta a whole number of head direction cells (the
    same head direction cells then see the same rotated views, so both runs make the same
    search), and at most 6 degrees, half the 12 degree tracking window. The prediction knows
    nothing of the turn, so the first turned view is searched in a window off by theta; at 10
    degrees the true heading fell outside it in one world in 100, and that run went another way.
    For the same reason the search is Eq. 2's pure argmax here (no heading prior, the paper's):
    the prior is centred on the prediction, which does not know the turn, so the turned run
    would pay for its turn and the other not.
    """
    theta = math.radians(cells * HD_RESOLUTION_DEG)
    base = _mapped(world, _PURE_ARGMAX)
    plain, turned = copy.deepcopy(base), copy.deepcopy(base)
    x = y = h = 0.0
    for dx, dy, dh in moves:
        x, y, h = x + dx, y + dy, h + math.radians(dh)
        view = _view(world, x, y, h)
        a, b = plain.step(view), turned.step(view.rotated(theta))
        _same_but_pose(a, b)
        assert abs(_angle_between(b.heading, a.heading - theta)) < EXACT
        np.testing.assert_allclose(b.position, a.position, rtol=0, atol=EXACT)
        assert abs(b.quality - a.quality) < EXACT


@_WALK_PROPERTY
@given(walk=walks(), quarter_turns=st.integers(1, 3))
def test_the_frame_is_the_first_views(walk, quarter_turns):
    """Rotating every view, the first one too, by a quarter turn rotates the frame the model
    builds with it: headings are unchanged (they are relative to the first view), positions are
    rotated by the quarter turn, and place cells and events are the same, to rounding. Exact
    because the model's own geometry has that symmetry: the square lattice, the tracking window
    and the barycenter stencil, the refinement grids and the border test (toric Chebyshev)."""
    theta = quarter_turns * math.pi / 2
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    plain, turned = Navigator(), Navigator()
    for view in walk:
        a, b = plain.step(view), turned.step(view.rotated(theta))
        _same_but_pose(a, b)
        assert abs(_angle_between(b.heading, a.heading)) < EXACT
        np.testing.assert_allclose(b.position, rot @ a.position, rtol=0, atol=EXACT)


# --- translating ----------------------------------------------------------------------------


@_PROPERTY
@given(
    world=worlds(),
    i=st.integers(-TRACKING_RADIUS, TRACKING_RADIUS),
    j=st.integers(-TRACKING_RADIUS, TRACKING_RADIUS),
)
def test_a_move_by_whole_grid_cells_is_recovered_exactly(world, i, j):
    """From a grid cell's position (a movement m_g of Sec. 4.4, within the tracking window around
    the prediction, which is the origin one step after creation) the view is the place cell's
    prediction for that cell: its Eq. 5 activity is the number of cues, no other pose's is, and
    the symmetric barycenter and the refinement keep it."""
    nav = _mapped(world)
    offset = SPACING * np.array([i, j], float)
    est = nav.step(_view(world, offset[0], offset[1], 0.0))
    assert est.events == () and est.place_cell == 0
    np.testing.assert_allclose(est.position, offset, rtol=0, atol=EXACT)
    assert abs(_angle_between(est.heading, 0.0)) < EXACT
    assert abs(est.quality - 1.0) < EXACT


@_PROPERTY
@given(
    world=worlds(),
    dx=st.floats(-0.6, 0.6, allow_nan=False),
    dy=st.floats(-0.6, 0.6, allow_nan=False),
)
def test_a_small_move_moves_the_estimate_by_it(world, dx, dy):
    """Within the tracking window, a move by (dx, dy) moves the estimate by it, within half a grid
    spacing (0.15 BU) on each axis and 2 degrees of heading.

    Narrowed to what the default search guarantees: sub-cell accuracy is not. When the move is
    not a lattice point, the coarse search (Eq. 2, 1 degree x 0.3 BU) may settle on a head
    direction cell 2 or 3 degrees off, where a rotation explains part of the offset better than
    the nearest cell does, and the refinement, which reaches 1.25 degree around that cell, cannot
    come back: the estimate then scores below the true pose (e.g. 6.5 against 7.0 with 7 cues).
    Measured over 200 random worlds of 12 cues at least 1 BU apart: 0.12 BU and 1.75 degree at
    worst, more than 0.02 BU off in a fifth of them. The next test shows the same matching
    reaching the true pose."""
    nav = _mapped(world)
    est = nav.step(_view(world, dx, dy, 0.0))
    assert est.events == () and est.place_cell == 0
    assert np.max(np.abs(est.position - [dx, dy])) <= SPACING / 2
    assert abs(math.degrees(_angle_between(est.heading, 0.0))) <= 2 * HD_RESOLUTION_DEG


@_PROPERTY
@given(
    world=worlds(),
    dx=st.floats(-0.6, 0.6, allow_nan=False),
    dy=st.floats(-0.6, 0.6, allow_nan=False),
    turn_deg=st.floats(-6.0, 6.0, allow_nan=False),
)
def test_least_squares_recovers_any_small_move_and_turn_exactly(world, dx, dy, turn_deg):
    """``GridModuleParams.least_squares`` aligns the matched cue pairs by weighted least squares
    after the refinement: with exact views and the right pairs (each observed cue's only partner
    within alpha', see the module docstring) the rigid alignment is the true pose itself."""
    params = NavigatorParams(grid_modules=(GridModuleParams(least_squares=True),))
    nav = _mapped(world, params)
    turn = math.radians(turn_deg)
    est = nav.step(_view(world, dx, dy, turn))
    assert est.events == () and est.place_cell == 0
    np.testing.assert_allclose(est.position, [dx, dy], rtol=0, atol=EXACT)
    assert abs(_angle_between(est.heading, turn)) < EXACT


# --- order and copies -----------------------------------------------------------------------


@_WALK_PROPERTY
@given(walk=walks(), seed=st.integers(0, 2**32 - 1))
def test_the_order_of_a_contexts_cues_does_not_matter(walk, seed):
    """A context is a set (Sec. 4.1): the same cues in another order give the same place cells,
    events and links, and the same pose.

    Narrowed to what the model guarantees: the same pose to 1e-12, not bit for bit. Eq. 4 and 5
    are sums over the cues in the order given, and floating-point addition is not associative,
    so a permutation changes the last bits of the scores and of the positions (measured: by
    1e-16, in two steps out of three)."""
    rng = np.random.default_rng(seed)
    plain, shuffled = Navigator(), Navigator()
    for view in walk:
        order = rng.permutation(len(view))
        a = plain.step(view)
        b = shuffled.step(Context(view.types[order], view.xy[order]))
        _same_but_pose(a, b)
        np.testing.assert_allclose(b.position, a.position, rtol=0, atol=1e-12)
        assert abs(_angle_between(b.heading, a.heading)) < 1e-12
        assert abs(b.quality - a.quality) < 1e-12
    _same_edges(plain, shuffled, atol=1e-12)


@_WALK_PROPERTY
@given(walk=walks(), split=st.integers(1, 30))
def test_stepping_from_a_deep_copy_is_bit_for_bit(walk, split):
    """Two deep copies of a navigator in the middle of a walk, given the same views, produce the
    same estimates bit for bit, and the same as the original: the model's state is all in the
    object (no global or hidden state, no randomness)."""
    nav = Navigator()
    for view in walk[:split]:
        nav.step(view)
    one, two = copy.deepcopy(nav), copy.deepcopy(nav)
    for view in walk[split:]:
        runs = [one.step(view), two.step(view), nav.step(view)]
        for other in runs[1:]:
            _same_but_pose(runs[0], other)
            assert np.array_equal(runs[0].position, other.position)
            assert runs[0].heading == other.heading and runs[0].quality == other.quality
    for other in (two, nav):
        _same_edges(one, other, atol=0.0)
        for cid in nav.graph.ids:
            assert np.array_equal(one.graph[cid].xy, other.graph[cid].xy)
            assert np.array_equal(one.graph[cid].types, other.graph[cid].types)
