"""Recognition's safeguards against wrong loop closures: a closure that waits for the view to go
on matching (``GraphParams.closure_steps``), and the paper's parameters kept expressible
(``NavigatorParams.paper``)."""

import dataclasses

import numpy as np
import pytest
from model_synth import observe, ring_world

from predinav.model.navigator import Event, Navigator
from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    MapRelaxationParams,
    NavigatorParams,
    ParameterError,
    PlaceCellParams,
    RelocalisationParams,
)

RADIUS = 4.0
RING = ring_world(np.random.default_rng(1))


def _params(closure_steps: int) -> NavigatorParams:
    p = NavigatorParams.paper()
    return dataclasses.replace(p, graph=dataclasses.replace(p.graph, closure_steps=closure_steps))


def _ring_walk(nav: Navigator, laps: float = 1.1, turn_back_after: int | None = None):
    """Go round the ring facing along it; from step ``turn_back_after`` on, stop and turn round
    on the spot, 8 degrees a step."""
    types, xy = RING
    rng = np.random.default_rng(0)
    th, turn = 0.0, 0.0
    out = []
    for k in range(int(2 * np.pi * RADIUS / 0.05 * laps)):
        pose = (RADIUS * np.cos(th), RADIUS * np.sin(th), th + np.pi / 2 + turn)
        est = nav.step(observe(types, xy, pose, rng, 0.5, 0.01))
        out.append((k, est))
        if turn_back_after is not None and k >= turn_back_after:
            turn = min(turn + np.deg2rad(8.0), np.pi)  # turn round where the agent stands
        else:
            th += 0.05 / RADIUS
    return out


def _recognitions(run):
    return [(k, est.linked) for k, est in run if Event.RECOGNISED in est.events]


def test_a_waiting_closure_links_the_same_place_later():
    now = _recognitions(_ring_walk(Navigator(_params(0))))
    later = _recognitions(_ring_walk(Navigator(_params(10))))
    assert now and later
    (k0, cell0), (k1, cell1) = now[0], later[0]
    assert cell1 == cell0  # the place the immediate closure found
    assert k1 >= k0 + 10  # after ten confirmations as the agent moved on


def test_a_closure_whose_view_stops_matching_is_dropped():
    # where the immediate closure happens, the agent turns round instead of going on: its view
    # leaves what the recognised place cell stored (180 degree field of view), so the waiting
    # closure must not be made
    (k0, _), *_ = _recognitions(_ring_walk(Navigator(_params(0))))
    run = _ring_walk(Navigator(_params(20)), laps=1.3, turn_back_after=k0)
    assert len(run) > k0 + 60  # time enough to confirm it, had it held
    assert not _recognitions(run)
    # and going on along the ring, the same wait closes the loop
    assert _recognitions(_ring_walk(Navigator(_params(20)), laps=1.3))


def test_a_waiting_closure_is_deterministic():
    a = [(k, e.linked, tuple(e.position)) for k, e in _ring_walk(Navigator(_params(10)))]
    b = [(k, e.linked, tuple(e.position)) for k, e in _ring_walk(Navigator(_params(10)))]
    assert a == b


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_closure_steps_must_be_a_count(bad):
    with pytest.raises(ParameterError, match="closure_steps"):
        GraphParams(closure_steps=bad)


def test_closure_radius_must_be_positive():
    with pytest.raises(ParameterError, match="closure_radius"):
        GraphParams(closure_radius=0.0)


def test_paper_parameters_are_the_published_model_field_for_field():
    paper = NavigatorParams.paper()
    # written out independently: every safeguard and extension the paper does not have is off
    expected = NavigatorParams(
        renew_turn_deg=None,
        grid_modules=(GridModuleParams(steady_radius=None, heading_weight=0.0),),
        place_cell=PlaceCellParams(all_round=False),
        graph=GraphParams(distinct_shifts=(), closure_steps=0, min_support=0, refine_steps=0),
        relocalisation=RelocalisationParams(enabled=False),
        relaxation=MapRelaxationParams(enabled=False),
    )
    assert paper == expected
    assert paper.to_dict() == expected.to_dict()
    assert Navigator(paper).relaxation is False
    assert Navigator(paper).all_round is False
    assert Navigator(paper).relocalisation is False
    # the five defaults beyond the paper
    assert NavigatorParams().renew_turn_deg == 60.0
    assert NavigatorParams().grid_modules[0].steady_radius == 1
    assert NavigatorParams().grid_modules[0].heading_weight == 0.001
    assert NavigatorParams().graph.refine_steps == 8
    assert NavigatorParams().relocalisation.enabled is True
    assert Navigator(NavigatorParams()).relocalisation is True
