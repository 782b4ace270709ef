"""Self-motion fused with vision: dead reckoning, the Kalman weights, the gate, the sensor's
calibration, and the paper's model untouched without a motion. On the synthetic world of
``model_synth``, whose geometry is exact."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from model_synth import observe, scattered_cues

from predinav.context import Context
from predinav.evaluation.global_estimate import GlobalEstimator
from predinav.model.navigator import Event, Navigator
from predinav.model.params import (
    FusionParams,
    MapRelaxationParams,
    NavigatorParams,
    ParameterError,
)
from predinav.self_motion import SelfMotion, SelfMotionError

TYPES, XY = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)


def _arc(n: int) -> np.ndarray:
    """Poses (n, 3) along a wavy path: forward, turning left and right, some sideways drift."""
    t = np.arange(n)
    heading = 0.6 * np.sin(t / 40.0)
    step = 0.05 + 0.02 * np.cos(t / 17.0)
    x = np.concatenate([[0.0], np.cumsum(step[:-1] * np.cos(heading[:-1]))])
    y = np.concatenate([[0.0], np.cumsum(step[:-1] * np.sin(heading[:-1]) + 0.003)])
    return np.stack([x, y, heading], axis=1)


def test_dead_reckoning_on_a_noise_free_motion_reproduces_the_path_exactly():
    poses = _arc(300)
    nav = Navigator()
    nav.step(observe(TYPES, XY, tuple(poses[0])))  # the first place cell, at the start
    traces = []
    for k in range(1, len(poses)):
        est = nav.step(Context.empty(), motion=SelfMotion.between(poses[k - 1], poses[k]))
        assert est.events == (Event.DEAD_RECKONED,)
        assert est.has_estimate
        np.testing.assert_allclose(est.position, poses[k, :2], atol=1e-9)
        assert math.isclose(est.heading, poses[k, 2], abs_tol=1e-12)
        traces.append(np.trace(est.covariance))
    assert np.all(np.diff(traces) >= 0.0), "without a view the uncertainty only grows"


def test_a_gyro_alone_turns_the_estimate_and_the_model_repeats_its_own_movement():
    nav = Navigator()
    nav.step(observe(TYPES, XY, (0.0, 0.0, 0.0)))
    for _ in range(100):
        est = nav.step(Context.empty(), motion=SelfMotion.turn_only(0.01, 1e-4))
    assert math.isclose(est.heading, 1.0, abs_tol=1e-12)
    np.testing.assert_array_equal(est.position, [0.0, 0.0])  # it had not moved yet


def test_the_fused_pose_is_the_weighted_mean_of_the_prediction_and_the_view():
    """One step, agent still, the motion claiming 0.1 BU forward with about the uncertainty of
    the view: the Kalman update of two Gaussians, the prediction's variance being the motion's
    plus what the odometer's unknown scale adds over 0.1 BU."""
    fp = FusionParams()
    nav = Navigator(replace(NavigatorParams(), fusion=fp))
    view = observe(TYPES, XY, (0.0, 0.0, 0.0))
    nav.step(view)
    est = nav.step(view, motion=SelfMotion(0.0, 0.0, 0.0))  # the view's own quality
    q = est.quality
    r = fp.sigma_xy * nav.primary.params.spacing / max(q, fp.min_quality)
    nav = Navigator(replace(NavigatorParams(), fusion=fp))
    nav.step(view)
    est = nav.step(view, motion=SelfMotion(0.1, 0.0, 0.0, sigma_forward=r))
    assert Event.DEAD_RECKONED not in est.events
    assert est.quality == pytest.approx(q, abs=1e-9)
    prior = r * r + (0.1 * fp.scale_prior) ** 2
    assert est.position[0] == pytest.approx(0.1 * r * r / (prior + r * r), abs=1e-3)
    assert 0.04 < est.position[0] < 0.06  # between the two, not either
    assert est.covariance[0, 0] == pytest.approx(prior * r * r / (prior + r * r), rel=1e-6)


