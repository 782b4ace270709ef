"""The scenario generator: every kind, many seeds, checked by the scenario checker and by a
brute-force leg check written here (not the generator's own); determinism; clean errors."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

from predinav.cli import main
from predinav.commands import scenarios as scenarios_command
from predinav.errors import ScenarioError
from predinav.sim import generate as gen
from predinav.sim.scenario import load_scenario, load_scenario_file

SEEDS = range(100)
# A campus takes about a second to generate and its route is some 6,000 BU: CI checks seed 0;
# PREDINAV_CAMPUS_SEEDS=0-99 checks more (seeds 0-99 all passed when the generator was written).
_CAMPUS = os.environ.get("PREDINAV_CAMPUS_SEEDS", "0")
CAMPUS_SEEDS = (
    list(range(int(_CAMPUS.split("-")[0]), int(_CAMPUS.split("-")[1]) + 1))
    if "-" in _CAMPUS
    else [int(v) for v in _CAMPUS.split(",")]
)
STEP = 0.05
"""Sample spacing of the brute-force leg check (BU); the check keeps a margin of STEP / 2."""


def leg_is_free(grid: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float) -> bool:
    """Brute force: points every <= STEP along a-b; at each, the distance to every blocked cell
    near the leg (a unit square) must be >= radius + STEP / 2, and the disc inside the grid.
    The distance is 1-Lipschitz along the leg, so between samples it stays >= radius. Cells
    outside the leg's bounding box grown by radius + 1 cannot come that close."""
    h, w = grid.shape
    n = max(1, int(np.ceil(np.hypot(*(b - a)) / STEP)))
    p = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)  # (P, 2)
    if p.min() < radius or p[:, 0].max() > w - radius or p[:, 1].max() > h - radius:
        return False
    x0, x1 = int(p[:, 0].min() - radius - 1), int(p[:, 0].max() + radius + 1)
    y0, y1 = int(p[:, 1].min() - radius - 1), int(p[:, 1].max() + radius + 1)
    rows, cols = np.nonzero(grid[max(y0, 0) : y1 + 1, max(x0, 0) : x1 + 1])
    if rows.size == 0:
        return True
    lx, ly = cols + max(x0, 0), rows + max(y0, 0)  # (K,) the squares' lower-left corners
    dx = np.maximum(np.maximum(lx[None, :] - p[:, :1], 0.0), p[:, :1] - (lx[None, :] + 1))
    dy = np.maximum(np.maximum(ly[None, :] - p[:, 1:], 0.0), p[:, 1:] - (ly[None, :] + 1))
    return bool(np.all(np.hypot(dx, dy) >= radius + STEP / 2))  # (P, K)


def route_points(scenario) -> np.ndarray:
    s = scenario.start
    return np.vstack([[s.x, s.y], scenario.waypoints])


def covered(grid: np.ndarray, pts: np.ndarray, within: float = 3.0) -> np.ndarray:
    """A mask (H, W) of the cells whose centre lies within ``within`` BU of the route (the
    legs sampled every 0.1 BU)."""
    samples = []
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        k = max(1, int(np.ceil(np.hypot(*(b - a)) / 0.1)))
        samples.append(a + np.linspace(0.0, 1.0, k + 1)[:, None] * (b - a))
    rows, cols = np.indices(grid.shape)
    centres = np.stack([cols.ravel() + 0.5, rows.ravel() + 0.5], axis=1)
    d, _ = cKDTree(np.vstack(samples)).query(centres, distance_upper_bound=within + 1e-9)
    return (d <= within).reshape(grid.shape)


def reachable(grid: np.ndarray, x: float, y: float) -> np.ndarray:
    labels, _ = ndimage.label(grid == 0)
    return labels == labels[int(y), int(x)]


