"""The Navigator (Sec. 4.4-4.7): creation at border cells, links, recognition, switching,
disconnection, the no-estimate outcome, bad input, determinism."""

import numpy as np
import pytest
from model_synth import observe, ring_world, scattered_cues

from predinav.context import Context
from predinav.errors import ContextError
from predinav.evaluation.global_estimate import GlobalEstimator
from predinav.model.navigator import Event, Navigator
from predinav.model.params import GridModuleParams, NavigatorParams


def _straight(nav: Navigator, world, start, n, step=0.05, seed=0, backwards=False):
    rng = np.random.default_rng(seed)
    types, xy = world
    x, y, h = start
    out = []
    for _ in range(n):
        out.append((nav.step(observe(types, xy, (x, y, h), rng, 0.5, 0.01)), (x, y, h)))
        d = -step if backwards else step
        x, y = x + d * np.cos(h), y + d * np.sin(h)
    return out


WORLD = scattered_cues(np.random.default_rng(11), n=260, size=10.0, n_types=3)


def test_first_context_creates_the_first_place_cell():
    nav = Navigator()
    est = nav.step(observe(*WORLD, (0.0, 0.0, 0.0)))
    assert est.events == (Event.CREATED,) and est.place_cell == 0 and len(nav.graph) == 1
    assert np.array_equal(est.position, [0.0, 0.0]) and est.heading == 0.0
    # the stored context is the observed one in the place cell's frame (heading 0 here)
    np.testing.assert_allclose(nav.graph[0].xy, observe(*WORLD, (0.0, 0.0, 0.0)).xy)


def test_empty_first_context_gives_no_estimate_and_no_place_cell():
    nav = Navigator()
    est = nav.step(Context.empty())
    assert est.events == (Event.NO_ESTIMATE,) and est.place_cell is None and len(nav.graph) == 0
    assert not est.has_estimate


def test_reaching_a_border_cell_creates_and_links_a_place_cell():
    nav = Navigator()
    run = _straight(nav, WORLD, (-2.0, 0.5, 0.3), 45)
    created = [k for k, (e, _) in enumerate(run) if Event.CREATED in e.events]
    assert created[0] == 0 and len(created) >= 2
    k = created[1]
    # border: toric Chebyshev distance 5 of the 11 x 11 module, 1.35-1.5 BU at 0.3 BU spacing
    travelled = k * 0.05
    assert 1.3 <= travelled <= 1.6
    est = run[k][0]
    assert est.place_cell == 1 and est.linked == 1 and est.previous_place_cell == 0
    ((a, b, offset),) = nav.graph.edges()
    assert (a, b) == (0, 1)
    cells = offset / 0.3
    np.testing.assert_allclose(cells, np.round(cells), atol=1e-9)  # a grid cell's offset
    assert np.max(np.abs(np.round(cells))) == 5
    # the new frame keeps the estimate continuous: offset + residual = the position in cell 0
    truth = np.array([np.cos(0.3), np.sin(0.3)]) * travelled
    rot = np.array([[np.cos(-0.3), -np.sin(-0.3)], [np.sin(-0.3), np.cos(-0.3)]])
    np.testing.assert_allclose(offset + est.position, rot @ truth, atol=0.1)


def test_tracking_follows_a_straight_walk():
    nav = Navigator()
    start = (-3.0, -1.0, 0.5)
    run = _straight(nav, WORLD, start, 120)
    glob = GlobalEstimator(np.array(start))
    est, pose = run[-1]
    g = glob(nav.graph, est.place_cell, est.position, est.heading)
    assert np.hypot(g[0] - pose[0], g[1] - pose[1]) < 0.15
    assert abs(np.rad2deg(np.angle(np.exp(1j * (g[2] - pose[2]))))) < 1.0


