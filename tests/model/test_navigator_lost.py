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
