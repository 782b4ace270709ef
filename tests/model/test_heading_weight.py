"""The predicted heading as a prior in the tracking search (``GridModuleParams.heading_weight``):
on a flat ridge of headings the prediction decides, a view that sees its turn still turns."""

import math

import numpy as np
import pytest
from model_synth import observe, scattered_cues

from predinav.model.grid_module import GridModule
from predinav.model.head_direction import HeadDirectionCells
from predinav.model.navigator import Navigator
from predinav.model.params import GridModuleParams, NavigatorParams, ParameterError
from predinav.model.place_cell import PlaceCell
from predinav.self_motion import SelfMotion

HD = HeadDirectionCells()


def _module(weight: float, stored_types, stored_xy) -> GridModule:
    module = GridModule(GridModuleParams(heading_weight=weight))
    module.load(PlaceCell(0, np.asarray(stored_types), np.asarray(stored_xy, float)))
    return module


def _localise(module, types, xy, predicted_deg, predicted_heading=True):
    idx, angles = HD.window(math.radians(predicted_deg), 12.0)
    return module.localise(
        np.asarray(types), np.asarray(xy, float), angles, idx, np.zeros(2), 2,
        predicted_heading=math.radians(predicted_deg) if predicted_heading else None,
    )  # fmt: skip


@pytest.mark.parametrize("predicted_deg", [0.0, 5.0, -7.0])
def test_on_a_flat_ridge_the_predicted_heading_is_taken(predicted_deg):
    # one cue where the agent stands, stored and seen there: every heading scores the same.
    # Without the prior the first head direction cell of the window wins (its edge, 12 degrees
    # off); with it, the predicted one, exactly
    flat = _module(0.0, [0], [[0.0, 0.0]])
    m = _localise(flat, [0], [[0.0, 0.0]], predicted_deg)
    assert math.degrees(m.coarse_heading) == pytest.approx(predicted_deg - 12.0, abs=1e-9)
    prior = _module(1e-3, [0], [[0.0, 0.0]])
    m = _localise(prior, [0], [[0.0, 0.0]], predicted_deg)
    assert math.degrees(m.heading) == pytest.approx(predicted_deg, abs=1e-9)
    np.testing.assert_allclose(m.position, [0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize("turn_deg", [-10.0, 6.5, 10.0])
def test_a_view_that_sees_its_turn_turns_by_it(turn_deg):
    # 120 cues up to 4 BU away: a turn of 10 degrees moves them by up to 0.7 BU, far more than
    # the prior costs; the estimate is the turn to the refinement's step (0.05 degree)
    types, xy = scattered_cues(np.random.default_rng(3), n=120, size=8.0, n_types=3)
    stored = observe(types, xy, (0.0, 0.0, 0.0))
    seen = observe(types, xy, (0.0, 0.0, math.radians(turn_deg)))
    module = _module(GridModuleParams().heading_weight or 5e-4, stored.types, stored.xy)
    m = _localise(module, seen.types, seen.xy, 0.0)
    assert abs(math.degrees(m.heading) - turn_deg) <= 0.05 + 1e-9
    np.testing.assert_allclose(m.position, [0.0, 0.0], atol=0.01 + 1e-9)


def test_without_a_weight_or_a_prediction_the_search_is_unchanged():
    types, xy = scattered_cues(np.random.default_rng(4), n=60, size=6.0, n_types=3)
    stored = observe(types, xy, (0.0, 0.0, 0.0))
    seen = observe(types, xy, (0.1, -0.05, math.radians(4.0)), np.random.default_rng(1), 0.5, 0.01)
    plain = _localise(_module(0.0, stored.types, stored.xy), seen.types, seen.xy, 0.0)
    for module, given in ((_module(0.0, stored.types, stored.xy), True),
                          (_module(1e-3, stored.types, stored.xy), False)):  # fmt: skip
        m = _localise(module, seen.types, seen.xy, 0.0, predicted_heading=given)
        assert m.heading == plain.heading and np.array_equal(m.position, plain.position)
        assert m.score == plain.score


def test_a_negative_weight_is_refused():
    with pytest.raises(ParameterError, match="heading_weight"):
        GridModuleParams(heading_weight=-1e-3)


def _turning_walk(nav, fused: bool):
    """A walk that turns 2 degrees a step through noisy views, with or without an odometer."""
    types, xy = scattered_cues(np.random.default_rng(5), n=400, size=14.0, n_types=3)
    rng = np.random.default_rng(2)
    out = []
    for k in range(60):
        pose = (-2.0 + 0.04 * k, 0.02 * k, math.radians(2.0 * k))
        motion = SelfMotion(0.04, 0.0, math.radians(2.0), 5e-4, 5e-4, 1e-4) if fused and k else None
        est = nav.step(observe(types, xy, pose, rng, 0.5, 0.01), motion=motion)
        out.append((est.position.copy(), est.heading, est.place_cell))
    return out


def test_a_step_with_self_motion_keeps_the_pure_argmax():
    # the fusion weighs the prediction against the view: the view's match must not already
    # lean on the prediction. Fused, the prior changes nothing, bit for bit; vision only, it
    # does change the run (so the comparison can fail)
    def run(weight: float, fused: bool):
        params = NavigatorParams(grid_modules=(GridModuleParams(heading_weight=weight),))
        return _turning_walk(Navigator(params), fused)

    for a, b in zip(run(1e-3, True), run(0.0, True), strict=True):
        assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]
    vision = list(zip(run(1e-3, False), run(0.0, False), strict=True))
    assert any(a[1] != b[1] for a, b in vision)
