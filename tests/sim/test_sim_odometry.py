"""The simulated self-motion sensor and the blind span: exact when noise-free, the scale error
exactly, a seeded bias walk of the stated size, views untouched by the odometry, and exactly the
blind views emptied."""

import math

import numpy as np
import pytest

from predinav.self_motion import SelfMotion
from predinav.sim import (
    BlindSpan,
    BlindSpanError,
    Odometry,
    OdometryError,
    OdometryParams,
    Pose,
    RouteFollower,
    Simulation,
    load_scenario,
)
from predinav.sim.odometry import odometry_seed


def _random_pose_pairs(n: int, seed: int = 1) -> list[tuple[Pose, Pose]]:
    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(n):
        x, y, h = rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-4, 4)
        dx, dy, dh = rng.normal(0, 0.05, 2).tolist() + [rng.normal(0, 0.1)]
        pairs.append((Pose(x, y, h), Pose(x + dx, y + dy, h + dh)))
    return pairs


def test_noise_free_odometry_gives_the_exact_movement():
    odo = Odometry(OdometryParams.exact(), seed=3)
    # one analytic case: heading north, 0.1 BU north then 0.02 west, a 10 degree left turn
    m = odo.measure(Pose(1.0, 2.0, math.pi / 2), Pose(0.98, 2.1, math.pi / 2 + math.radians(10)))
    assert m.forward == pytest.approx(0.1, abs=1e-12)
    assert m.lateral == pytest.approx(0.02, abs=1e-12)
    assert m.turn == pytest.approx(math.radians(10), abs=1e-12)
    for before, after in _random_pose_pairs(200):
        m = odo.measure(before, after)
        exact = SelfMotion.between(
            (before.x, before.y, before.heading), (after.x, after.y, after.heading)
        )
        assert (m.forward, m.lateral, m.turn) == (exact.forward, exact.lateral, exact.turn)
        assert m.sigma_forward == m.sigma_lateral == m.sigma_turn == 0.0
        # dead reckoning by the measurement lands on the true pose
        x, y, h = m.apply((before.x, before.y, before.heading))
        assert (x, y) == pytest.approx((after.x, after.y), abs=1e-12)
        assert math.remainder(h - after.heading, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("scale", [0.02, -0.1, 0.3])
def test_the_scale_error_multiplies_the_translation_exactly(scale):
    odo = Odometry(OdometryParams(**{**OdometryParams.exact().to_dict(), "scale_error": scale}))
    for before, after in _random_pose_pairs(50, seed=2):
        m = odo.measure(before, after)
        exact = SelfMotion.between(
            (before.x, before.y, before.heading), (after.x, after.y, after.heading)
        )
        assert m.forward == (1.0 + scale) * exact.forward
        assert m.lateral == (1.0 + scale) * exact.lateral
        assert m.turn == exact.turn  # the scale error is the wheels', not the gyro's


def test_the_reported_deviations_are_the_nominal_per_step_noise():
    p = OdometryParams()
    odo = Odometry(p, seed=0)
    before, after = Pose(0, 0, 0), Pose(0.05, 0.0, math.radians(5))
    m = odo.measure(before, after)
    assert m.sigma_forward == pytest.approx(p.forward_noise * 0.05 + p.forward_floor)
    assert m.sigma_lateral == m.sigma_forward
    assert m.sigma_turn == pytest.approx(
        p.turn_noise * math.radians(5) + math.radians(p.turn_floor_deg)
    )


def test_the_imu_measures_the_turn_only():
    odo = Odometry(OdometryParams.exact("imu"), seed=0)
    m = odo.measure(Pose(0, 0, 0.3), Pose(0.05, 0.01, 0.4))
    assert m.forward is None and m.lateral is None and not m.translation_measured
    assert m.turn == pytest.approx(0.1, abs=1e-12)
    imu = OdometryParams(kind="imu")
    assert imu == OdometryParams.defaults("imu") and not imu.measures_translation
    assert imu.bias_walk_deg > OdometryParams().bias_walk_deg  # a phone's gyro wanders more


def _walk_only(walk_deg: float, kind: str = "wheel") -> OdometryParams:
    return OdometryParams(**{**OdometryParams.exact(kind).to_dict(), "bias_walk_deg": walk_deg})


def test_the_bias_walk_is_seeded_bit_for_bit_and_has_the_stated_size():
    p = _walk_only(1e-3)
    still = (Pose(1, 1, 0.5), Pose(1, 1, 0.5))
    a = [Odometry(p, seed=7).measure(*still).turn for _ in range(1)]
    runs = []
    for seed in (7, 7, 8):
        odo = Odometry(p, seed=seed)
        runs.append(np.array([odo.measure(*still).turn for _ in range(20_000)]))
    assert runs[0].tobytes() == runs[1].tobytes()
    assert runs[0][0] == a[0]
    assert not np.array_equal(runs[0], runs[2])
    # standing still, the measured turn is the bias alone: a random walk whose increments have
    # the stated deviation (20,000 samples: within 3 %)
    steps = np.diff(runs[0])
    assert np.std(steps) == pytest.approx(math.radians(1e-3), rel=0.03)
    assert abs(np.mean(steps)) < 4 * math.radians(1e-3) / math.sqrt(steps.size)


def test_the_initial_bias_is_drawn_with_the_stated_deviation():
    p = OdometryParams(**{**OdometryParams.exact().to_dict(), "bias_initial_deg": 0.01})
    biases = np.array([Odometry(p, seed=s).bias for s in range(4000)])
    assert np.std(biases) == pytest.approx(math.radians(0.01), rel=0.05)


def test_the_per_step_noise_has_the_stated_deviation():
    p = OdometryParams(**{**OdometryParams.exact().to_dict(), "forward_noise": 0.1,
                          "forward_floor": 0.001, "turn_floor_deg": 0.5})  # fmt: skip
    odo = Odometry(p, seed=0)
    before, after = Pose(0, 0, 0), Pose(0.05, 0, 0)
    ms = [odo.measure(before, after) for _ in range(10_000)]
    fwd = np.array([m.forward for m in ms])
    assert np.std(fwd) == pytest.approx(0.1 * 0.05 + 0.001, rel=0.03)
    assert np.mean(fwd) == pytest.approx(0.05, abs=4 * 0.006 / 100)
    turn = np.array([m.turn for m in ms])
    assert np.std(turn) == pytest.approx(math.radians(0.5), rel=0.03)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"kind": "laser"}, "kind"),
        ({"scale_error": 0.5}, "scale_error"),
        ({"turn_noise": -0.1}, "turn_noise"),
        ({"bias_walk_deg": math.inf}, "bias_walk_deg"),
        ({"forward_floor": "1"}, "forward_floor"),
    ],
)
def test_bad_odometry_parameters_are_refused_in_one_line(fields, match):
    with pytest.raises(OdometryError, match=match) as info:
        OdometryParams(**fields)
    assert "\n" not in str(info.value)