def test_the_gate_refuses_a_view_that_contradicts_a_confident_prediction_until_doubt_grows():
    nav = Navigator()
    view = observe(TYPES, XY, (0.0, 0.0, 0.0))
    nav.step(view)
    # the motion claims, very sure of itself, 0.5 BU that the agent never moved
    first = nav.step(view, motion=SelfMotion(0.5, 0.0, 0.0, sigma_forward=1e-4))
    assert first.events == (Event.DEAD_RECKONED,)
    assert first.position[0] == pytest.approx(0.5)
    # then standing still, each step's odometry less sure (0.05 BU): the prediction's
    # uncertainty grows until the view fits within the gate, and is taken again
    refused, est = 1, first
    while Event.DEAD_RECKONED in est.events and refused < 50:
        est = nav.step(view, motion=SelfMotion(0.0, 0.0, 0.0, 0.05, 0.05, 1e-3))
        refused += Event.DEAD_RECKONED in est.events
    # the gate (chi-square, 3 degrees of freedom, 0.999: 16.27) passes 0.5 BU once the variance
    # exceeds 0.25 / 16.27 = 0.0154: at 0.05^2 a step, and a view's at most 0.06^2, not before
    # four steps of doubt
    assert 4 <= refused < 50
    for _ in range(3):
        est = nav.step(view, motion=SelfMotion(0.0, 0.0, 0.0, 0.05, 0.05, 1e-3))
    assert Event.DEAD_RECKONED not in est.events
    assert float(np.hypot(*est.position)) < 0.02


def _walk_east(nav: Navigator, scale: float, steps: int, seed: int = 3):
    """Walk east along y = 0 with a view each step and an odometer off by ``scale``; returns
    (fused errors, dead-reckoned errors) against the truth, both in the world frame."""
    rng = np.random.default_rng(seed)
    xs = -6.0 + 0.05 * np.arange(steps)
    ge = GlobalEstimator(np.array([xs[0], 0.0, 0.0]))
    dead = np.array([xs[0], 0.0, 0.0])
    fused, reckoned = [], []
    for k, x in enumerate(xs):
        view = observe(TYPES, XY, (x, 0.0, 0.0), rng, 0.5, 0.01)
        motion = None
        if k:
            motion = SelfMotion((1.0 + scale) * 0.05, 0.0, 0.0, 5e-4, 5e-4, 1e-4)
            dead = np.array(motion.apply(tuple(dead)))
        est = nav.step(view, motion=motion)
        g = ge(nav.graph, est.place_cell, est.position, est.heading)
        fused.append(float(np.hypot(g[0] - x, g[1])))
        reckoned.append(float(np.hypot(dead[0] - x, dead[1])))
    return np.array(fused), np.array(reckoned)


def test_with_a_scale_error_and_a_view_the_estimate_stays_bounded_while_dead_reckoning_drifts():
    nav = Navigator()
    fused, reckoned = _walk_east(nav, 0.08, 240)
    travelled = 0.05 * np.arange(240)
    np.testing.assert_allclose(reckoned, 0.08 * travelled, atol=1e-9)  # linear, as it must
    assert reckoned[-1] > 0.9
    assert fused.max() < 0.15, fused.max()
    assert fused[-60:].mean() < 0.1 * reckoned[-60:].mean()
    _, scale = nav.sensor_calibration
    assert scale == pytest.approx(0.08, abs=0.02)  # the view calibrated the odometer


def test_without_a_motion_the_run_is_the_papers_bit_for_bit():
    """``motion=None`` leaves the paper's prediction and filter: the same estimates as a plain
    ``step(context)``, whatever the fusion parameters are."""
    params = replace(NavigatorParams(), fusion=FusionParams(sigma_xy=7.0, gate_probability=None))
    a, b = Navigator(), Navigator(params)
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    for x in np.arange(-6.0, 6.0, 0.05):
        ea = a.step(observe(TYPES, XY, (x, 0.1 * np.sin(x), 0.0), rng_a, 0.5, 0.01))
        eb = b.step(observe(TYPES, XY, (x, 0.1 * np.sin(x), 0.0), rng_b, 0.5, 0.01), motion=None)
        assert ea.events == eb.events and ea.place_cell == eb.place_cell
        np.testing.assert_array_equal(ea.position, eb.position)
        assert ea.heading == eb.heading and ea.quality == eb.quality
        assert ea.covariance is None and eb.covariance is None
    assert a.graph.ids == b.graph.ids


def test_a_fused_run_is_the_same_bit_for_bit():
    runs = [_walk_east(Navigator(), 0.03, 120, seed=4) for _ in range(2)]
    np.testing.assert_array_equal(runs[0][0], runs[1][0])


