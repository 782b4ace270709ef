"""The sweep spec: parameters by dotted path, checked before anything runs; points and their ids."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from predinav.cli import main
from predinav.errors import SweepError
from predinav.model.params import GridModuleParams, NavigatorParams
from predinav.sweep import expand_scenario, load_spec
from predinav.sweep.paths import PathError, coerce, leaf_hint, with_value

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "sweeps"


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


BASE = """
experiment = "drift"
scenarios = ["corridor"]
seeds = [0, 1]
max_steps = 50
"""


def test_misspelt_parameter_path_fails_before_any_run_naming_it(tmp_path, capsys) -> None:
    spec = _spec(tmp_path, BASE + '[grid]\n"grid_modules.0.spacnig" = [0.2, 0.3]\n')
    out = tmp_path / "results.csv"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1  # one line, no traceback
    assert "grid.grid_modules.0.spacnig" in err and str(spec) in err and "line 7" in err
    assert "spacing" in err  # the message lists the fields that exist
    assert not out.exists()  # nothing ran, no table was made


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('[params]\n"head_direction.recognition_windw_deg" = 6.0\n',
         "params.head_direction.recognition_windw_deg: unknown parameter"),
        ('[grid]\n"graph.recognition" = [1, 0]\n', "expected true or false"),
        ('[grid]\n"grid_modules.0.spacing" = ["wide"]\n', "expected a number"),
        ('[grid]\n"grid_modules.0.kernel" = ["fastest"]\n', "expected one of 'reference'"),
        ('[grid]\n"grid_modules.0.spacing" = [0.3, -0.1]\n',
         "-0.1: GridModuleParams.spacing must be a positive"),
        ('[grid]\n"grid_modules.1.spacing" = [0.3]\n', "name an index 0-0"),
        ('[grid]\n"grid_modules.0" = [0.3]\n', "is a group of parameters"),
        ('[grid]\n"graph" = [1]\n', "is a group of parameters"),
        ('[grid]\n"vision.fov_deg" = [90.0]\n', "the perception noise only"),
        ('[grid]\n"vision.angle_noise_deg" = [0.5, -1.0]\n', "angle_noise_deg must be"),
        ('[grid]\n"task.goal_radius" = [0.3]\n', "drift takes no task.* parameters"),
        ('[grid]\n"grid_modules.0.spacing" = 0.3\n', "must be a non-empty list"),
        ('[grid]\n"grid_modules.0.spacing" = [0.3, 0.3]\n', "holds a value twice"),
        ("[params]\ngrid_modules.0.size = 5\n[grid]\ngrid_modules.0.tracking_radius = [2, 3]\n",
         "the point grid_modules.0.size = 5, grid_modules.0.tracking_radius = 3"),
    ],
)  # fmt: skip
def test_bad_parameters_are_reported_with_their_key(tmp_path, table, message) -> None:
    with pytest.raises(SweepError, match="spec.toml") as info:
        load_spec(_spec(tmp_path, BASE + table))
    assert message in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('experiment = "kidnap"\nscenarios = ["loop"]\nseeds = [0]\n', "not yet available"),
        ('experiment = "generalise"\nscenarios = ["loop"]\nseeds = [0]\n', "not yet available"),
        ('experiment = "drfit"\nscenarios = ["loop"]\nseeds = [0]\n', "unknown experiment"),
        ('experiment = "drift"\nscenarios = ["loop"]\nseeds = [0]\nrepeats = 2\n',
         "repeats: unknown key"),
        ('experiment = "drift"\nscenarios = ["nowhere"]\nseeds = [0]\n', "'nowhere' is neither"),
        ('experiment = "drift"\nscenarios = ["loop"]\nseeds = [0, 0]\n', "holds a seed twice"),
        ('experiment = "drift"\nscenarios = ["loop"]\nseeds = "4-2"\n', "FROM <= TO"),
        ('experiment = "drift"\nscenarios = ["generate:maze:5-3"]\nseeds = [0]\n', "FROM <= TO"),
        ('experiment = "repeat"\nscenarios = ["loop"]\nseeds = [0]\nmax_steps = 9\n',
         "set task.max_steps in [params]"),
        ('experiment = "killian"\nscenarios = ["loop"]\n', "runs on its log alone"),
        ('experiment = "drift"\nscenarios = ["loop"]\nseeds = [0]\nmotion = "ratinabox"\n',
         "motion: applies to track only, not drift"),
        ('experiment = "track"\nscenarios = ["arena"]\nseeds = [0]\nmotion = "walk"\n',
         "motion: must be one of ratinabox, sargolini, got 'walk'"),
        ('experiment = "track"\nscenarios = ["arena"]\nseeds = [0]\nmotion = ["sargolini", 3]\n',
         "motion: must be one of ratinabox, sargolini, got 3"),
        ('experiment = "track"\nscenarios = ["arena"]\nseeds = [0]\nmotion = []\n',
         "motion: must name at least one motion"),
        ('experiment = "track"\nscenarios = ["arena"]\nseeds = [0]\n'
         'motion = ["ratinabox", "ratinabox"]\n', "motion: holds a motion twice"),
        ('experiment = "homing"\nscenarios = ["loop"]\nseeds = [0]\nmax_steps = 9\n',
         "max_steps: applies to drift and track only, not homing"),
        ('experiment = "killian"\n[grid]\n"vision.depth_noise" = [0.0]\n', "reads a laser log"),
    ],
)  # fmt: skip
def test_bad_specs_are_reported(tmp_path, text, message) -> None:
    with pytest.raises(SweepError) as info:
        load_spec(_spec(tmp_path, text))
    assert message in str(info.value)


def test_generated_worlds_expand_to_one_name_per_seed(tmp_path) -> None:
    assert expand_scenario("generate:maze:3-5") == [
        "generate:maze:3",
        "generate:maze:4",
        "generate:maze:5",
    ]
    assert expand_scenario("generate:rooms:7") == ["generate:rooms:7"]
    assert expand_scenario("loop:modified") == ["loop:modified"]
    spec = load_spec(
        _spec(
            tmp_path,
            'experiment = "drift"\nscenarios = ["generate:maze:0-2", "corridor"]\nseeds = "0-1"\n',
        )  # fmt: skip
    )
    names = [p.scenario for p in spec.points()]
    assert names == [s for s in ["generate:maze:0", "generate:maze:1", "generate:maze:2",
                                 "corridor"] for _ in range(2)]  # fmt: skip
    assert [p.seed for p in spec.points()] == [0, 1] * 4


def test_points_are_the_full_product_and_ids_name_them(tmp_path) -> None:
    spec = load_spec(
        _spec(
            tmp_path,
            BASE + "[params]\n'graph.recognition' = false\n[grid]\n"
            "'grid_modules.0.spacing' = [0.2, 0.3, 0.5]\n'vision.depth_noise' = [0, 0.02]\n",
        )
    )
    points = spec.points()
    assert len(points) == 1 * 3 * 2 * 2
    combos = {(dict(p.values)["grid_modules.0.spacing"], dict(p.values)["vision.depth_noise"],
               p.seed) for p in points}  # fmt: skip
    assert len(combos) == len(points)
    assert all(dict(p.values)["graph.recognition"] is False for p in points)
    # an integer where a float is expected is a float: the same point as 0.0 would be
    assert all(isinstance(dict(p.values)["vision.depth_noise"], float) for p in points)
    assert len({p.id for p in points}) == len(points)
    assert [p.id for p in load_spec(spec.source).points()] == [p.id for p in points]
    assert spec.parameters == ("graph.recognition", "grid_modules.0.spacing", "vision.depth_noise")


def test_nested_tables_and_quoted_paths_are_the_same_spec(tmp_path) -> None:
    a = load_spec(
        _spec(tmp_path, BASE + '[grid]\n"head_direction.tracking_window_deg" = [8, 12]\n')
    )
    b = load_spec(_spec(tmp_path, BASE + "[grid.head_direction]\ntracking_window_deg = [8, 12]\n"))
    assert [p.id for p in a.points()] == [p.id for p in b.points()]


def test_paths_follow_the_dataclasses() -> None:
    params = NavigatorParams()
    assert leaf_hint(params, "grid_modules.0.spacing") is float
    changed = with_value(params, "grid_modules.0.spacing", 0.5)
    assert changed.grid_modules[0] == GridModuleParams(spacing=0.5)
    assert changed.graph == params.graph and params.grid_modules[0].spacing == 0.3
    assert coerce("none", leaf_hint(params, "graph.recognition_radius")) is None
    assert coerce(2, leaf_hint(params, "graph.recognition_radius")) == 2.0
    assert coerce([1, 0.5], leaf_hint(params, "smoothing")) == (1.0, 0.5)
    assert coerce([1, 2], leaf_hint(params, "graph.distinct_shifts")) == (1.0, 2.0)
    with pytest.raises(PathError):
        coerce([1.0], leaf_hint(params, "smoothing"))
    with pytest.raises(PathError):
        coerce(True, leaf_hint(params, "head_direction.n_cells"))


def test_the_example_specs_load() -> None:
    smoke = load_spec(EXAMPLES / "smoke.toml")
    assert len(smoke.points()) == 4 and smoke.max_steps == 300
    spacing = load_spec(EXAMPLES / "spacing.toml")
    assert spacing.scenarios == ("loop",) and spacing.seeds == (0, 1, 2, 3, 4)
    assert dict(spacing.grid)["grid_modules.0.spacing"] == (0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0)


def test_scenario_paths_are_taken_from_the_specs_folder(tmp_path, monkeypatch) -> None:
    from predinav.sim.scenario import _bundled_files

    (tmp_path / "worlds").mkdir()
    (tmp_path / "worlds" / "mine.toml").write_text(_bundled_files()["corridor"].read_text())
    spec = _spec(tmp_path, BASE.replace('["corridor"]', '["worlds/mine.toml"]'))
    monkeypatch.chdir("/")
    (point, _) = load_spec(spec).points()
    assert point.scenario == str(tmp_path / "worlds" / "mine.toml")


def test_a_task_experiment_point_runs_the_experiment_with_its_overrides(tmp_path) -> None:
    from predinav.experiments.repeat import TaskConfig, repeat_run
    from predinav.sweep import run_point
    from predinav.tasks import TaskParams

    text = 'experiment = "repeat"\nscenarios = ["corridor"]\nseeds = [3]\n'
    spec = _spec(tmp_path, text + '[params]\n"task.waypoint_radius" = 0.4\n')
    (point,) = load_spec(spec).points()
    row = run_point(point)
    config = TaskConfig(scenario="corridor", runs=1, seed=3, task=TaskParams(waypoint_radius=0.4))
    want = repeat_run(config, 3).figures
    assert row["status"] == "ok", row["error"]
    assert {k: row[k] for k in want if k != "seed"} == {
        k: v for k, v in want.items() if k != "seed"
    }


def test_a_track_point_runs_track_with_its_overrides(tmp_path) -> None:
    from predinav.model.params import GraphParams
    from predinav.motion import TrackConfig, track_motion
    from predinav.sweep import run_point
    from predinav.sweep.experiments import TRACK_FIGURES

    text = ('experiment = "track"\nmotion = "ratinabox"\nscenarios = ["arena"]\nseeds = [2]\n'
            'max_steps = 120\n[params]\n"vision.angle_noise_deg" = 1.0\n'
            '"graph.recognition_threshold" = 0.2\n')  # fmt: skip
    (point,) = load_spec(_spec(tmp_path, text)).points()
    assert (point.motion, point.max_steps, point.seed) == ("ratinabox", 120, 2)
    row = run_point(point)
    assert row["status"] == "ok", row["error"]
    want = track_motion(
        "arena", "ratinabox", 120, 2, config=TrackConfig(angle_noise_deg=1.0),
        params=NavigatorParams(graph=GraphParams(recognition_threshold=0.2)),
    ).summary()  # fmt: skip
    assert {k: row[k] for k in TRACK_FIGURES} == {k: want[k] for k in TRACK_FIGURES}
    assert row["steps"] == 120


def test_track_takes_the_real_rat_by_default_and_its_motion_names_the_point(tmp_path) -> None:
    base = 'experiment = "track"\nscenarios = ["arena"]\nseeds = [0]\n'
    (rat,) = load_spec(_spec(tmp_path, base)).points()
    (forager,) = load_spec(_spec(tmp_path, base + 'motion = "ratinabox"\n')).points()
    assert rat.motion == "sargolini" and forager.motion == "ratinabox"
    assert rat.id != forager.id


def test_a_list_of_motions_runs_every_point_under_each(tmp_path, capsys) -> None:
    text = ('experiment = "track"\nmotion = ["sargolini", "ratinabox"]\nscenarios = ["arena"]\n'
            'seeds = [0, 1]\n[grid]\n"graph.recognition_threshold" = [0.1, 0.2]\n')  # fmt: skip
    path = _spec(tmp_path, text)
    spec = load_spec(path)
    points = spec.points()
    assert len(points) == 8 and len({p.id for p in points}) == 8
    assert [p.motion for p in points] == ["sargolini"] * 4 + ["ratinabox"] * 4
    # each motion sees the same grid and seeds, which is what a comparison needs
    by_motion = {m: [(p.values, p.seed) for p in points if p.motion == m] for m in spec.motions}
    assert by_motion["sargolini"] == by_motion["ratinabox"]
    assert spec.parameters == ("motion", "graph.recognition_threshold")
    assert spec.motions == ("sargolini", "ratinabox") and spec.motion is None
    assert main(["sweep", str(path), "--check"]) == 0
    out = capsys.readouterr().out
    assert "8 runs of track --motion sargolini|ratinabox (1 scenarios x 2 motions x 2 grid" in out
    # one motion in a list is that motion: the same points (and ids) as the plain string
    one = load_spec(_spec(tmp_path, text.replace('["sargolini", "ratinabox"]', '["ratinabox"]')))
    assert [p.id for p in one.points()] == [p.id for p in points[4:]]


def test_a_track_sweep_writes_its_motion_as_a_parameter_column(tmp_path) -> None:
    import io

    from predinav.parallel import InlineExecutor
    from predinav.sweep import run_sweep
    from predinav.sweep.results import read_results

    text = ('experiment = "track"\nmotion = "ratinabox"\nscenarios = ["arena"]\nseeds = [0, 1]\n'
            'max_steps = 40\n')  # fmt: skip
    spec = load_spec(_spec(tmp_path, text))
    assert spec.parameters == ("motion",) and spec.motion == "ratinabox"
    out = tmp_path / "track.csv"
    run_sweep(spec, out, InlineExecutor(), stream=io.StringIO())
    results = read_results(out)
    assert [r["motion"] for r in results.rows] == ["ratinabox", "ratinabox"]
    assert "motion" in results.parameters and results.columns.index("motion") == 4
    # a drift table has no such column: its columns are as they were
    assert load_spec(_spec(tmp_path, BASE)).parameters == ()


def test_the_ids_of_points_without_a_motion_are_those_of_earlier_releases() -> None:
    # a table written before track could be swept must resume: its points keep their names
    from predinav.sweep.spec import Point

    drift = Point("drift", "loop", 3, (("grid_modules.0.spacing", 0.3),), 2000, None)
    assert drift.id == "921ccdba239c04cb"
    assert Point("killian", "killian", None, (), None, 500).id == "37d1ec8751574e25"


def test_dask_is_loaded_only_when_a_dask_executor_is_made() -> None:
    import subprocess
    import sys

    code = (
        "import sys, predinav.sweep, predinav.experiments.drift, predinav.commands.sweep\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_every_example_spec_loads_and_names_its_runs(path) -> None:
    spec = load_spec(path)
    points = spec.points()
    assert points and len({p.id for p in points}) == len(points)
    assert spec.description and path.read_text(encoding="utf-8").startswith("#")


def test_the_animal_motion_example_compares_both_motions_over_the_same_seeds(capsys) -> None:
    assert main(["sweep", str(EXAMPLES / "animal.toml"), "--check"]) == 0
    out = capsys.readouterr().out
    assert "40 runs of track --motion sargolini|ratinabox (1 scenarios x 2 motions x 2 grid" in out
    spec = load_spec(EXAMPLES / "animal.toml")
    assert spec.grid == (("graph.distinct_shifts", ((), (1.0,))),)


def test_check_prints_the_runs_and_runs_nothing(capsys) -> None:
    assert main(["sweep", str(EXAMPLES / "spacing.toml"), "--check"]) == 0
    out = capsys.readouterr().out
    assert "35 runs of drift (1 scenarios x 7 grid points x 5 seeds)" in out
    assert main(["sweep", str(EXAMPLES / "track.toml"), "--check"]) == 0
    assert "20 runs of track --motion ratinabox (1 scenarios x 2 grid" in capsys.readouterr().out
    assert main(["sweep", str(EXAMPLES / "spacing.toml")]) == 1  # running needs --out
    assert "--out" in capsys.readouterr().err
