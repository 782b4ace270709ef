"""Scenario files: the bundled ones load and are usable; every malformed case names its problem."""

import math
from pathlib import Path

import numpy as np
import pytest

from predinav.context import CueType
from predinav.errors import ScenarioError
from predinav.sim import RouteFollower, Simulation, list_scenarios, load_scenario
from predinav.sim.agent import Agent

GOOD = '''name = "tiny"
description = "a test room"
[world]
layout = """
########
#......#
#..R...#
#......#
########
"""
[agent]
start = [1.5, 1.5, 90.0]
speed = 0.1
turn_rate = 10.0
radius = 0.2
[route]
waypoints = [[1.5, 3.5], [6.5, 3.5]]
[variants.open]
layout = """
########
#......#
#......#
#......#
########
"""
'''


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def error_of(tmp_path: Path, text: str, spec_suffix: str = "") -> str:
    p = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(p) + spec_suffix)
    msg = str(info.value)
    assert str(p) in msg  # the message names the file
    assert "\n" not in msg
    return msg


def test_good_file_loads(tmp_path):
    s = load_scenario(str(write(tmp_path, GOOD)))
    assert (s.name, s.description) == ("tiny", "a test room")
    assert (s.world.width, s.world.height) == (8, 5)
    # the last line is the southern row: the red block is at column 3, row 2 from the bottom
    assert s.world.cue_type(3, 2) == CueType.RED and s.world.code(3, 1) == 0
    assert s.start.x == 1.5 and s.start.heading == pytest.approx(math.pi / 2)
    assert s.speed == 0.1 and s.turn_rate == pytest.approx(math.radians(10.0))
    assert s.radius == 0.2
    np.testing.assert_array_equal(s.waypoints, [[1.5, 3.5], [6.5, 3.5]])
    assert s.variant_names == ("open",)
    assert s.source == str(tmp_path / "s.toml")
    v = load_scenario(str(tmp_path / "s.toml") + ":open")
    assert v.variant == "open" and v.label == "tiny:open" and v.world.cue_type(3, 2) is None
    assert s.with_variant("open").world.n_blocks == v.world.n_blocks


def test_toml_syntax_error_gives_the_line(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("speed = 0.1", "speed = = 0.1"))
    assert "invalid TOML" in msg and "line 13" in msg


def test_unknown_layout_character_gives_row_and_column(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("#..R...#", "#..Rx..#"))
    assert "'x'" in msg and "row 3" in msg and "column 5" in msg


def test_rows_of_unequal_length(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("#..R...#", "#..R....#"))
    assert "unequal" in msg and "row 3" in msg and "9" in msg


def test_start_inside_a_block(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("start = [1.5, 1.5, 90.0]", "start = [3.5, 2.5, 0.0]"))
    assert "agent.start" in msg and "inside a block" in msg


def test_start_closer_than_the_radius(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("start = [1.5, 1.5, 90.0]", "start = [1.1, 1.5, 0.0]"))
    assert "agent.start" in msg and "radius 0.2" in msg


def test_waypoint_inside_a_block(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("[6.5, 3.5]]", "[3.5, 2.5]]"))
    assert "route.waypoints[1]" in msg and "(3.5, 2.5)" in msg


def test_route_through_a_block(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("[[1.5, 3.5], [6.5, 3.5]]", "[[1.5, 2.5], [6.5, 2.5]]"))
    assert "route.waypoints[0]" in msg and "route.waypoints[1]" in msg and "blocked" in msg


def test_variant_of_another_size(tmp_path):
    text = GOOD.replace(
        '[variants.open]\nlayout = """\n', '[variants.open]\nlayout = """\n########\n'
    )
    msg = error_of(tmp_path, text)
    assert "variants.open" in msg and "same size" in msg


def test_variant_with_the_start_in_a_block(tmp_path):
    head = '[variants.open]\nlayout = """\n########\n#......#\n#......#\n'
    text = GOOD.replace(head + "#......#", head + "##.....#")
    msg = error_of(tmp_path, text, ":open")
    assert "variant 'open'" in msg and "agent.start" in msg


