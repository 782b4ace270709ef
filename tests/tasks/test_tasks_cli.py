"""``predinav run`` and the task experiments' sub-commands write what they promise."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from predinav.cli import main
from predinav.commands.experiment_tasks import add_task_experiments

CORRIDOR = str(Path(__file__).parent / "corridor_tasks.toml")


def test_run_repeat_writes_json_and_figure(tmp_path: Path, capsys) -> None:
    assert main(["run", CORRIDOR, "--task", "repeat", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "run-repeat.json").read_text())
    assert data["reached"] is True and data["outcome"] == "reached"
    assert data["mean_deviation_bu"] < 0.2
    assert (tmp_path / "run-repeat.png").stat().st_size > 10_000
    assert "reached: True" in capsys.readouterr().out


def test_homing_experiment_json_has_runs_and_summary(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    add_task_experiments(parser.add_subparsers(dest="experiment"))
    args = parser.parse_args(
        ["homing", "--scenario", CORRIDOR, "--runs", "1", "--seed", "3", "--out", str(tmp_path)]
    )
    assert args.func(args) == 0
    data = json.loads((tmp_path / "homing.json").read_text())
    assert data["experiment"] == "homing"
    assert data["parameters"]["seed"] == 3 and data["parameters"]["recognition"] is False
    (run,) = data["runs"]
    assert set(run) >= {"seed", "reached", "final_error_bu", "steps"} and run["seed"] == 3
    assert data["summary"]["reached_rate"] == float(run["reached"])
    assert data["summary"]["mean_final_error_bu"] == run["final_error_bu"]
    assert (tmp_path / "homing.png").exists()


def test_bad_arguments_are_one_line_errors(tmp_path: Path, capsys) -> None:
    assert main(["run", "no-such-scenario", "--task", "repeat", "--out", str(tmp_path)]) == 1
    assert capsys.readouterr().err.startswith("predinav: error:")


def test_task_experiments_give_the_model_the_odometry_while_exploring_and_after(
    tmp_path: Path,
) -> None:
    from predinav.experiments.repeat import TaskConfig, build_graph, task_simulation
    from predinav.sim.odometry import OdometryParams

    wheel = OdometryParams.defaults("wheel")
    config = TaskConfig(scenario=CORRIDOR, runs=1, odometry=wheel)
    built = build_graph(config, 0)
    assert built.sim.odometry is not None and built.sim.odometry.params == wheel
    sim = task_simulation(config, built, 0, built.sequence[0])
    assert sim.observe().motion is None  # nothing moved yet
    before = sim.true_pose
    sim.apply(("forward", 0.1))
    moved = sim.true_pose.x - before.x, sim.true_pose.y - before.y
    motion = sim.observe().motion
    assert motion.translation_measured and math.hypot(*moved) > 0.0
    # what the wheels measured is the move the agent made (to the odometer's 2 % and its noise)
    assert abs(motion.forward / math.hypot(*moved) - 1.0) < 0.06 and abs(motion.turn) < 0.01
    assert task_simulation(TaskConfig(scenario=CORRIDOR, runs=1), built, 0, 0).odometry is None

    parser = argparse.ArgumentParser()
    add_task_experiments(parser.add_subparsers(dest="experiment"))
    outs = {}
    for kind in ("none", "wheel"):
        out = tmp_path / kind
        args = parser.parse_args(["homing", "--scenario", CORRIDOR, "--runs", "1",
                                  "--odometry", kind, "--out", str(out)])  # fmt: skip
        assert args.func(args) == 0
        outs[kind] = json.loads((out / "homing.json").read_text())
    assert outs["none"]["parameters"]["odometry"] is None
    assert outs["wheel"]["parameters"]["odometry"]["kind"] == "wheel"
    # the model was given the measurements: it homed on other estimates
    assert outs["wheel"]["runs"][0]["final_error_bu"] != outs["none"]["runs"][0]["final_error_bu"]