def test_returning_to_a_known_place_recognises_it():
    types, xy = ring_world(np.random.default_rng(1))
    rng = np.random.default_rng(0)
    nav = Navigator()
    radius = 4.0
    th = 0.0
    recognised = []
    for k in range(int(2 * np.pi * radius / 0.05 * 1.1)):
        pose = (radius * np.cos(th), radius * np.sin(th), th + np.pi / 2)
        est = nav.step(observe(types, xy, pose, rng, 0.5, 0.01))
        if Event.RECOGNISED in est.events:
            recognised.append((k, est.linked, pose, est.position))
        th += 0.05 / radius
    assert recognised, "the loop was not closed"
    k, linked, pose, position = recognised[0]
    assert linked in (0, 1)  # one of the first place cells, near the start
    # the link closes the loop: the graph now has a cycle (more edges than a chain)
    assert len(nav.graph.edges()) >= len(nav.graph)
    # the recognised frame puts the agent where it is (cell 0 is at the start, heading pi/2)
    if linked == 0:
        c, s = np.cos(-np.pi / 2), np.sin(-np.pi / 2)
        rel = np.array([pose[0] - radius, pose[1]])
        expected = [c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]]
        np.testing.assert_allclose(position, expected, atol=0.3)


def test_moving_back_switches_to_the_previous_place_cell():
    nav = Navigator()
    start = (-2.0, 0.0, 0.0)
    forward = _straight(nav, WORLD, start, 40)
    assert nav.active_id == 1
    x_end = start[0] + 40 * 0.05
    back = _straight(nav, WORLD, (x_end, 0.0, 0.0), 40, seed=1, backwards=True)
    switched = [e for e, _ in back if Event.SWITCHED in e.events]
    assert switched and switched[0].place_cell == 0 and forward[-1][0].place_cell == 1
    assert nav.active_id == 0 and len(nav.graph) == 2


def test_a_neighbour_with_negative_activity_is_disconnected():
    types, xy = WORLD
    nav = Navigator()
    here = observe(types, xy, (0.0, 0.0, 0.0))
    a = nav.graph.add_place_cell(here.types, here.xy)
    # the neighbour 1.5 BU ahead remembers every cue with a wrong type
    there = observe(types, xy, (1.5, 0.0, 0.0))
    b = nav.graph.add_place_cell((there.types + 1) % 3, there.xy)
    nav.graph.link(a.id, b.id, np.array([1.5, 0.0]))
    nav.set_pose(a.id, np.zeros(2), 0.0)
    events = [e.events for e, _ in _straight(nav, WORLD, (0.05, 0.0, 0.0), 20)]
    assert any(Event.LINK_REMOVED in ev for ev in events)
    assert not nav.graph.has_edge(a.id, b.id) and nav.active_id == a.id


def test_empty_context_keeps_the_prediction_and_says_so():
    nav = Navigator()
    run = _straight(nav, WORLD, (0.0, 0.0, 0.0), 10)
    last = run[-1][0]
    prev = run[-2][0]
    est = nav.step(Context.empty())
    assert est.events == (Event.NO_ESTIMATE,) and est.quality == 0.0
    assert est.place_cell == last.place_cell
    np.testing.assert_allclose(est.position, last.position + (last.position - prev.position),
                               atol=1e-12)  # fmt: skip


@pytest.mark.parametrize(
    "bad",
    [
        (np.array([0, 1]), np.array([[1.0, np.nan], [2.0, 0.0]])),
        (np.array([0, 42]), np.array([[1.0, 0.0], [2.0, 0.0]])),
        (np.array([0, 1]), np.array([[1.0, 0.0]])),
        "not a context",
        np.zeros((3, 2)),
    ],
)
def test_bad_contexts_are_errors(bad):
    nav = Navigator()
    nav.step(observe(*WORLD, (0.0, 0.0, 0.0)))
    with pytest.raises(ContextError):
        nav.step(bad)


def test_same_input_same_run_bit_for_bit():
    runs = []
    for _ in range(2):
        nav = Navigator()
        out = _straight(nav, WORLD, (-2.0, 1.0, 0.2), 60, seed=5)
        runs.append(np.array([[*e.position, e.heading, e.place_cell] for e, _ in out]))
    assert np.array_equal(runs[0], runs[1])