def test_the_odometry_stream_is_the_same_whichever_way_the_seed_is_given():
    from_int = odometry_seed(5)
    from_seq = odometry_seed(np.random.SeedSequence(5))
    from_rng = odometry_seed(np.random.default_rng(5))
    draws = [np.random.default_rng(s).random(4).tolist() for s in (from_int, from_seq, from_rng)]
    assert draws[0] == draws[1] == draws[2]
    assert draws[0] != np.random.default_rng(5).random(4).tolist()  # not the vision stream


def _run_views(sim: Simulation, n: int) -> list:
    follower = RouteFollower(sim.scenario.waypoints, sim.scenario.speed, sim.scenario.turn_rate)
    out = [sim.observe()]
    for _ in range(n - 1):
        cmd = follower.next_command(sim.true_pose)
        if cmd is None:
            break
        sim.apply(cmd)
        out.append(sim.observe())
    return out


def _same_context(a, b) -> bool:
    return a.types.tobytes() == b.types.tobytes() and a.xy.tobytes() == b.xy.tobytes()


def test_views_are_bit_identical_with_and_without_odometry():
    scenario = load_scenario("loop")
    plain = _run_views(Simulation(scenario, seed=4), 300)
    with_odo = _run_views(Simulation(scenario, seed=4, odometry=OdometryParams()), 300)
    assert len(plain) == len(with_odo) == 300
    assert all(o.motion is None for o in plain)
    assert with_odo[0].motion is None and all(o.motion is not None for o in with_odo[1:])
    for a, b in zip(plain, with_odo, strict=True):
        assert _same_context(a.context, b.context)
        assert a.polar_depth.tobytes() == b.polar_depth.tobytes()


def test_the_motion_is_the_movement_since_the_previous_view():
    scenario = load_scenario("loop")
    sim = Simulation(scenario, seed=0, odometry=OdometryParams.exact())
    follower = sim.route_follower()
    before = sim.true_pose
    sim.observe()
    for _ in range(60):
        sim.apply(follower.next_command(sim.true_pose))
    m = sim.observe().motion
    after = sim.true_pose
    exact = SelfMotion.between(
        (before.x, before.y, before.heading), (after.x, after.y, after.heading)
    )
    assert (m.forward, m.lateral, m.turn) == (exact.forward, exact.lateral, exact.turn)
    # a kidnapping is not a movement the wheels feel
    sim.teleport(Pose(20.0, 3.0, 0.0))
    sim.apply(("forward", 0.05))
    m = sim.observe().motion
    assert m.forward == pytest.approx(0.05, abs=1e-12) and m.turn == 0.0


def test_the_blind_span_empties_exactly_those_views():
    scenario = load_scenario("loop")
    span = BlindSpan(start=50, steps=20)
    plain = _run_views(Simulation(scenario, seed=2), 120)
    blind = _run_views(Simulation(scenario, seed=2, blind=span), 120)
    empty = [k for k, o in enumerate(blind) if o.context.is_empty]
    assert empty == list(range(50, 70))
    assert all(not o.context.is_empty for o in plain)
    for k, (a, b) in enumerate(zip(plain, blind, strict=True)):
        if k in span:
            assert np.all(b.polar_depth == 1.0)  # nothing seen
            assert _same_context(a.exact_context, b.exact_context)  # the truth is still there
        else:  # the views after the span are the ones without blindness
            assert _same_context(a.context, b.context)


@pytest.mark.parametrize(("start", "steps"), [(0, 5), (-3, 5), (10, 0), (10, -1), (1.5, 3)])
def test_bad_blind_spans_are_refused_in_one_line(start, steps):
    with pytest.raises(BlindSpanError) as info:
        BlindSpan(start, steps)
    assert "\n" not in str(info.value)