@given(
    st.tuples(*[st.floats(-5, 5)] * 2, st.floats(-4, 4)),
    st.tuples(*[st.floats(-5, 5)] * 2, st.floats(-4, 4)),
)
def test_a_movement_between_two_poses_leads_from_one_to_the_other(before, after):
    x, y, h = SelfMotion.between(before, after).apply(before)
    assert x == pytest.approx(after[0], abs=1e-9) and y == pytest.approx(after[1], abs=1e-9)
    assert math.remainder(h - after[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        (dict(forward=float("nan")), "forward must be finite"),
        (dict(forward=0.1, turn=float("inf")), "turn must be finite"),
        (dict(forward=0.1, sigma_turn=-1.0), "sigma_turn must be >= 0"),
        (dict(forward=None), "measured together"),
        (dict(forward="fast"), "forward must be a number"),
    ],
)
def test_a_malformed_motion_is_refused_in_one_line(kwargs, words):
    with pytest.raises(SelfMotionError, match=words) as err:
        SelfMotion(**kwargs)
    assert "\n" not in str(err.value)


def test_the_step_refuses_a_motion_that_is_not_a_self_motion():
    nav = Navigator()
    with pytest.raises(SelfMotionError, match="motion must be a SelfMotion"):
        nav.step(Context.empty(), motion=(0.1, 0.0, 0.0))


def test_fusion_parameters_are_validated():
    with pytest.raises(ParameterError, match="gate_probability"):
        FusionParams(gate_probability=1.5)
    with pytest.raises(ParameterError, match="sigma_xy"):
        FusionParams(sigma_xy=0.0)
    with pytest.raises(ParameterError, match="scale_prior"):
        FusionParams(scale_prior=-0.1)


def test_an_estimated_gyro_bias_is_learnt_from_the_view_and_kept_in_the_dark():
    """With the bias estimated (``bias_prior_deg`` > 0) and a gyro 0.05 degrees per step off,
    the view calibrates it; then, without a view, the heading drifts far less than the raw gyro
    would make it."""
    bias = np.deg2rad(0.05)
    fp = FusionParams(bias_prior_deg=0.2, bias_walk_deg=1e-4)
    nav = Navigator(replace(NavigatorParams(), fusion=fp))
    rng = np.random.default_rng(6)
    x = -6.0
    for k in range(200):
        motion = SelfMotion(0.05, 0.0, bias, 5e-4, 5e-4, 1e-4) if k else None
        est = nav.step(observe(TYPES, XY, (x, 0.0, 0.0), rng, 0.5, 0.01), motion=motion)
        x += 0.05
    learnt, _ = nav.sensor_calibration
    assert learnt == pytest.approx(bias, rel=0.3)
    h0 = est.heading
    for _ in range(100):
        est = nav.step(Context.empty(), motion=SelfMotion(0.05, 0.0, bias, 5e-4, 5e-4, 1e-4))
    raw = 100 * bias
    assert abs(est.heading - h0) < 0.3 * raw


@given(
    st.tuples(*[st.floats(-3, 3)] * 2, st.floats(-3, 3)),
    st.tuples(*[st.floats(-3, 3)] * 2, st.floats(-3, 3)),
)
def test_a_switch_carries_the_fused_pose_through_the_whole_link(pose, link):
    """The pose moved into a neighbour's frame is the SE(2) relative pose (the pose graph's own
    composition), and its covariance turns with the frame (its volume unchanged)."""
    from predinav.model.posegraph import se2_relative

    nav = Navigator()
    nav._pos, nav._heading = np.array(pose[:2]), float(pose[2])
    nav._vel = np.array([0.05, 0.0])
    cov = np.diag([4e-4, 1e-4, 1e-5, 0.0, 1e-3])
    nav._ekf.cov = cov.copy()
    nav._into_frame(np.array(link))
    expected = se2_relative(np.array(link), np.array(pose))
    np.testing.assert_allclose(nav._pos, expected[:2], atol=1e-9)
    assert math.remainder(nav._heading - expected[2], 2 * math.pi) == pytest.approx(0, abs=1e-9)
    assert float(np.hypot(*nav._vel)) == pytest.approx(0.05)
    assert np.linalg.det(nav._ekf.cov[:3, :3]) == pytest.approx(np.linalg.det(cov[:3, :3]))
    assert nav._ekf.cov[2, 2] == pytest.approx(cov[2, 2])