def test_unknown_variant(tmp_path):
    msg = error_of(tmp_path, GOOD, ":closed")
    assert "unknown variant 'closed'" in msg and "open" in msg


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("[agent]", "[agent_]", "unknown key(s) agent_"),
        ("start = [1.5, 1.5, 90.0]\n", "", "missing agent.start"),
        ("start = [1.5, 1.5, 90.0]", "start = [1.5, 1.5]", "agent.start must be a list of 3"),
        ("start = [1.5, 1.5, 90.0]", 'start = [1.5, "a", 90.0]', "agent.start[1] must be a number"),
        ("speed = 0.1", 'speed = "fast"', "agent.speed must be a number"),
        ("speed = 0.1", "speed = -1.0", "agent.speed must be > 0"),
        ("turn_rate = 10.0", "turn_rate = 0", "agent.turn_rate must be > 0"),
        ("radius = 0.2", "radius = 0.7", "agent.radius must be in [0, 0.5)"),
        ("radius = 0.2", "radus = 0.2", "unknown key(s) radus in [agent]"),
        ('name = "tiny"\n', "", "missing 'name'"),
        ('name = "tiny"', 'name = "a:b"', "must not contain ':'"),
        ("[route]\nwaypoints = [[1.5, 3.5], [6.5, 3.5]]", "", "missing [route] table"),
        ("waypoints = [[1.5, 3.5], [6.5, 3.5]]", "waypoints = []", "route.waypoints must be"),
        (
            "waypoints = [[1.5, 3.5], [6.5, 3.5]]",
            "waypoints = [[1.5, 3.5], [6.5]]",
            "route.waypoints[1] must be a list of 2",
        ),
        (
            'layout = """\n########\n#......#\n#..R',
            'layut = """\n########\n#......#\n#..R',
            "unknown key(s) layut in [world]",
        ),
        ("[world]", "[world]\nlayout = 3\n[world2]", "unknown key(s) world2"),
    ],
)
def test_missing_and_mistyped_fields(tmp_path, old, new, expected):
    assert old in GOOD
    msg = error_of(tmp_path, GOOD.replace(old, new, 1))
    assert expected in msg


def test_mistyped_layout(tmp_path):
    text = GOOD.split("[world]")[0] + "[world]\nlayout = 3\n[agent]" + GOOD.split("[agent]")[1]
    assert "world.layout must be a string" in error_of(tmp_path, text)


def test_unknown_scenario_name():
    with pytest.raises(ScenarioError, match="neither a bundled scenario") as info:
        load_scenario("no-such-scenario")
    assert "loop" in str(info.value)


def test_list_scenarios_names_the_bundled_ones():
    names = [n for n, _ in list_scenarios()]
    assert names == sorted(names)
    assert {"loop", "corridor", "redundant", "arena"} <= set(names)
    assert all(d for _, d in list_scenarios())


ALL_BUNDLED = ["loop", "loop:modified", "loop:shortcut", "corridor", "redundant", "arena"]


@pytest.mark.parametrize("spec", ALL_BUNDLED)
def test_bundled_routes_are_followable(spec):
    s = load_scenario(spec)
    agent = Agent(s.world, s.start, s.speed, s.turn_rate, s.radius)
    follower = RouteFollower(s.waypoints, s.speed, s.turn_rate)
    for _ in range(20000):
        cmd = follower.next_command(agent.pose)
        if cmd is None:
            break
        assert not agent.apply(cmd).blocked
    assert follower.done
    assert np.hypot(agent.pose.x - s.waypoints[-1, 0], agent.pose.y - s.waypoints[-1, 1]) < 1e-6


def test_loop_is_drawn_to_the_paper():
    s = load_scenario("loop")
    w = s.world
    assert 28 <= w.width <= 34 and 18 <= w.height <= 24  # about 30 x 20 BU
    assert int(np.sum(w.grid == 2)) == 3  # three red markers
    assert set(np.unique(w.grid).tolist()) == {0, 1, 2}
    assert set(s.variant_names) == {"modified", "shortcut"}
    # the route goes once around the main loop and back to the start
    np.testing.assert_allclose(s.waypoints[-1], [s.start.x, s.start.y])
    xs, ys = s.waypoints[:, 0], s.waypoints[:, 1]
    assert xs.max() - xs.min() > 0.7 * w.width and ys.max() - ys.min() > 0.6 * w.height
    modified = s.with_variant("modified").world
    changed = int(np.sum(modified.grid != w.grid))
    assert 4 <= changed <= 20  # a corner and a wall moved, a few blocks added and removed
    shortcut = s.with_variant("shortcut").world
    removed = (w.grid != 0) & (shortcut.grid == 0)
    assert int(removed.sum()) >= 3 and np.array_equal(shortcut.grid[~removed], w.grid[~removed])


def test_shortcut_opens_a_view_from_the_north_corridor_to_the_south_corridor():
    s = load_scenario("loop")
    looking_south = (9.5, 19.0, -math.pi / 2)
    from predinav.sim import cast_rays

    angles = np.linspace(-0.3, 0.3, 61)
    main = cast_rays(s.world, *looking_south, angles, 50.0)
    short = cast_rays(s.with_variant("shortcut").world, *looking_south, angles, 50.0)
    south_corridor_top = 5.0
    assert np.all(19.0 - main.ranges > south_corridor_top)  # the room's south wall stops the view
    assert np.any(19.0 - short.ranges * np.cos(angles) < 2.0)  # through the opening to the south


def test_simulation_of_every_bundled_scenario_observes_cues():
    for spec in ALL_BUNDLED:
        sim = Simulation(load_scenario(spec), seed=0)
        assert len(sim.observe().context) > 0


def test_a_path_with_a_colon_is_still_a_path(tmp_path):
    folder = tmp_path / "a:b"
    folder.mkdir()
    p = write(folder, GOOD)
    assert load_scenario(str(p)).name == "tiny"
    assert load_scenario(str(p) + ":open").variant == "open"
