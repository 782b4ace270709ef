"""Agent motion, the route follower, the eye's noise and the simulation's determinism."""

import math
from dataclasses import replace

import numpy as np
import pytest

from predinav.errors import PredinavError
from predinav.perception.depth import decode_depth, encode_depth
from predinav.sim import (
    Agent,
    Eye,
    Pose,
    RouteFollower,
    Simulation,
    VisionParams,
    World,
    load_scenario,
    wrap_angle,
)


def box() -> World:
    g = np.ones((6, 10), np.int8)
    g[1:5, 1:9] = 0  # interior [1, 9] x [1, 5]
    return World(g)


def test_pose_wraps_and_converts_frames():
    p = Pose(2.0, 3.0, -math.pi / 2)
    assert p.heading == pytest.approx(1.5 * math.pi)
    assert Pose(0, 0, 4 * math.pi).heading == 0.0
    ego = p.to_ego(np.array([[2.0, 1.0], [3.0, 3.0]]))  # 2 BU south = ahead; 1 BU east = left
    np.testing.assert_allclose(ego, [[2.0, 0.0], [0.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(p.to_world(ego), [[2.0, 1.0], [3.0, 3.0]], atol=1e-12)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    with pytest.raises(PredinavError, match="finite"):
        Pose(math.nan, 0.0, 0.0)


def test_commands_are_clipped_to_speed_and_turn_rate():
    a = Agent(box(), Pose(3.0, 3.0, 0.0), speed=0.05, turn_rate=math.radians(5), radius=0.2)
    r = a.forward(1.0)
    assert r.distance == pytest.approx(0.05) and not r.blocked
    assert a.pose.x == pytest.approx(3.05) and a.pose.y == 3.0
    r = a.turn(1.0)
    assert r.turned == pytest.approx(math.radians(5)) and a.pose.x == pytest.approx(3.05)
    r = a.turn(-1.0)
    assert r.turned == pytest.approx(-math.radians(5)) and a.pose.heading == pytest.approx(0.0)
    r = a.forward(-1.0)  # backwards too
    assert r.distance == pytest.approx(-0.05) and a.pose.x == pytest.approx(3.0)


def test_a_move_stops_at_contact_and_reports_it():
    a = Agent(box(), Pose(8.5, 3.0, 0.0), speed=0.5, turn_rate=0.1, radius=0.2)
    r = a.forward(0.5)
    assert r.blocked and r.distance == pytest.approx(0.3, abs=1e-9)
    assert a.pose.x == pytest.approx(8.8, abs=1e-9)  # the disc touches the wall at x = 9
    r = a.forward(0.5)
    assert r.blocked and r.distance == pytest.approx(0.0, abs=1e-9)
    # at an angle, the contact is where the disc first touches
    b = Agent(box(), Pose(8.0, 3.0, math.radians(30)), speed=2.0, turn_rate=0.1, radius=0.2)
    r = b.forward(2.0)
    assert r.blocked and r.distance == pytest.approx(0.8 / math.cos(math.radians(30)), abs=1e-9)


def test_agent_refuses_a_start_in_a_block():
    with pytest.raises(PredinavError, match="overlaps a block"):
        Agent(box(), Pose(1.1, 3.0, 0.0), 0.05, 0.1, 0.2)


def test_route_follower_turns_in_place_then_moves():
    a = Agent(box(), Pose(2.0, 2.0, 0.0), speed=0.05, turn_rate=math.radians(5), radius=0.2)
    f = RouteFollower(np.array([[2.0, 4.0], [7.0, 4.0]]), 0.05, math.radians(5))
    kinds = []
    for _ in range(10000):
        cmd = f.next_command(a.pose)
        if cmd is None:
            break
        kind, value = cmd
        if kind == "turn":
            assert abs(value) <= math.radians(5) + 1e-12
            before = (a.pose.x, a.pose.y)
            a.apply(cmd)
            assert (a.pose.x, a.pose.y) == before
        else:
            assert 0 < value <= 0.05 + 1e-12
            a.apply(cmd)
        if not kinds or kinds[-1] != kind:
            kinds.append(kind)
    assert f.done and f.next_command(a.pose) is None
    assert kinds == ["turn", "forward", "turn", "forward"]  # 90 deg left, 2 BU, 90 right, 5 BU
    assert a.pose.x == pytest.approx(7.0, abs=1e-6) and a.pose.y == pytest.approx(4.0, abs=1e-6)


def run(sim: Simulation, steps: int):
    follower = sim.route_follower()
    out = []
    for _ in range(steps):
        sim.apply(follower.next_command(sim.true_pose))
        obs = sim.observe()
        out.append((obs.context.types.copy(), obs.context.xy.copy(), obs.polar_depth.copy()))
    return out


def test_same_seed_same_run_bit_for_bit():
    s = load_scenario("loop")
    a = run(Simulation(s, seed=7), 60)
    b = run(Simulation(s, seed=7), 60)
    for (ta, xa, da), (tb, xb, db) in zip(a, b, strict=True):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(da, db)
    c = run(Simulation(s, seed=8), 60)
    assert any(not np.array_equal(xa, xc) for (_, xa, _), (_, xc, _) in zip(a, c, strict=True))


def test_noise_is_on_by_default_and_zero_noise_leaves_only_quantisation():
    v = VisionParams()
    assert v.angle_noise_deg == 0.5 and v.depth_noise == 0.01 and v.ray_count == 180
    s = load_scenario("loop")
    rng = np.random.default_rng(0)
    obs = Eye(v).observe(s.world, s.start, rng)
    assert not np.allclose(obs.context.xy, obs.exact_context.xy, atol=1e-6)
    np.testing.assert_array_equal(obs.context.types, obs.exact_context.types)
    quiet = replace(v, angle_noise_deg=0.0, depth_noise=0.0)
    obs = Eye(quiet).observe(s.world, s.start, rng)
    b0, d0 = obs.exact_context.polar()
    b1, d1 = obs.context.polar()
    np.testing.assert_allclose(b1, b0, atol=1e-12)
    # the depth error is at most half a quantisation step, read in distance
    v0 = np.tanh(d0 / v.depth_scale)
    half_step = 0.5 / v.depth_levels
    hi = v.depth_scale * np.arctanh(np.minimum(v0 + half_step, 1 - 1e-12))
    lo = v.depth_scale * np.arctanh(np.maximum(v0 - half_step, 0.0))
    assert np.all(d1 <= hi + 1e-9) and np.all(d1 >= lo - 1e-9)


def test_noise_has_the_stated_spread():
    s = load_scenario("arena")
    v = replace(VisionParams(), angle_noise_deg=2.0, depth_noise=0.05, depth_levels=1 << 20)
    eye, rng = Eye(v), np.random.default_rng(1)
    db, dd = [], []
    for _ in range(40):
        obs = eye.observe(s.world, s.start, rng)
        b0, d0 = obs.exact_context.polar()
        b1, d1 = obs.context.polar()
        db.append(np.angle(np.exp(1j * (b1 - b0))))
        dd.append(d1 / d0 - 1.0)
    db, dd = np.concatenate(db), np.concatenate(dd)
    assert np.std(db) == pytest.approx(math.radians(2.0), rel=0.1)
    assert np.std(dd) == pytest.approx(0.05, rel=0.1)


def test_depth_encoding_round_trip():
    d = np.array([0.0, 0.5, 3.0, 10.0, 20.0, 35.0, np.inf])
    q = encode_depth(d, 10.0, 256)
    assert q[-1] == 1.0 and np.all((q[:-1] > 0) & (q[:-1] < 1))
    back = decode_depth(q, 10.0)
    assert np.isinf(back[-1])
    step = 10.0 * (1 - np.tanh(d[:-1] / 10.0) ** 2) ** -1 / 256  # distance per level
    assert np.all(np.abs(back[:-1] - d[:-1]) <= step)


def test_vision_params_are_validated():
    with pytest.raises(PredinavError, match="fov_deg"):
        VisionParams(fov_deg=0)
    with pytest.raises(PredinavError, match="angle_noise_deg"):
        VisionParams(angle_noise_deg=-1)
    with pytest.raises(PredinavError, match="depth_levels"):
        VisionParams(depth_levels=1)
    v = VisionParams(fov_deg=90)
    assert v.ray_count == 90
    assert v.angles[0] == pytest.approx(-math.radians(44.5)) and np.all(np.diff(v.angles) > 0)