def test_a_new_place_cell_is_where_the_fused_pose_is_exact():
    """A place cell made at a border cell, or by a loss, defines its frame by the pose: the
    pose's covariance there is zero, then grows again with the motion."""
    nav = Navigator()
    rng = np.random.default_rng(8)
    x, created, after = -6.0, 0, []
    for k in range(120):
        motion = SelfMotion(0.05, 0.0, 0.0, 1e-3, 1e-3, 1e-4) if k else None
        est = nav.step(observe(TYPES, XY, (x, 0.0, 0.0), rng, 0.5, 0.01), motion=motion)
        x += 0.05
        if k and Event.CREATED in est.events:
            created += 1
            np.testing.assert_array_equal(est.covariance, np.zeros((3, 3)))
        elif created and len(after) < created:
            after.append(np.trace(est.covariance))
    assert created >= 2
    assert all(t > 0.0 for t in after)


def test_a_creation_link_adds_the_dead_reckoned_pose_s_covariance_to_the_match_s():
    """With the view weighed out of the filter, the pose a new place cell's frame is placed at
    carries the covariance of straight-line dead reckoning over the N steps since the last
    frame: x N sf^2, heading N st^2, y N sl^2 + d^2 st^2 sum_{m<N} m^2 (each turn error swings
    every later step sideways), y and heading d st^2 N (N - 1) / 2. The link's covariance is
    that plus the grid match's rule at the step's quality (MapRelaxationParams)."""
    # the declared deviations throughout: the motion here is exact, and measured it would be
    # found far better than declared (noise_evidence)
    fp = FusionParams(sigma_xy=1e3, sigma_heading_cells=1e3, scale_prior=0.0, scale_walk=0.0,
                      noise_evidence=None)  # fmt: skip
    rp = MapRelaxationParams(sigma_xy=0.01, sigma_heading_cells=0.05)
    params = replace(NavigatorParams(), fusion=fp, relaxation=rp)
    nav = Navigator(params)
    d, sf, sl, st = 0.05, 2e-3, 1e-3, 1e-3
    x, last_frame, checked = -6.0, None, 0
    for k in range(140):
        motion = SelfMotion(d, 0.0, 0.0, sf, sl, st) if k else None
        est = nav.step(observe(TYPES, XY, (x, 0.0, 0.0)), motion=motion)
        x += d
        if Event.CREATED not in est.events:
            continue
        if last_frame is not None:
            n = k - last_frame
            expected = np.zeros((3, 3))
            expected[0, 0] = n * sf**2
            expected[1, 1] = n * sl**2 + d * d * st**2 * sum(m * m for m in range(1, n))
            expected[2, 2] = n * st**2
            expected[1, 2] = expected[2, 1] = d * st**2 * n * (n - 1) / 2
            q = est.quality
            sxy = rp.sigma_xy * nav.primary.params.spacing / q
            sh = math.radians(rp.sigma_heading_cells * 360.0 / nav.head_direction.params.n_cells)
            expected += np.diag([sxy**2, sxy**2, (sh / q) ** 2])
            info = nav.graph.edge(est.previous_place_cell, est.linked).information
            np.testing.assert_allclose(np.linalg.inv(info), expected, rtol=1e-3, atol=1e-12)
            checked += 1
        last_frame = k
    assert checked >= 2


def test_without_self_motion_a_creation_link_keeps_the_grid_matchs_information():
    """The paper's step keeps no uncertainty: a creation link is weighed by the rule of
    MapRelaxationParams at the quality of the match it was made with, as before fusion."""
    nav = Navigator()
    rp = nav.params.relaxation
    x, checked = -6.0, 0
    for _ in range(140):
        est = nav.step(observe(TYPES, XY, (x, 0.0, 0.0)))
        x += 0.05
        if Event.CREATED not in est.events or est.previous_place_cell is None:
            continue
        q = max(est.quality, rp.min_quality)
        sxy = rp.sigma_xy * nav.primary.params.spacing / q
        sh = math.radians(rp.sigma_heading_cells * 360.0 / nav.head_direction.params.n_cells) / q
        info = nav.graph.edge(est.previous_place_cell, est.linked).information
        np.testing.assert_allclose(info, np.diag([sxy**-2, sxy**-2, sh**-2]), rtol=1e-12)
        checked += 1
    assert checked >= 2


