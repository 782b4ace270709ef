"""A new place cell's frame measured from its parent's over several views
(``GraphParams.refine_steps``): a heading error made at a creation is taken out again, and a
place cell's frame moves as a rigid whole. On the synthetic world of ``model_synth``, whose
geometry is exact."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from model_synth import observe, scattered_cues

from predinav.evaluation.global_estimate import GlobalEstimator
from predinav.model.navigator import Navigator
from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    NavigatorParams,
    ParameterError,
    PlaceCellParams,
)
from predinav.model.place_cell import PlaceCell

TYPES, XY = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
ERROR = math.radians(3.0)


def _walk_with_a_wrong_creation(refine_steps: int, steps: int = 120):
    """Walk east along y = 0 (noise-free views); the first place cell made after the start is
    made with the heading estimate 3 degrees off. Returns (the Navigator, per step the error of
    the global estimate's heading (rad) and position (BU) against the truth)."""
    params = replace(NavigatorParams(), graph=replace(GraphParams(), refine_steps=refine_steps))
    nav = Navigator(params)
    original = nav._create_at_border
    injected = []

    def create_wrong(ctx):
        if not injected:
            injected.append(True)
            nav._heading += ERROR  # the estimate of the moment is off: so is the new frame
        return original(ctx)

    nav._create_at_border = create_wrong
    x0 = -6.0
    ge = GlobalEstimator(np.array([x0, 0.0, 0.0]))
    head, pos = [], []
    for k in range(steps):
        x = x0 + 0.05 * k
        est = nav.step(observe(TYPES, XY, (x, 0.0, 0.0)))
        g = ge(nav.graph, est.place_cell, est.position, est.heading)
        head.append(float(math.remainder(g[2], 2 * math.pi)))
        pos.append(float(np.hypot(g[0] - x, g[1])))
    assert injected, "the walk made no place cell after the first"
    return nav, np.array(head), np.array(pos)


def test_a_heading_error_made_at_a_creation_stays_without_refinement():
    """Every place cell after the wrong one inherits its frame: the error is never taken out."""
    _, head, _ = _walk_with_a_wrong_creation(0)
    assert abs(head[-1]) >= 0.8 * ERROR


def test_the_refinement_takes_a_creation_s_heading_error_out_again():
    _, head, pos = _walk_with_a_wrong_creation(8)
    assert abs(head[-1]) < 0.2 * ERROR
    _, head0, pos0 = _walk_with_a_wrong_creation(0)
    # the sideways error the wrong heading builds up over the walk is gone as well
    assert pos[-1] < 0.5 * pos0[-1]


@pytest.mark.parametrize("refine_steps", [0, 8, 1000])
def test_only_a_refinement_matches_the_view_in_a_place_cell_that_is_not_active(
    monkeypatch, refine_steps
):
    """Off (the paper's step), every grid match of the walk is in the active place cell; on,
    the views after each creation are matched in the new place cell's parent as well, once the
    last one is taken: a refinement longer than any place cell lasts (1000) matches nothing."""
    from predinav.model.grid_module import GridModule

    params = replace(NavigatorParams(), graph=replace(GraphParams(), refine_steps=refine_steps))
    nav = Navigator(params)
    elsewhere = []
    original = GridModule.localise

    def spy(self, *args, place_cell=None, **kwargs):
        if place_cell is not None and place_cell.id != nav._active:
            elsewhere.append(place_cell.id)
        return original(self, *args, place_cell=place_cell, **kwargs)

    monkeypatch.setattr(GridModule, "localise", spy)
    for k in range(120):
        nav.step(observe(TYPES, XY, (-6.0 + 0.05 * k, 0.0, 0.0)))
    assert len(nav.graph) >= 3
    if refine_steps == 8:
        assert len(elsewhere) >= refine_steps
    else:
        assert elsewhere == []


@given(
    rot=st.floats(-math.pi, math.pi),
    dx=st.floats(-5.0, 5.0),
    dy=st.floats(-5.0, 5.0),
)
def test_reanchoring_is_a_rigid_motion_and_undone_by_its_inverse(rot, dx, dy):
    rng = np.random.default_rng(1)
    xy = rng.uniform(-4.0, 4.0, (30, 2))
    pc = PlaceCell(0, rng.integers(0, 3, 30), xy, heading=0.5)
    before = pc.xy.copy()
    pc.reanchor(rot, np.array([dx, dy]))
    assert pc.version == 1
    # distances between cues are kept (rigid), and each cue went where R p + t says
    np.testing.assert_allclose(
        np.linalg.norm(pc.xy[1:] - pc.xy[:-1], axis=1),
        np.linalg.norm(before[1:] - before[:-1], axis=1),
        atol=1e-9,
    )
    c, s = math.cos(rot), math.sin(rot)
    np.testing.assert_allclose(pc.xy, before @ np.array([[c, s], [-s, c]]) + [dx, dy], atol=1e-9)
    assert -math.pi <= pc.heading <= math.pi
    assert math.remainder(pc.heading - 0.5 - rot, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    # the inverse motion: turn back by -rot about the origin after taking the shift off
    back = -np.array([[c, s], [-s, c]]) @ np.array([dx, dy])
    pc.reanchor(-rot, back)
    np.testing.assert_allclose(pc.xy, before, atol=1e-9)


@pytest.mark.parametrize("value", [-1, 1.5, True, "8"])
def test_refine_steps_is_validated(value):
    with pytest.raises(ParameterError, match="refine_steps"):
        GraphParams(refine_steps=value)


def test_the_paper_s_model_does_not_refine():
    assert NavigatorParams.paper().graph.refine_steps == 0
    assert NavigatorParams().graph.refine_steps == 8


def test_a_copy_of_a_place_cell_keeps_what_it_was():
    """The parent's context of each view, matched later: the copy has the id, version, cues,
    counts and heading of the moment, and what the place cell learns after is not in it, not
    even a stored cue moved to the mean of its observations (changed where it lies)."""
    rng = np.random.default_rng(2)
    params = PlaceCellParams(average_cues=True)
    pc = PlaceCell(4, rng.integers(0, 3, 20), rng.uniform(-3, 3, (20, 2)), params, heading=0.3)
    pc.add_cues(np.array([1]), np.array([[9.0, 9.0]]))
    twin = pc.copy()
    assert (twin.id, twin.version, twin.heading) == (pc.id, pc.version, pc.heading)
    np.testing.assert_array_equal(twin.types, pc.types)
    np.testing.assert_array_equal(twin.xy, pc.xy)
    np.testing.assert_array_equal(twin.counts, pc.counts)
    xy, counts = twin.xy.copy(), twin.counts.copy()
    pc.add_cues(pc.types[:1], pc.xy[:1] + 0.01)  # seen again: averaged into the stored cue
    assert pc.counts[0] == 2.0 and not np.array_equal(pc.xy[0], xy[0])
    np.testing.assert_array_equal(twin.xy, xy)
    np.testing.assert_array_equal(twin.counts, counts)
    pc.add_cues(np.array([2]), np.array([[-9.0, 9.0]]))
    pc.reanchor(0.4, np.array([1.0, 0.0]))
    assert len(twin) == len(pc) - 1 and twin.version == pc.version - 3
    assert twin.heading == 0.3
    np.testing.assert_array_equal(twin.xy, xy)


def _turning_walk(k: int) -> tuple[float, float, float]:
    """A walk east at 0.1 BU per step that weaves and turns up to 3 degrees per step: over a
    refinement's 8 views the heading moves by more than the tracking window's half-width and
    the position by more than its radius, so a view matched with another view's heading or
    position would come out elsewhere."""
    return (-7.0 + 0.1 * k, 0.5 * math.sin(k / 12.0), 0.5 * math.sin(k / 10.0))


@pytest.mark.parametrize(
    "variant",
    [
        NavigatorParams(graph=GraphParams(refine_steps=8)),
        # a scorer that reads the stored arrays, and cues averaged where they lie (all-round
        # contexts); 3 views, few enough for the scorers of the first to be still cached
        NavigatorParams(
            graph=GraphParams(refine_steps=3),
            grid_modules=(GridModuleParams(kernel="reference"),),
            place_cell=PlaceCellParams(average_cues=True, all_round=True),
        ),
    ],
    ids=["default", "reference-kernel-averaged-cues"],
)
def test_a_refinement_matches_each_view_in_the_parent_as_it_was_then(monkeypatch, variant):
    """The views are matched in the parent once the last is taken, each against the parent's
    context of its own step, with its own heading and position: the same samples as
    matching each view as it comes (the reference), although the parent learns at every step in
    between (a new cue, and its stored cues seen again, averaged)."""
    from predinav.model.head_direction import wrap_angle

    rng = np.random.default_rng(3)
    noise = np.random.default_rng(4)
    eager: dict[int, list] = {}
    lazy: dict[int, list] = {}
    versions: set[tuple[int, int]] = set()
    lazy_samples = Navigator._refinement_samples
    refine = Navigator._refine_frame

    def capture(self, r):
        lazy[r.child] = lazy_samples(self, r)
        return lazy[r.child]

    def matched_now_then_learning(self, ctx, match):
        r = self._refining
        parent = self.graph[r.parent] if r.parent in self.graph else None
        if parent is not None and self._active == r.child:
            versions.add((parent.id, parent.version))
            hd = self.head_direction
            idx, angles = hd.window(self._heading, hd.params.tracking_window_deg)
            m = self.primary.localise(
                ctx.types, ctx.xy, angles, idx, r.link + self._pos,
                self.primary.params.tracking_radius, place_cell=parent,
                predicted_heading=self._heading,
            )  # fmt: skip
            if m is not None and m.quality >= 0.5 * match.quality:
                eager.setdefault(r.child, []).append(
                    (m.position, float(wrap_angle(m.heading - self._heading)), self._pos.copy())
                )
        refine(self, ctx, match)
        if parent is not None:  # (averaging) every stored cue seen 0.25 BU east, and a new cue
            parent.add_cues(parent.types, parent.xy + [0.25, 0.0])
            parent.add_cues(rng.integers(0, 3, 1), rng.uniform(-3.0, 3.0, (1, 2)))

    monkeypatch.setattr(Navigator, "_refinement_samples", capture)
    monkeypatch.setattr(Navigator, "_refine_frame", matched_now_then_learning)
    nav = Navigator(variant)
    for k in range(120):
        nav.step(observe(TYPES, XY, _turning_walk(k), noise, 0.5, 0.01))
    assert lazy and sum(len(v) for v in lazy.values()) >= 6
    assert len(versions) > len(lazy)  # the parents changed during their refinements
    for child, samples in lazy.items():
        assert len(samples) == len(eager.get(child, []))
        for (p_lazy, h_lazy, x_lazy), (p_eager, h_eager, x_eager) in zip(
            samples, eager.get(child, []), strict=True
        ):
            np.testing.assert_array_equal(p_lazy, p_eager)
            assert h_lazy == h_eager
            np.testing.assert_array_equal(x_lazy, x_eager)