def check_world(world: gen.GeneratedWorld, tmp_path: Path) -> tuple[str, float]:
    """Write the file, load it with the scenario checker, and check the route by brute force;
    returns the layout and the share of the free space the route covers."""
    path = tmp_path / f"{world.name}.toml"
    path.write_text(world.to_toml(), encoding="utf-8")
    scenario = load_scenario_file(path)  # the checker as it stands
    grid = np.asarray(scenario.world.grid)
    assert np.array_equal(grid, world.grid)
    pts = route_points(scenario)
    assert np.hypot(*(pts[-1] - pts[0])) <= 1.0, "the route does not come back to the start"
    for k, (a, b) in enumerate(zip(pts[:-1], pts[1:], strict=True)):
        assert leg_is_free(grid, a, b, scenario.radius), f"{world.name}: leg {k} {a} -> {b}"
    free = reachable(grid, pts[0][0], pts[0][1])
    share = float(np.mean(covered(grid, pts)[free]))
    layout = "\n".join(world.layout_rows())
    return layout, share


@pytest.mark.parametrize("kind", ["rooms", "maze", "arena"])
def test_every_kind_for_100_seeds(kind, tmp_path):
    layouts, shares = set(), []
    for seed in SEEDS:
        world = gen.generate(kind, seed)
        layout, share = check_world(world, tmp_path)
        layouts.add(layout)
        shares.append(share)
        assert world.size == gen.DEFAULT_SIZES[kind]
    assert len(layouts) == len(SEEDS), "two seeds gave the same world"
    # "visits most of the free space": every world's route passes within 3 BU of 90 % of the
    # free cells it can reach, and of 97 % on average
    assert min(shares) >= 0.90 and np.mean(shares) >= 0.97, (kind, min(shares), np.mean(shares))


def test_campus_tours_every_building(tmp_path):
    layouts = set()
    for seed in CAMPUS_SEEDS:
        world = gen.generate("campus", seed)
        layout, _ = check_world(world, tmp_path)
        layouts.add(layout)
        pts = np.vstack([[world.start[:2]], world.waypoints])
        near = covered(world.grid, pts)
        assert len(world.buildings) >= 2
        for bx, by, bw, bh in world.buildings:
            inside = np.zeros(world.grid.shape, dtype=bool)
            inside[by : by + bh, bx : bx + bw] = True
            inside &= world.grid == 0
            assert np.mean(near[inside]) >= 0.95, (seed, (bx, by, bw, bh))
        if seed == 0:  # the default campus is a large-world run: 5,000 BU or more
            assert world.route_length >= 5000.0
    assert len(layouts) == len(CAMPUS_SEEDS)


@pytest.mark.parametrize(("kind", "size"), [("rooms", (14, 14)), ("maze", (11, 11)),
                                            ("arena", (10, 10)), ("campus", (90, 90)),
                                            ("rooms", (60, 17)), ("maze", (12, 40))])  # fmt: skip
def test_smallest_and_odd_sizes(kind, size, tmp_path):
    for seed in range(3):
        world = gen.generate(kind, seed, size)
        assert world.grid.shape == (size[1], size[0])
        check_world(world, tmp_path)


def test_forage_route_is_free_and_comes_back(tmp_path):
    params = gen.GeneratorParams(forage_length=3.0)  # a short walk: RatInABox is slow
    from predinav.motion.sources import forager

    world = gen.generate("arena", 4, (12, 12), route="forage", params=params, forager=forager)
    assert world.route == "forage" and world.name.endswith("-forage")
    _, share = check_world(world, tmp_path)
    assert share > 0.3 and len(world.waypoints) > 10
    assert "RatInABox" in world.description


def test_same_seed_same_bytes_in_another_process_without_the_model(tmp_path):
    """Another process (another hash seed) writes the same bytes; generating imports nothing
    of the model (the simulator's side of the layering)."""
    out = tmp_path / "r.toml"
    code = (
        "import sys; from predinav.cli import main; "
        f"main(['scenarios', 'generate', 'rooms', '--seed', '5', '--out', {str(out)!r}]); "
        "print([m for m in sys.modules if m.startswith('predinav.model')])"
    )
    env = {**os.environ, "PYTHONHASHSEED": "123", "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run(
        [sys.executable, "-c", code], check=True, env=env, capture_output=True, text=True
    )
    assert done.stdout.strip() == "[]"
    assert out.read_bytes() == gen.generate("rooms", 5).to_toml().encode("utf-8")
    for kind in ("maze", "arena"):
        assert gen.generate(kind, 7).to_toml() == gen.generate(kind, 7).to_toml()
        assert gen.generate(kind, 7).to_toml() != gen.generate(kind, 8).to_toml()