def test_a_view_the_gate_refuses_is_not_taken_for_being_lost():
    """With relocalisation on, views that do not fit a confident prediction leave the model
    dead-reckoning, not lost: it trusts its self-motion until the view fits again."""
    from predinav.model.params import RelocalisationParams

    relocalisation = RelocalisationParams(enabled=True, with_self_motion=True)
    nav = Navigator(replace(NavigatorParams(), relocalisation=relocalisation))
    rng = np.random.default_rng(4)
    still = SelfMotion(0.0, 0.0, 0.0, 1e-4, 1e-4, 1e-5)
    for k in range(40):  # standing still, seen well: the recent quality is known
        nav.step(observe(TYPES, XY, (0.0, 0.0, 0.0), rng, 0.5, 0.01), motion=still if k else None)
    view = observe(TYPES, XY, (0.0, 0.0, 0.0), rng, 0.5, 0.01)
    events = [nav.step(view, motion=SelfMotion(0.5, 0.0, 0.0, sigma_forward=1e-4)).events]
    for _ in range(6):
        view = observe(TYPES, XY, (0.0, 0.0, 0.0), rng, 0.5, 0.01)
        events.append(nav.step(view, motion=still).events)
    assert all(e == (Event.DEAD_RECKONED,) for e in events), events
    assert not nav.lost


def _carried_off_with_the_wheels(with_self_motion: bool) -> list[tuple]:
    """Seen well while standing with the wheels' measurement, then carried to another world
    (its cues, same place) with the wheels still saying "standing": each step's events."""
    from predinav.model.params import RelocalisationParams

    relocalisation = RelocalisationParams(with_self_motion=with_self_motion)
    nav = Navigator(replace(NavigatorParams(), relocalisation=relocalisation))
    rng = np.random.default_rng(4)
    still = SelfMotion(0.0, 0.0, 0.0, 0.01, 0.01, 0.01)
    for k in range(40):
        nav.step(observe(TYPES, XY, (0.0, 0.0, 0.0), rng, 0.5, 0.01), motion=still if k else None)
    other_types, other_xy = scattered_cues(np.random.default_rng(99), n=200, size=8.0)
    return [
        nav.step(observe(other_types, other_xy, (0.0, 0.0, 0.0), rng, 0.5, 0.01), motion=still)
        .events
        for _ in range(60)
    ]


def test_lost_and_found_runs_with_a_self_motion_only_when_asked():
    """By default a step given a self-motion never makes the model lost (the filter's gate
    dead-reckons instead); with ``with_self_motion`` the same steps do."""
    from predinav.model.params import RelocalisationParams

    assert RelocalisationParams().with_self_motion is False
    assert not any(Event.LOST in e for e in _carried_off_with_the_wheels(False))
    assert any(Event.LOST in e for e in _carried_off_with_the_wheels(True))


def test_with_a_gyro_alone_the_repeated_movement_turns_with_the_agent_in_the_dark():
    """Seen walking east at 0.05 BU a step, then in the dark along an arc turning 3 degrees a
    step at the same speed: the gyro's turns bend the repeated movement along the arc."""
    nav = Navigator()
    rng = np.random.default_rng(12)
    x = -6.0
    for k in range(40):
        nav.step(observe(TYPES, XY, (x, 0.0, 0.0), rng, 0.5, 0.01),
                 motion=SelfMotion.turn_only(0.0, 1e-4) if k else None)  # fmt: skip
        x += 0.05
    start = -nav.place_cell_position(0)  # the agent in the first place cell's frame
    turn = np.deg2rad(3.0)
    heading, pos = 0.0, np.zeros(2)
    truth = []
    for _ in range(30):
        heading += turn
        pos = pos + 0.05 * np.array([np.cos(heading), np.sin(heading)])
        truth.append(pos.copy())
        est = nav.step(Context.empty(), motion=SelfMotion.turn_only(turn, 1e-4))
    got = -nav.place_cell_position(0) - start
    assert est.events == (Event.DEAD_RECKONED,)
    assert float(np.hypot(*(got - truth[-1]))) < 0.1, (got, truth[-1])
    straight = np.array([30 * 0.05, 0.0])
    assert float(np.hypot(*(straight - truth[-1]))) > 0.5  # what not turning would give


