"""Bounded runs and fast, exact scenario validation: the step cap of route following, the route
length check, the exact leg check against a dense-sampling reference, and the scenario loader's
limits (numbers too large, deep nesting, long names)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from predinav.errors import ScenarioError, StepCapError
from predinav.sim import Simulation, World, load_scenario, route_step_cap, route_steps
from predinav.sim.agent import STEP_CAP_FACTOR, STEP_CAP_MARGIN, Pose, RouteFollower
from predinav.sim.scenario import MAX_NAME_LENGTH, MAX_ROUTE_STEPS, load_scenario_file

BOX = """
#######
#.....#
#.....#
#.....#
#######
"""


def _toml(
    tmp_path,
    agent: str = "start = [1.5, 1.5, 0.0]",
    route: str = "[[4.5, 1.5]]",
    name: str = '"box"',
    layout: str = BOX,
    extra: str = "",
):
    path = tmp_path / "s.toml"
    path.write_text(
        f'name = {name}\n{extra}[world]\nlayout = """{layout}"""\n[agent]\n{agent}\n'
        f"[route]\nwaypoints = {route}\n",
        encoding="utf-8",
    )
    return path


def _drive(sim: Simulation) -> int:
    follower = sim.route_follower()
    n = 0
    while (command := follower.next_command(sim.true_pose)) is not None:
        sim.apply(command)
        n += 1
    return n


@pytest.mark.parametrize("name", ["loop", "corridor", "redundant", "arena"])
def test_route_steps_is_what_the_follower_takes(name):
    scenario = load_scenario(name)
    sim = Simulation(scenario)
    need = route_steps(scenario.start, scenario.waypoints, scenario.speed, scenario.turn_rate)
    assert sim.step_cap() == int(STEP_CAP_FACTOR * need + STEP_CAP_MARGIN)
    assert _drive(sim) == need


def test_route_steps_by_hand():
    # 90 degrees at 10 deg/step: 9 turns; 1 BU at 0.3 BU/step: 4 moves; then 180 degrees: 18
    start = Pose(0.0, 0.0, 0.0)
    wp = np.array([[0.0, 1.0], [0.0, 0.0]])
    assert route_steps(start, wp, 0.3, math.radians(10.0)) == 9 + 4 + 18 + 4
    assert route_step_cap(start, wp, 0.3, math.radians(10.0)) == 2 * 35 + 1000


def test_a_stuck_agent_hits_the_step_cap(tmp_path):
    """The world changes under the route (a block on it): the follower's forward commands are
    stopped at contact for ever; the cap ends the run with a clear message."""
    scenario = load_scenario_file(_toml(tmp_path))
    blocked = World(np.array(scenario.world.grid).copy())
    grid = np.array(blocked.grid)
    grid[1, 3] = 1  # a block across the corridor, between the start and the waypoint
    from dataclasses import replace

    sim = Simulation(replace(scenario, world=World(grid)))
    cap = sim.step_cap()
    with pytest.raises(StepCapError, match=r"more than \d+ commands.*stuck"):
        _drive(sim)
    assert sim.steps == cap


def test_a_follower_without_a_cap_is_unbounded():
    follower = RouteFollower(np.array([[10.0, 0.0]]), 0.1, 0.1)
    pose = Pose(0.0, 0.0, 0.0)
    for _ in range(10_000):  # never moved: asks to go forward every time, never raises
        assert follower.next_command(pose) == ("forward", 0.1)


@pytest.mark.parametrize(
    "agent",
    [
        "start = [1.5, 1.5, 0.0]\nspeed = 1e-9",
        "start = [1.5, 1.5, 0.0]\nspeed = 1e-300",
        "start = [1.5, 1.5, 90.0]\nturn_rate = 1e-9",
    ],
)
def test_tiny_speed_or_turn_rate_is_refused(tmp_path, agent):
    with pytest.raises(ScenarioError, match=f"more than {MAX_ROUTE_STEPS:,}") as info:
        load_scenario_file(_toml(tmp_path, agent))
    assert "\n" not in str(info.value)


def test_tiny_turn_rate_on_a_straight_route_is_fine(tmp_path):
    s = load_scenario_file(_toml(tmp_path, "start = [1.5, 1.5, 0.0]\nturn_rate = 1e-9"))
    assert route_steps(s.start, s.waypoints, s.speed, s.turn_rate) == 60


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"agent": "start = [1.5, 1.5, 1" + "0" * 400 + "]"}, "too large"),
        ({"agent": "start = [1.5, 1.5, 0.0]\nspeed = 1" + "0" * 5000}, "invalid TOML"),
        ({"route": "[" * 5000 + "]" * 5000}, "nested too deeply"),
        ({"route": "[" * 50 + "]" * 50}, "route.waypoints"),
        ({"extra": "x = {" * 3000 + "}" * 3000 + "\n"}, "nested too deeply"),
        ({"name": '"' + "n" * (MAX_NAME_LENGTH + 1) + '"'}, "characters long"),
        ({"name": '"a\\nb"'}, "printable"),
        ({"extra": 'description = "' + "d" * 5000 + '"\n'}, "characters long"),
        ({"extra": '"' + "k" * 10000 + '" = 1\n'}, "unknown key"),
    ],
)
def test_scenario_limits_are_one_line_errors(tmp_path, kw, needle):
    with pytest.raises(ScenarioError) as info:
        load_scenario_file(_toml(tmp_path, **kw))
    msg = str(info.value)
    assert needle in msg and "\n" not in msg and len(msg) < 400


def _long_route_file(path, n: int) -> None:
    """A 62 x 62 world of single pillars every 6 BU; the route runs along the free lanes between
    them (x or y = 6k + 0.5), alternating horizontal and vertical legs."""
    size = 62
    rows = [
        "".join(
            "#" if r in (0, size - 1) or c in (0, size - 1) or (c % 6 == 3 and r % 6 == 3) else "."
            for c in range(size)
        )
        for r in range(size)
    ]
    rng = np.random.default_rng(0)
    lanes = [6 * j + 0.5 for j in range(1, 10)]
    x = y = lanes[0]
    points = []
    for k in range(n):
        if k % 2 == 0:
            x = float(rng.choice(lanes))
        else:
            y = float(rng.choice(lanes))
        points.append(f"[{x}, {y}]")
    path.write_text(
        'name = "long"\n[world]\nlayout = """\n' + "\n".join(rows) + '\n"""\n[agent]\n'
        f"start = [{lanes[0]}, {lanes[0]}, 0.0]\n[route]\nwaypoints = [\n"
        + ",\n".join(points)
        + "\n]\n",
        encoding="utf-8",
    )


def test_a_40000_waypoint_route_is_validated_in_seconds(tmp_path):
    path = tmp_path / "long.toml"
    _long_route_file(path, 40_000)
    t0 = time.perf_counter()
    scenario = load_scenario_file(path)
    elapsed = time.perf_counter() - t0
    assert len(scenario.waypoints) == 40_000
    assert elapsed < 15.0  # measured 1.4 s; the sampled check took minutes


def test_a_blocked_leg_deep_in_a_long_route_is_found(tmp_path):
    path = tmp_path / "long.toml"
    _long_route_file(path, 2000)
    text = path.read_text().replace("[54.5, 54.5]", "[50.5, 54.5]", 1)  # off the lanes
    path.write_text(text)
    with pytest.raises(ScenarioError, match="blocked near"):
        load_scenario_file(path)


# the exact leg check against a dense sampling of the same geometry --------------------------------
def _dense_blocked(world: World, a, b, radius: float, step: float = 0.002) -> float:
    """The least distance from any sample of a-b to any block (brute force)."""
    n = max(1, int(np.ceil(np.hypot(*(np.subtract(b, a))) / step)))
    t = np.linspace(0.0, 1.0, n + 1)
    pts = np.asarray(a) + t[:, None] * (np.asarray(b) - np.asarray(a))
    rows, cols = np.nonzero(world.grid)
    dx = np.maximum(np.maximum(cols[None] - pts[:, :1], 0), pts[:, :1] - (cols[None] + 1))
    dy = np.maximum(np.maximum(rows[None] - pts[:, 1:], 0), pts[:, 1:] - (rows[None] + 1))
    return float(np.min(np.hypot(dx, dy)))


@st.composite
def _worlds_and_legs(draw):
    w, h = draw(st.integers(3, 9)), draw(st.integers(3, 9))
    cells = draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h))
    grid = np.array(cells, dtype=np.int8).reshape(h, w)
    coord = st.floats(0.0, 1.0, allow_nan=False)
    a = (draw(coord) * w, draw(coord) * h)
    b = (draw(coord) * w, draw(coord) * h)
    radius = draw(st.sampled_from([0.0, 0.05, 0.2, 0.35, 0.49]))
    return World(grid), a, b, radius


@settings(max_examples=300, deadline=None)
@given(_worlds_and_legs())
@example(  # a leg whose step is subnormal: its slab parameter overflows to infinity
    (World(np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1]], dtype=np.int8)), (0.0, 0.0),
     (0.0, 1.5e-323), 0.0)
)
def test_exact_leg_check_agrees_with_dense_sampling(case):
    world, a, b, radius = case
    if not np.any(world.grid):
        assert world.first_blocked_leg(np.array([a, b]), radius) is None
        return
    d = _dense_blocked(world, a, b, radius)
    hit = world.first_blocked_leg(np.array([a, b]), radius)
    length = float(np.hypot(b[0] - a[0], b[1] - a[1]))
    slack = 0.002 * 0.5 + 1e-9  # a sample lies within half a step of every point
    if radius > 0:
        if d < radius - slack:
            assert hit is not None
        if d > radius:
            assert hit is None
    else:
        if d == 0.0:
            assert hit is not None
        if d > slack or (length == 0.0 and d > 0):
            assert hit is None
    if hit is not None:  # the reported point is on the leg, near a block
        assert hit[0] == 0
        x, y = hit[1]
        cross = (x - a[0]) * (b[1] - a[1]) - (y - a[1]) * (b[0] - a[0])
        assert abs(cross) <= 1e-6 * max(1.0, length)
        assert world.clearance(x, y) <= radius + 1e-6


def test_sampled_and_exact_checks_agree_on_the_bundled_routes():
    for name in ("loop", "corridor", "redundant", "arena"):
        s = load_scenario(name)
        pts = np.vstack([[s.start.x, s.start.y], s.waypoints])
        assert s.world.first_blocked_leg(pts, s.radius) is None
        for k in range(len(pts) - 1):
            assert s.world.segment_is_free(*pts[k], *pts[k + 1], s.radius)[0]
