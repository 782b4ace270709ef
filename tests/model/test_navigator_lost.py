"""Lost and found: a kidnapped agent is declared lost, tracks on a place cell of its own, and
is relocalised at the place cell it really is in, on a synthetic world of known geometry."""

from dataclasses import replace

import numpy as np
from model_synth import observe, scattered_cues

from predinav.model.navigator import Event, Navigator
from predinav.model.params import NavigatorParams, RelocalisationParams

ON = replace(NavigatorParams(), relocalisation=RelocalisationParams(enabled=True))


def _walk(nav, types, xy, xs, y, rng, created):
    """Walk east along y at the given x; record where each new place cell was created."""
    events = []
    for x in xs:
        est = nav.step(observe(types, xy, (x, y, 0.0), rng, 0.5, 0.01))
        if Event.CREATED in est.events and not est.lost and Event.LOST not in est.events:
            created[est.linked] = x
        events.append((x, est))
    return events


def test_a_kidnap_raises_lost_then_relocalised_at_the_right_place_cell():
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator(ON)
    created: dict[int, float] = {}
    first = _walk(nav, types, xy, np.arange(-6.0, 6.0, 0.05), 0.0, rng, created)
    assert not any(est.lost for _, est in first)  # an ordinary walk never gets lost
    assert len(created) > 5
    # kidnapped back to x = -3, walking east again
    after = _walk(nav, types, xy, np.arange(-3.0, 1.0, 0.05), 0.0, rng, {})
    lost = [k for k, (_, est) in enumerate(after) if Event.LOST in est.events]
    found = [k for k, (_, est) in enumerate(after) if Event.RELOCALISED in est.events]
    assert lost and lost[0] <= 3, "the jump must be noticed within a few steps"
    assert found and found[0] > lost[0]
    x_found, est = after[found[0]]
    assert est.linked in created  # a place cell of the map, not of the lost fragment
    # the recognised place cell's frame puts the agent where it truly is
    assert abs((created[est.linked] + est.position[0]) - x_found) < 0.5
    assert abs(est.position[1]) < 0.5 and abs(est.heading) < np.deg2rad(3.0)
    assert not est.lost and not nav.lost
    assert all(e.lost for _, e in after[lost[0] : found[0]])


def test_relocalisation_off_is_the_papers_model():
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator()  # the default: off
    assert not nav.relocalisation
    _walk(nav, types, xy, np.arange(-6.0, 6.0, 0.05), 0.0, rng, {})
    after = _walk(nav, types, xy, np.arange(-3.0, 1.0, 0.05), 0.0, rng, {})
    assert not any(Event.LOST in e.events or e.lost for _, e in after)


def _two_identical_rooms():
    """Two rooms with the same cues, 30 BU apart, joined by a corridor of cues of its own: a
    view inside either room cannot tell which room it is."""
    room_types, room_xy = scattered_cues(np.random.default_rng(21), n=300, size=6.0, n_types=3)
    hall_types = np.random.default_rng(22).integers(0, 3, 250)
    hall_xy = np.random.default_rng(23).uniform([7.0, -6.0], [23.0, 6.0], (250, 2))
    types = np.concatenate([room_types, hall_types, room_types])
    xy = np.concatenate([room_xy, hall_xy, room_xy + [30.0, 0.0]])
    return types, xy


def test_an_alias_in_a_symmetric_world_is_not_relocalised():
    rng = np.random.default_rng(3)
    types, xy = _two_identical_rooms()
    nav = Navigator(ON)
    created: dict[int, float] = {}
    first = _walk(nav, types, xy, np.arange(-5.0, 34.0, 0.08), 0.0, rng, created)
    assert not any(est.lost for _, est in first)
    # both rooms are in the map, each with place cells of the same views
    assert any(x < 0 for x in created.values()) and any(x > 25 for x in created.values())
    # kidnapped back into the first room, walking east where only the room's cues are seen
    after = _walk(nav, types, xy, np.arange(-5.0, -1.0, 0.05), 0.0, rng, {})
    assert any(Event.LOST in est.events for _, est in after)
    # the travel is long enough to take a place (confirm_travel), but two places fit it
    assert 4.0 > RelocalisationParams().confirm_travel
    assert not any(Event.RELOCALISED in est.events for _, est in after)
    assert nav.lost


def _estimates(params, runtime_off=False, kidnap=False):
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator(params)
    if runtime_off:
        nav.relocalisation = False
    xs = np.arange(-6.0, 6.0, 0.05)
    if kidnap:
        xs = np.concatenate([xs, np.arange(-3.0, 1.0, 0.05)])
    out = []
    for x in xs:
        est = nav.step(observe(types, xy, (x, 0.0, 0.0), rng, 0.5, 0.01))
        out.append((est.position.tobytes(), est.heading, est.place_cell, est.events, est.lost))
    return out


def test_same_seed_same_run_bit_for_bit_through_a_kidnap():
    a = _estimates(ON, kidnap=True)
    assert any(Event.RELOCALISED in e[3] for e in a)
    assert a == _estimates(ON, kidnap=True)


def test_relocalisation_that_never_triggers_leaves_the_run_unchanged():
    # a walk that never gets lost: switched on, off by parameter, or off at runtime, the
    # estimates are the same bits (the paper's model is what runs until a surprise)
    off = _estimates(NavigatorParams())
    assert _estimates(ON) == off
    assert _estimates(ON, runtime_off=True) == off


def test_new_parameters_are_checked():
    import pytest

    from predinav.model.params import ParameterError

    for bad in (
        {"ambiguity_ratio": 1.5},
        {"doubt_ratio": -0.1},
        {"max_hypotheses": 0},
        {"doubt_steps": 0},
        {"confirm_travel": -1.0},
        {"turn_distance": float("nan")},
        {"same_place_radius": 0.0},
        {"max_lost_travel": 0.0},
        {"twin_factor": 0},
    ):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            RelocalisationParams(**bad)


def test_the_map_is_not_searched_beyond_max_lost_travel():
    # the kidnap of the first test relocalises; with the search limited to the first 0.5 BU of
    # being lost (less than a place needs to be taken) it never does, and the model stays lost
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    short = replace(ON, relocalisation=replace(ON.relocalisation, max_lost_travel=0.5))
    nav = Navigator(short)
    _walk(nav, types, xy, np.arange(-6.0, 6.0, 0.05), 0.0, rng, {})
    after = _walk(nav, types, xy, np.arange(-3.0, 1.0, 0.05), 0.0, rng, {})
    assert any(Event.LOST in est.events for _, est in after)
    assert not any(Event.RELOCALISED in est.events for _, est in after)
    assert nav.lost