def test_the_filter_alone_weighs_by_the_two_covariances_and_gates_at_the_chi_square_quantile():
    """SelfMotionFilter without the Navigator: with independent axes, the correction is the
    innovation times P / (P + R) on each axis (analytic), the posterior variance P R / (P + R),
    and the gate passes exactly the innovations within the 3-dof chi-square quantile."""
    from scipy.stats import chi2

    from predinav.model.fusion import SelfMotionFilter
    from predinav.model.params import FusionParams

    f = SelfMotionFilter(FusionParams(), spacing=0.3, n_heading_cells=360)
    p, r = np.array([4e-4, 1e-4, 2e-5]), np.array([1e-4, 1e-4, 1e-5])
    f.cov = np.zeros((5, 5))
    f.cov[:3, :3] = np.diag(p)
    f.cov[3:, 3:] = f.sensor_cov
    innovation = np.array([0.02, -0.01, 0.003])
    correction = f.update(innovation, np.diag(r))
    np.testing.assert_allclose(correction, innovation * p / (p + r), rtol=1e-12)
    np.testing.assert_allclose(np.diag(f.cov)[:3], p * r / (p + r), rtol=1e-12)
    assert f.sensor.tolist() == [0.0, 0.0]  # uncorrelated with the pose: nothing learnt

    s = np.diag(p + r)
    limit = chi2.ppf(0.999, 3)
    f.cov[:3, :3] = np.diag(p)
    direction = np.array([1.0, 2.0, -0.5])
    unit = direction / np.sqrt(direction @ np.linalg.solve(s, direction))  # Mahalanobis 1
    assert f.gate(unit * np.sqrt(limit) * 0.999, np.diag(r))
    assert not f.gate(unit * np.sqrt(limit) * 1.001, np.diag(r))
    f.forget()
    assert f.gate(unit * 1e6, np.diag(r))  # no covariance kept: nothing to gate against


# --- the sensor noise measured from the data (FusionParams.noise_evidence) ---------------------


def _filter_run(seed, n, view_sd, motion_sd, motion_declared, quality=0.5, params=None):
    """SelfMotionFilter alone along a gently turning path: each step a measured motion with
    white errors ``motion_sd`` (forward, lateral BU, turn rad) declared as ``motion_declared``,
    then a view of the true pose with white errors ``view_sd`` (x and y BU, heading rad),
    declared by the rule at ``quality``. Returns the filter."""
    from predinav.model.fusion import SelfMotionFilter

    rng = np.random.default_rng(seed)
    f = SelfMotionFilter(params or FusionParams(), spacing=0.3, n_heading_cells=360)
    truth, est = np.zeros(3), np.zeros(3)
    f.reset(quality)
    for k in range(n):
        fwd, turn = 0.05, 0.02 * math.sin(k / 30.0)
        truth = truth + [fwd * math.cos(truth[2]), fwd * math.sin(truth[2]), turn]
        noise = rng.normal(0.0, motion_sd)
        motion = SelfMotion(fwd + noise[0], noise[1], turn + noise[2], *motion_declared)
        pos, head = f.predict(est[:2], est[2], np.zeros(2), motion, quality)
        view = truth + rng.normal(0.0, [view_sd[0], view_sd[0], view_sd[1]])
        innovation = np.array([*(view[:2] - pos), math.remainder(view[2] - head, 2 * math.pi)])
        correction = f.update(innovation, f.match_covariance(quality))
        est = np.array([*(pos + correction[:2]), head + correction[2]])
    return f


_Q = 0.5
_RULE = (0.1 * 0.3 / _Q, math.radians(0.15) / _Q)  # the rule's deviations at quality 0.5
_MOTION = (0.02, 0.02, math.radians(0.5))


@pytest.mark.parametrize("seed", range(3))
def test_declared_deviations_that_are_right_are_kept(seed):
    f = _filter_run(seed, 3000, _RULE, _MOTION, _MOTION)
    view, motion = f.noise_scales()
    assert view.tolist() == [1.0, 1.0, 1.0] and motion.tolist() == [1.0, 1.0, 1.0]