def test_read_only_state_for_viewers_and_tasks():
    nav = Navigator()
    _straight(nav, WORLD, (-2.0, 0.0, 0.0), 40)
    assert nav.grid_activity.shape == (11, 11) and nav.grid_activity.max() > 0
    hd = nav.head_direction_activity
    assert hd.shape == (360,) and np.argmax(hd) in (359, 0, 1)
    acts = nav.place_cell_activities()
    assert set(acts) == set(nav.graph.ids) and all(-1 <= v <= 1 for v in acts.values())
    # Eq. 3: the first place cell, seen from the agent: behind it, about 2 BU away
    ego = nav.egocentric_position(0)
    assert ego[0] < -1.5 and abs(ego[1]) < 0.2
    assert nav.graph.shortest_path(nav.active_id, 0) == [1, 0]


def test_several_modules_can_coexist():
    params = NavigatorParams(
        grid_modules=(GridModuleParams(spacing=0.5, orientation_deg=20.0), GridModuleParams())
    )
    nav = Navigator(params)
    assert nav.primary.params.spacing == 0.3
    out = _straight(nav, WORLD, (-2.0, 0.0, 0.0), 40)
    assert len(nav.module_matches) == 2 and all(m is not None for m in nav.module_matches)
    # border events follow the smallest spacing: a new cell within 1.6 BU
    assert any(Event.CREATED in e.events for e, _ in out[1:33])


def test_context_update_can_be_switched_off():
    from predinav.model.params import PlaceCellParams

    on, off = (
        Navigator(),
        Navigator(NavigatorParams(place_cell=PlaceCellParams(context_update=False))),
    )
    for nav in (on, off):
        # turning in place: new cues come into view
        rng = np.random.default_rng(2)
        for k in range(20):
            nav.step(observe(*WORLD, (0.0, 0.0, np.deg2rad(3.0 * k)), rng, 0.5, 0.01))
    first = observe(*WORLD, (0.0, 0.0, 0.0))
    assert len(off.graph[0]) == len(first) and off.graph[0].version == 0
    assert len(on.graph[0]) > len(first)


def test_reference_and_numpy_kernels_give_the_same_run():
    from dataclasses import replace

    runs = []
    for kind in ("reference", "numpy"):
        params = NavigatorParams(grid_modules=(replace(GridModuleParams(), kernel=kind),))
        nav = Navigator(params)
        out = _straight(nav, WORLD, (-1.0, 0.0, 0.1), 8, seed=9)
        runs.append(np.array([[*e.position, e.heading] for e, _ in out]))
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-9)


def test_coming_back_the_other_way_starts_a_new_sequence():
    # Sec. 5.3: with a 180 degree view, the place cells recorded on the way out cannot track the
    # way back; the model keeps its active cell and grows a new sequence instead of switching
    nav = Navigator()
    out = _straight(nav, WORLD, (-2.0, 0.0, 0.0), 40)
    assert out[-1][0].place_cell == 1
    rng = np.random.default_rng(4)
    x = -2.0 + 40 * 0.05
    for k in range(1, 37):  # turn around in place
        nav.step(observe(*WORLD, (x, 0.0, np.deg2rad(5.0 * k)), rng, 0.5, 0.01))
    back = _straight(nav, WORLD, (x, 0.0, np.pi), 45, seed=6)
    events = [e.events for e, _ in back]
    assert not any(Event.SWITCHED in ev for ev in events)
    assert any(Event.CREATED in ev for ev in events) and nav.active_id >= 2
    glob = GlobalEstimator(np.array([-2.0, 0.0, 0.0]))
    est, pose = back[-1]
    g = glob(nav.graph, est.place_cell, est.position, est.heading)
    assert np.hypot(g[0] - pose[0], g[1] - pose[1]) < 0.3
