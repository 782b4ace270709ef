"""All-round contexts (``PlaceCellParams.all_round``): the place cells around the agent learn the
sides of their place they never saw, only from views that localise where their links put the
agent, and never beyond the size cap."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from model_synth import observe, scattered_cues

from predinav.model.navigator import Navigator
from predinav.model.params import GraphParams, NavigatorParams, ParameterError, PlaceCellParams

WORLD = scattered_cues(np.random.default_rng(11), n=260, size=10.0, n_types=3)


def _params(**place_cell) -> NavigatorParams:
    # place cells at border cells only: the views here turn on the spot, which would otherwise
    # make new place cells (renew_turn_deg) where these tests teach the ones already there
    return NavigatorParams(renew_turn_deg=None, place_cell=PlaceCellParams(**place_cell))


def _passes(n_passes: int) -> list[tuple[float, float, float]]:
    """Poses of walks back and forth along y = 0 between x = -2 and 2, turning on the spot at
    each end (5 degrees per step) and half way: every place is passed facing east and west."""
    poses: list[tuple[float, float, float]] = []
    x, h = -2.0, 0.0
    for k in range(n_passes):
        east = k % 2 == 0
        h = 0.0 if east else np.pi
        for _ in range(80):
            poses.append((x, 0.0, h))
            if abs(x) < 0.03:  # half way: look around
                poses.extend((x, 0.0, h + np.deg2rad(5.0 * j)) for j in range(1, 73))
            x += 0.05 if east else -0.05
        poses.extend((x, 0.0, h + np.deg2rad(5.0 * j)) for j in range(1, 37))
    return poses


def _walk(nav: Navigator, poses, seed: int = 0):
    """Step along ``poses``; returns the estimates and, per step, the ids of the place cells
    other than the one active before the step whose context changed during it."""
    rng = np.random.default_rng(seed)
    out, around = [], []
    for pose in poses:
        before = {pc.id: pc.version for pc in nav.graph.place_cells}
        active = nav.active_id
        est = nav.step(observe(*WORLD, pose, rng, 0.5, 0.01))
        out.append(est)
        around.append(
            [i for i, v in before.items() if i != active and nav.graph[i].version != v]
        )
    return out, around


@pytest.mark.parametrize("cap", [45, 80])
def test_contexts_never_exceed_the_cap_however_often_a_place_is_passed(cap):
    nav = Navigator(_params(all_round=True, max_cues=cap))
    rng = np.random.default_rng(3)
    sizes = []
    around_writes = 0
    for pose in _passes(6):
        before = {pc.id: pc.version for pc in nav.graph.place_cells}
        active = nav.active_id
        nav.step(observe(*WORLD, pose, rng, 0.5, 0.01))
        written = [i for i, v in before.items() if i != active and nav.graph[i].version != v]
        # the cost per step is bounded: at most all_round_cells place cells besides the active one
        assert len(written) <= nav.params.place_cell.all_round_cells
        around_writes += len(written)
        sizes.append(max(len(pc) for pc in nav.graph.place_cells))
    assert max(sizes) == cap  # the cap binds (the passes see more than it holds) ...
    assert all(s <= cap for s in sizes)  # ... and holds at every step
    assert around_writes > 0  # the place cells around the agent were written to


def test_the_switch_off_writes_only_the_active_place_cell():
    poses = _passes(2)
    off = Navigator(_params(all_round=False))
    _, around_off = _walk(off, poses)
    on = Navigator(_params(all_round=True))
    _, around_on = _walk(on, poses)
    assert sum(map(len, around_off)) == 0
    assert sum(map(len, around_on)) > 0
    # the runtime switch: the same as the parameter, and off stops the writes at once
    late = Navigator(_params(all_round=True))
    assert late.all_round is True
    late.all_round = False
    _, around_late = _walk(late, poses)
    assert sum(map(len, around_late)) == 0
    with pytest.raises(ParameterError, match="all_round"):
        late.all_round = "yes"  # type: ignore[assignment]


def test_without_the_context_update_nothing_is_written():
    # a refined frame is moved (a new version) with nothing learnt: no refinement here
    nav = Navigator(
        replace(_params(all_round=True, context_update=False), graph=GraphParams(refine_steps=0))
    )
    _walk(nav, _passes(2))
    assert all(pc.version == 0 for pc in nav.graph.place_cells)


def test_same_seed_same_run_bit_for_bit():
    poses = _passes(3)
    runs = []
    for _ in range(2):
        nav = Navigator(_params(all_round=True))
        out, _ = _walk(nav, poses, seed=5)
        runs.append(
            (
                np.array([[*e.position, e.heading, e.quality] for e in out]),
                [e.events for e in out],
                [(pc.types.copy(), pc.xy.copy()) for pc in nav.graph.place_cells],
            )
        )
    (a, ev_a, pcs_a), (b, ev_b, pcs_b) = runs
    assert np.array_equal(a, b) and ev_a == ev_b and len(pcs_a) == len(pcs_b)
    for (ta, xa), (tb, xb) in zip(pcs_a, pcs_b, strict=True):
        assert np.array_equal(ta, tb) and np.array_equal(xa, xb)


def _with_neighbour(params: NavigatorParams, link_error=(0.0, 0.0), rotation_deg=0.0):
    """A Navigator whose first place cell was made at the origin facing east, and a second one
    recorded from (1.2, 0) facing east, linked at (1.2, 0) + ``link_error``, its stored context
    rotated by ``rotation_deg`` (a frame that disagrees with the link)."""
    nav = Navigator(params)
    nav.step(observe(*WORLD, (0.0, 0.0, 0.0)))
    seen = observe(*WORLD, (1.2, 0.0, 0.0))
    stored = seen.transformed(np.deg2rad(rotation_deg), np.zeros(2))
    pc = nav.graph.add_place_cell(stored.types, stored.xy)
    nav.graph.link(0, pc.id, np.array([1.2, 0.0]) + np.asarray(link_error))
    return nav, pc


def _turn_north(nav: Navigator) -> None:
    """Turn on the spot at the origin from east to north: the view sweeps over the place cell at
    (1.2, 0) from a side it was not recorded from."""
    rng = np.random.default_rng(8)
    for k in range(1, 19):
        nav.step(observe(*WORLD, (0.0, 0.0, np.deg2rad(5.0 * k)), rng, 0.5, 0.01))


def test_a_view_that_localises_where_the_link_says_adds_its_cues_where_they_are():
    nav, pc = _with_neighbour(_params(all_round=True))
    n0, m0 = len(pc), len(nav.graph[0])
    _turn_north(nav)
    assert nav.active_id == 0 and len(pc) > n0
    # every added cue lies on a true cue of its type, in its place cell's frame, as precisely as
    # the active place cell's own update places the same views' cues: within 5 % of the cue's
    # distance from the agent (0.5 degree bearing and 1 % depth noise, and the pose's error)
    types, xy = WORLD
    for cell, origin, first in ((pc, [1.2, 0.0], n0), (nav.graph[0], [0.0, 0.0], m0)):
        truth = np.asarray(xy, float) - origin
        for t, p in zip(cell.types[first:], cell.xy[first:], strict=True):
            d = np.hypot(*(truth[types == t] - p).T)
            assert d.min() < 0.02 + 0.05 * float(np.hypot(*(p + origin)))


@pytest.mark.parametrize(
    ("link_error", "rotation_deg"),
    [((0.45, 0.0), 0.0), ((0.0, -0.4), 0.0), ((0.0, 0.0), 8.0)],
    ids=["link-0.45-east", "link-0.4-south", "frame-rotated-8-deg"],
)
def test_a_view_that_localises_elsewhere_adds_nothing(link_error, rotation_deg):
    nav, pc = _with_neighbour(_params(all_round=True), link_error, rotation_deg)
    _turn_north(nav)
    assert pc.version == 0 and nav.active_id == 0
    # the same views do write once the agreement is not asked for: what kept them out was the
    # disagreement between the localisation and the link
    loose = _params(all_round=True, all_round_tolerance=2.0, all_round_heading_deg=20.0)
    nav, pc = _with_neighbour(loose, link_error, rotation_deg)
    _turn_north(nav)
    assert pc.version > 0


@pytest.mark.parametrize(
    "bad",
    [
        {"all_round": 1},
        {"all_round_radius": 0.0},
        {"all_round_cells": 0},
        {"all_round_cells": True},
        {"all_round_tolerance": -0.1},
        {"all_round_heading_deg": float("nan")},
        {"all_round_min_overlap": 1.5},
    ],
)
def test_bad_all_round_parameters_name_the_field(bad):
    (name,) = bad
    with pytest.raises(ParameterError, match=name):
        replace(PlaceCellParams(), **bad)