@pytest.mark.parametrize("seed", range(3))
def test_a_view_noisier_and_an_odometer_better_than_declared_are_measured(seed):
    # the view's errors twice the rule's (variance x 4), the odometry's a quarter of what it
    # declares (variance / 16)
    f = _filter_run(seed, 4000, (2 * _RULE[0], 2 * _RULE[1]), _MOTION,
                    tuple(4 * s for s in _MOTION))  # fmt: skip
    view, motion = f.noise_scales()
    np.testing.assert_allclose(view, 4.0, rtol=0.15)
    np.testing.assert_allclose(motion[2], 1 / 16, rtol=0.25)  # the turn's: well measured
    # the translation's is small beside the view's, so only known to be well below 1
    assert 0.01 <= motion[0] < 0.25 and motion[0] == motion[1], motion
    # the filter then declares the view as measured
    np.testing.assert_allclose(
        np.diag(f.match_covariance(_Q)), view * np.array([_RULE[0] ** 2] * 2 + [_RULE[1] ** 2])
    )


def test_a_view_better_than_its_rule_leaves_the_rule():
    # the rule also covers errors a place cell's context shares with its matches, which the
    # differences cannot see: it is only ever raised
    f = _filter_run(0, 3000, (_RULE[0] / 3, _RULE[1] / 3), _MOTION, _MOTION)
    assert f.noise_scales()[0].tolist() == [1.0, 1.0, 1.0]


def test_without_noise_evidence_the_declared_deviations_stay():
    params = FusionParams(noise_evidence=None)
    f = _filter_run(0, 2000, (2 * _RULE[0], 2 * _RULE[1]), _MOTION,
                    tuple(4 * s for s in _MOTION), params=params)  # fmt: skip
    assert f.noise[-1] == 1998  # measured all the same
    assert f.noise_scales()[0].tolist() == [1.0, 1.0, 1.0]
    assert f.noise_scales()[1].tolist() == [1.0, 1.0, 1.0]


def test_differences_are_taken_only_between_consecutive_views_in_one_frame():
    from predinav.model.fusion import SelfMotionFilter

    f = SelfMotionFilter(FusionParams(), spacing=0.3, n_heading_cells=360)
    f.reset(0.5)
    motion = SelfMotion(0.05, 0.0, 0.0, 0.01, 0.01, 0.01)
    r = f.match_covariance(0.5)

    def fused():
        f.predict(np.zeros(2), 0.0, np.zeros(2), motion, 0.5)
        f.update(np.array([0.001, 0.0, 0.0]), r)

    for _ in range(5):
        fused()
    assert f.noise[-1] == 3  # five views: four differences, three consecutive pairs of them
    f.frame_defined()  # a new place cell: a new chain
    fused(), fused()
    assert f.noise[-1] == 3
    fused()
    assert f.noise[-1] == 4
    f.predict(np.zeros(2), 0.0, np.zeros(2), motion, 0.5)  # dead-reckoned: no view
    fused(), fused()
    assert f.noise[-1] == 4
    f.rotate(np.eye(2))  # into a neighbour's frame
    fused(), fused()
    assert f.noise[-1] == 4


def test_the_measured_noise_goes_on_from_a_saved_state_as_if_never_interrupted():
    from predinav.model.fusion import FilterState, SelfMotionFilter

    def steps(f, seed, n):
        rng = np.random.default_rng(seed)
        for _ in range(n):
            m = SelfMotion(0.05 + rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01),
                           0.01, 0.01, 0.01)  # fmt: skip
            f.predict(np.zeros(2), 0.0, np.zeros(2), m, 0.5)
            f.update(rng.normal(0, 0.01, 3), f.match_covariance(0.5))

    one = SelfMotionFilter(FusionParams(), 0.3, 360)
    one.reset(0.5)
    steps(one, 1, 40)
    state = one.state
    assert len(state.noise) == 11 and len(state.chain) == 9 and state.calibrated
    two = SelfMotionFilter(FusionParams(), 0.3, 360)
    two.set_state(FilterState(state.covariance, state.sensor, state.sensor_covariance,
                              tuple(state.noise), tuple(state.chain)))  # fmt: skip
    steps(one, 2, 60)
    steps(two, 2, 60)
    assert one.noise.tobytes() == two.noise.tobytes()
    assert one.cov.tobytes() == two.cov.tobytes()
    with pytest.raises(Exception, match="chain must be 0 or 6 or 9 finite numbers"):
        FilterState(None, (0.0, 0.0), np.zeros((2, 2)), (), (1.0, 2.0))


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), "3"])
def test_noise_evidence_is_validated(value):
    with pytest.raises(ParameterError, match="noise_evidence"):
        FusionParams(noise_evidence=value)
    with pytest.raises(ParameterError, match="noise_min_steps"):
        FusionParams(noise_min_steps=1)