def test_the_description_says_how_it_was_made():
    world = gen.generate("maze", 3, (21, 21))
    text = world.to_toml()
    assert "predinav scenarios generate maze --seed 3 --size 21 21" in world.description
    assert text.splitlines()[0] == "# predinav scenarios generate maze --seed 3 --size 21 21"
    assert f"{world.route_length:.1f} BU" in world.description


def test_generated_worlds_are_named_without_a_file():
    s = load_scenario("generate:maze:3:21x21")
    world = gen.generate("maze", 3, (21, 21))
    assert s.name == world.name and s.source == "generate:maze:3:21x21"
    assert np.array_equal(s.world.grid, world.grid)
    assert np.allclose(s.waypoints, world.waypoints)
    assert load_scenario("generate:arena:2").world.width == gen.DEFAULT_SIZES["arena"][0]


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("generate:mazes:3", "unknown world kind 'mazes'"),
        ("generate:maze:x", "the seed must be an integer >= 0"),
        ("generate:maze:-1", "the seed must be an integer >= 0"),
        ("generate:maze:3:5x5", "too small for kind 'maze'"),
        ("generate:maze:3:21", "the size must be WxH"),
        ("generate:maze", "generate:KIND:SEED"),
    ],
)
def test_bad_generated_names(spec, expected):
    with pytest.raises(ScenarioError, match=expected):
        load_scenario(spec)


def test_generate_prints_the_file_without_out(capsys):
    assert main(["scenarios", "generate", "arena", "--seed", "1", "--size", "12", "12"]) == 0
    out = capsys.readouterr().out
    assert out == gen.generate("arena", 1, (12, 12)).to_toml()


def test_generate_writes_the_file_and_a_picture(tmp_path, capsys):
    toml, png = tmp_path / "w.toml", tmp_path / "w.png"
    argv = ["scenarios", "generate", "maze", "--seed", "2", "--size", "15", "15"]
    assert main([*argv, "--out", str(toml), "--png", str(png)]) == 0
    assert toml.read_text(encoding="utf-8") == gen.generate("maze", 2, (15, 15)).to_toml()
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert "wrote" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["bogus"], "unknown world kind 'bogus'"),
        (["maze", "--seed", "-1"], "--seed: must be an integer >= 0"),
        (["maze", "--size", "10", "30"], "too small for kind 'maze' (at least 11 x 11 BU)"),
        (["rooms", "--size", "13", "20"], "too small for kind 'rooms'"),
        (["arena", "--size", "9", "9"], "too small for kind 'arena'"),
        (["campus", "--size", "80", "200"], "too small for kind 'campus'"),
        (["arena", "--size", "2000", "20"], "too large"),
        (["maze", "--route", "forage"], "route 'forage' is for the open kinds"),
        (["arena", "--route", "walk"], "unknown route 'walk'"),
        (["arena", "--out", "no/such/folder/w.toml"], "--out no/such/folder/w.toml"),
        (["arena", "--out", "."], "must end in .toml"),
        (["arena", "--png", "w.jpg"], "--png w.jpg"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_1(argv, expected, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "generate", *argv]) == 1
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("predinav: error:") and expected in err, err
    assert "\n" not in err and captured.out == ""
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_out_that_is_a_folder_is_refused(tmp_path, capsys):
    folder = tmp_path / "w.toml"
    folder.mkdir()
    assert main(["scenarios", "generate", "arena", "--out", str(folder)]) == 1
    assert "is a folder" in capsys.readouterr().err


def test_bad_parameters():
    with pytest.raises(ScenarioError, match="clearance"):
        gen.GeneratorParams(clearance=0.1)
    with pytest.raises(ScenarioError, match="target_spacing"):
        gen.GeneratorParams(target_spacing=0.0)


def test_cli_lists_match_the_generator():
    assert scenarios_command.KINDS == gen.KINDS
    assert scenarios_command.ROUTES == gen.ROUTES
