"""The Navigator's options for real range sensors (issue 7), each on a scene of known geometry:
the prediction weight, the wide heading search, renewal, a stored context denser than the
matched one, the matching range, the forward motion model and Eq. 1's heading window."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from predinav.context import Context, CueType
from predinav.model.grid_module import GridModule
from predinav.model.navigator import Event, Navigator
from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    HeadDirectionParams,
    NavigatorParams,
    ParameterError,
    PlaceCellParams,
)
from predinav.model.place_cell import PlaceCell

HIT = int(CueType.HIT)
BIG = PlaceCellParams(max_cues=5000)  # room for long walls of dense cues


def _walls(x0: float, x1: float, ys=(-1.0, 1.0), step: float = 0.1) -> np.ndarray:
    x = np.arange(x0, x1 + 1e-9, step)
    return np.concatenate([np.column_stack([x, np.full_like(x, y)]) for y in ys])


def _ctx(xy: np.ndarray) -> Context:
    return Context(np.full(xy.shape[0], HIT, dtype=np.int8), xy)


def _seen_from(world: np.ndarray, x: float, y: float, heading: float) -> np.ndarray:
    """World points in the egocentric frame of the pose, within a 180 degree field of view."""
    c, s = np.cos(heading), np.sin(heading)
    d = world - np.array([x, y])
    ego = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
    return ego[ego[:, 0] > 0.0]


def _module(weight: float) -> GridModule:
    return GridModule(GridModuleParams(pairing="nearest", prediction_weight=weight))


# -- the prediction weight -------------------------------------------------------------------
@pytest.mark.parametrize("predicted", [0.4, -0.3])
def test_along_a_featureless_corridor_the_estimate_follows_the_prediction(predicted) -> None:
    # the stored walls reach farther than the seen ones (as Killian's stored contexts do): the
    # seen walls are then matched all along wherever the agent is along x
    stored = _walls(-30.0, 30.0)
    module = _module(0.004)
    module.load(PlaceCell(0, np.full(stored.shape[0], HIT), stored, BIG))
    seen = _walls(-20.0, 20.0)
    headings = np.radians(np.arange(-3.0, 4.0))
    m = module.localise(np.full(seen.shape[0], HIT), seen, headings, np.arange(7),
                        np.array([predicted, 0.0]), radius=2)
    assert m is not None
    assert m.position[0] == pytest.approx(predicted, abs=0.03)
    assert abs(m.position[1]) < 0.03 and abs(m.heading) < np.radians(0.2)


def test_where_the_view_decides_the_evidence_beats_the_prediction() -> None:
    end = np.column_stack([np.full(21, 5.0), np.linspace(-1.0, 1.0, 21)])  # an end wall
    world = np.concatenate([_walls(-20.0, 5.0), end])
    module = _module(0.004)
    module.load(PlaceCell(0, np.full(world.shape[0], HIT), world, BIG))
    seen = world - np.array([0.3, 0.0])  # the agent moved 0.3 m towards the end wall
    m = module.localise(np.full(seen.shape[0], HIT), seen, np.zeros(1), np.zeros(1, int),
                        np.array([0.6, 0.0]), radius=2)
    assert m.position[0] == pytest.approx(0.3, abs=0.03)


def test_without_a_prediction_weight_the_localisation_is_the_papers_argmax() -> None:
    end = np.column_stack([np.full(21, 5.0), np.linspace(-1.0, 1.0, 21)])
    world = np.concatenate([_walls(-20.0, 5.0), end])
    seen = world - np.array([0.3, 0.0])
    results = []
    for predicted in (0.0, 0.6):
        module = _module(0.0)
        module.load(PlaceCell(0, np.full(world.shape[0], HIT), world, BIG))
        results.append(module.localise(np.full(seen.shape[0], HIT), seen, np.zeros(1),
                                       np.zeros(1, int), np.array([predicted, 0.0]), radius=2))
    # the prediction only centres the window: both find the same maximum
    assert np.allclose(results[0].position, results[1].position)
    assert results[0].score == results[1].score


# -- the wide heading search and renewal ---------------------------------------------------------
def _room() -> np.ndarray:
    rng = np.random.default_rng(7)
    # an irregular room: walls with bumps, so that every heading looks different
    t = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
    r = 6.0 + 1.5 * np.sin(3.0 * t) + 0.8 * np.cos(5.0 * t + 1.0)
    return np.column_stack([r * np.cos(t), r * np.sin(t)]) + rng.normal(0.0, 0.005, (720, 2))


def _params(ratio: float, renew: float = 0.0) -> NavigatorParams:
    return NavigatorParams(
        head_direction=HeadDirectionParams(tracking_window_deg=20.0, wide_search_ratio=ratio),
        place_cell=BIG,
        grid_modules=(GridModuleParams(pairing="nearest"),),
        graph=GraphParams(recognition=False),
        renew_quality=renew,
        renew_turn_deg=None,  # the renewal on the match alone
    )


@pytest.mark.parametrize(("ratio", "found"), [(0.0, False), (0.8, True)])
def test_a_turn_beyond_the_tracking_window_is_found_by_the_wide_search(ratio, found) -> None:
    room = _room()
    nav = Navigator(_params(ratio))
    nav.step(_ctx(_seen_from(room, 0.0, 0.0, 0.0)))
    est = nav.step(_ctx(_seen_from(room, 0.0, 0.0, np.radians(70.0))))  # turned on the spot
    err = abs(np.degrees(est.heading) - 70.0)
    assert (err < 1.0) == found


def test_a_view_that_leaves_the_place_cell_renews_it_where_the_agent_is() -> None:
    room = _room()
    nav = Navigator(_params(0.8, renew=0.9))
    nav.step(_ctx(_seen_from(room, 0.0, 0.0, 0.0)))
    est = nav.step(_ctx(_seen_from(room, 0.0, 0.0, np.radians(70.0))))
    assert Event.CREATED in est.events and len(nav.graph) == 2
    assert not nav.primary.is_border(est.position)  # not a border event
    # the new place cell sits where the agent is (its residual is under half a grid cell)
    assert np.hypot(*est.position) < 0.5 * nav.primary.params.spacing * np.sqrt(2.0)
    # without renewal, the same view stays in the first place cell
    nav = Navigator(_params(0.8, renew=0.0))
    nav.step(_ctx(_seen_from(room, 0.0, 0.0, 0.0)))
    est = nav.step(_ctx(_seen_from(room, 0.0, 0.0, np.radians(70.0))))
    assert Event.CREATED not in est.events and len(nav.graph) == 1


def _turn_on_the_spot(renew_turn_deg: float | None) -> list:
    """Estimates of an agent turning on the spot by 180 degrees, 5 degrees a step, among
    scattered cues (noise-free), from the view that made the first place cell."""
    from model_synth import observe, scattered_cues

    types, xy = scattered_cues(np.random.default_rng(3), n=400, size=10.0)
    nav = Navigator(NavigatorParams(renew_turn_deg=renew_turn_deg))
    return [nav.step(observe(types, xy, (0.0, 0.0, np.radians(h)))) for h in range(0, 185, 5)]


def test_a_turn_beyond_renew_turn_deg_makes_a_place_cell_where_the_agent_is() -> None:
    """With renew_turn_deg=60 a place cell is made each time the heading has turned by more
    than 60 degrees since the active one became active (it records the heading at its first
    step there): 180 degrees in 5 degree steps make two, each 60-70 degrees of true turn after
    the one before (the first step's heading, estimated, within a step of the truth);
    standing still, no border cell is ever reached."""
    ests = _turn_on_the_spot(60.0)
    made = [k for k, e in enumerate(ests) if Event.CREATED in e.events]
    assert len(made) == 3 and made[0] == 0  # the first view, then two renewals
    assert all(60 <= 5 * (b - a) <= 70 for a, b in zip(made, made[1:], strict=False))
    for k in made[1:]:
        assert ests[k].previous_place_cell != ests[k].linked  # linked from the one before
        assert np.hypot(*ests[k].position) < 0.3  # where the agent is, not at a border
    assert all(e.quality > 0.5 for e in ests[1:])  # every view still fits where it is tracked
    plain = _turn_on_the_spot(None)
    assert [k for k, e in enumerate(plain) if Event.CREATED in e.events] == [0]
    assert min(e.quality for e in plain[1:]) < min(e.quality for e in ests[1:])


# -- what is stored and what is matched --------------------------------------------------------
def test_a_new_place_cell_stores_the_store_context_built_only_when_needed() -> None:
    room = _room()
    calls = []
    dense = _ctx(_seen_from(room, 0.0, 0.0, 0.0))
    sparse = dense.subset(np.arange(0, len(dense), 4))

    def store() -> Context:
        calls.append(1)
        return dense

    nav = Navigator(_params(0.0))
    nav.step(sparse, store=store)
    assert len(calls) == 1 and len(nav.graph[0]) == len(dense)
    nav.step(sparse, store=store)  # tracked, nothing created: not built
    assert len(calls) == 1
    nav.step(sparse, store=dense)  # a Context is taken as it is
    assert len(nav.graph[0]) == len(dense)


def test_cues_beyond_the_matching_range_are_stored_but_not_matched() -> None:
    room = _room()
    near = _seen_from(room, 0.0, 0.0, 0.0)
    near = near[np.hypot(*near.T) <= 5.0]
    far = np.column_stack([np.linspace(8.0, 12.0, 40), np.linspace(-3.0, 3.0, 40)])
    params = replace(_params(0.0), max_match_distance=6.0)
    nav = Navigator(params)
    nav.step(_ctx(np.concatenate([near, far])))
    assert len(nav.graph[0]) == near.shape[0] + far.shape[0]
    moved = _seen_from(room, 0.2, 0.1, 0.05)
    moved = moved[np.hypot(*moved.T) <= 5.0]
    # far cues that contradict the movement change nothing: they are not matched
    a = Navigator(params)
    a.step(_ctx(np.concatenate([near, far])))
    with_far = a.step(_ctx(np.concatenate([moved, far + 0.7])))
    b = Navigator(params)
    b.step(_ctx(np.concatenate([near, far])))
    without = b.step(_ctx(moved))
    assert np.array_equal(with_far.position, without.position)
    assert with_far.heading == without.heading


# -- the forward motion model -------------------------------------------------------------------
@pytest.mark.parametrize(("model", "expected"), [("velocity", -0.3), ("forward", 0.0)])
def test_the_forward_model_never_repeats_a_backward_movement(model, expected) -> None:
    end = np.column_stack([np.full(21, 5.0), np.linspace(-1.0, 1.0, 21)])
    world = np.concatenate([_walls(0.2, 5.0), end])
    params = replace(_params(0.0), motion_model=model)
    nav = Navigator(params)
    nav.step(_ctx(world))
    nav.step(_ctx(world + np.array([0.3, 0.0])))  # the agent stepped back 0.3 m
    assert nav.velocity[0] == pytest.approx(expected, abs=0.03)
    assert nav.velocity[1] == pytest.approx(0.0, abs=0.03)


def test_the_forward_model_predicts_along_the_heading() -> None:
    room = _room()
    params = replace(_params(0.0), motion_model="forward")
    nav = Navigator(params)
    nav.step(_ctx(_seen_from(room, 0.0, 0.0, 0.0)))
    nav.step(_ctx(_seen_from(room, 0.3, 0.0, 0.0)))
    assert nav.velocity == pytest.approx([0.3, 0.0], abs=0.03)
    est = nav.step(_ctx(_seen_from(room, 0.6, 0.0, 0.0)))
    assert est.position == pytest.approx([0.6, 0.0], abs=0.03)


# -- Eq. 1's heading window and the new parameters' checks -------------------------------------
def test_eq1_is_maximised_within_the_activity_window() -> None:
    nav = Navigator(replace(_params(0.0), graph=GraphParams(activity_window_deg=6.0)))
    assert nav._activity_angles().shape == (13,)
    assert Navigator(_params(0.0))._activity_angles().shape == (360,)


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        (NavigatorParams, {"renew_quality": 1.5}, "renew_quality"),
        (NavigatorParams, {"renew_turn_deg": 180.0}, "renew_turn_deg"),
        (NavigatorParams, {"renew_turn_deg": 0.0}, "renew_turn_deg"),
        (NavigatorParams, {"motion_model": "ballistic"}, "motion_model"),
        (NavigatorParams, {"max_match_distance": 0.0}, "max_match_distance"),
        (NavigatorParams, {"max_speed": -1.0}, "max_speed"),
        (HeadDirectionParams, {"wide_search_ratio": 2.0}, "wide_search_ratio"),
        (GridModuleParams, {"prediction_weight": -1.0}, "prediction_weight"),
        (GraphParams, {"activity_window_deg": 0.0}, "activity_window_deg"),
        (GraphParams, {"distinct_shifts": (1.0, -2.0)}, "distinct_shifts"),
        (GraphParams, {"distinct_ratio": 0.0}, "distinct_ratio"),
        (GraphParams, {"recognition_radius": 0.0}, "recognition_radius"),
        (GraphParams, {"min_support": -1}, "min_support"),
    ],
)
def test_bad_values_name_the_field(cls, kwargs, field) -> None:
    with pytest.raises(ParameterError, match=field):
        cls(**kwargs)
