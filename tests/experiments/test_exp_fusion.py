"""The fusion experiment: its flags (checked before any work, one line naming the flag), the
dead reckoning it compares with, the odometry's drift over a blind span and the recovery rule, a
run without odometry identical to the drift experiment's, and a tiny run writing fusion.json."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cli_errors import one_line_error

from predinav.cli import main
from predinav.commands import _args
from predinav.experiments.common import explore
from predinav.experiments.drift import DriftConfig, run_one
from predinav.experiments.fusion import (
    FusionConfig,
    odometry_drift,
    odometry_record,
    steps_to_recover,
    steps_to_relock,
)
from predinav.sim import BlindSpan, OdometryParams, load_scenario


@pytest.mark.parametrize(
    "command", [["experiment", "drift"], ["experiment", "fusion"], ["experiment", "generalise"]]
)
@pytest.mark.parametrize(
    ("flags", "needles"),
    [
        (["--odometry", "laser"], ["--odometry", "laser"]),
        (["--odometry", "wheel", "--odometry-noise", "scale=0.7"], ["--odometry-noise", "scale"]),
        (["--odometry", "wheel", "--odometry-noise", "speed=1"], ["--odometry-noise", "speed"]),
        (["--odometry", "wheel", "--odometry-noise", "turn=-1"], ["--odometry-noise", "turn"]),
        (["--odometry", "wheel", "--odometry-noise", "turn=x"], ["--odometry-noise", "'x'"]),
        (["--odometry", "wheel", "--odometry-noise", "bias=1,bias=2"], ["--odometry-noise"]),
        (["--odometry", "imu", "--odometry-noise", "scale=0.01"], ["--odometry-noise", "imu"]),
        (["--blind-from", "0", "--blind-steps", "5"], ["--blind-from", "got 0"]),
        (["--blind-from", "10", "--blind-steps", "-2"], ["--blind-steps"]),
        (["--blind-from", "10"], ["--blind-from needs --blind-steps"]),
        (["--blind-steps", "10"], ["--blind-steps needs --blind-from"]),
    ],
)
def test_bad_self_motion_flags_are_one_line_errors(capsys, tmp_path, command, flags, needles):
    one_line_error(capsys, [*command, *flags, "--out", str(tmp_path / "o")], *needles)


def test_noise_without_odometry_and_a_span_beyond_the_route_are_refused(capsys, tmp_path):
    out = str(tmp_path / "o")
    one_line_error(
        capsys,
        ["experiment", "drift", "--odometry-noise", "scale=0.01", "--out", out],
        "--odometry-noise needs --odometry",
    )
    one_line_error(
        capsys,
        ["experiment", "fusion", "--blind-from", "100000", "--blind-steps", "5", "--out", out],
        "--blind-from 100000",
        "views",
    )
    assert not (tmp_path / "o" / "fusion.json").exists()


def test_a_span_beyond_a_generated_worlds_route_is_refused_naming_the_world(capsys, tmp_path):
    from predinav.experiments.common import resolve_scenario
    from predinav.sim import route_steps

    sc = resolve_scenario("generate:maze:1")
    views = int(route_steps(sc.start, sc.waypoints, sc.speed, sc.turn_rate)) + 1
    out = str(tmp_path / "o")
    for command in ("fusion", "generalise"):
        one_line_error(
            capsys,
            ["experiment", command, "--kind", "maze", "--worlds", "1", "--seed", "1",
             "--odometry", "wheel", "--blind-from", str(views), "--blind-steps", "5",
             "--out", out],  # fmt: skip
            f"--blind-from {views}",
            sc.label,
        )
    assert not (tmp_path / "o").exists()


def test_odometry_noise_pairs_set_the_named_fields():
    values = _args.odometry_noise("scale=0.05, turn_floor=0.2,bias-walk=1e-4")
    assert values == {"scale_error": 0.05, "turn_floor_deg": 0.2, "bias_walk_deg": 1e-4}
    p = OdometryParams(kind="wheel", **values)
    assert p.scale_error == 0.05 and p.forward_noise == OdometryParams().forward_noise


def test_odometry_none_and_no_blind_flags_run_the_drift_experiment_as_before():
    # the flags' defaults ask for nothing: the config, hence drift.json, is the old one
    from predinav.cli import build_parser
    from predinav.commands.experiment import _params

    args = build_parser().parse_args(["experiment", "drift"])
    assert _args.odometry_config(args) == (None, None)
    cfg = DriftConfig(params=_params(args))
    assert "odometry" not in cfg.to_dict() and "blind" not in cfg.to_dict()
    with_odo = DriftConfig(odometry=OdometryParams(), blind=BlindSpan(5, 3)).to_dict()
    assert with_odo["odometry"]["scale_error"] == 0.02 and with_odo["blind"] == {
        "start": 5,
        "steps": 3,
    }


def test_dead_reckoning_chains_the_measurements_from_the_true_start():
    # the hook on views of a simulation with exact odometry: its path is the ground truth (to
    # rounding); with a 10 % scale error, on a straight leg, 10 % longer
    from types import SimpleNamespace

    from predinav.experiments.common import DeadReckoning
    from predinav.sim import Simulation

    scenario = load_scenario("loop")
    for scale in (0.0, 0.1):
        exact = OdometryParams.exact().to_dict()
        sim = Simulation(
            scenario, seed=0, odometry=OdometryParams(**{**exact, "scale_error": scale})
        )
        start = np.array([sim.true_pose.x, sim.true_pose.y, sim.true_pose.heading])
        hook = DeadReckoning(start, capacity=4)  # grows past its capacity
        follower = sim.route_follower()
        truth = []
        for _ in range(120):  # the first leg goes straight north from the start
            hook(SimpleNamespace(observation=sim.observe()), None)
            truth.append([sim.true_pose.x, sim.true_pose.y])
            sim.apply(follower.next_command(sim.true_pose))
        dr, truth = hook.poses, np.array(truth)
        assert dr.shape == (120, 3)
        travelled = truth - start[:2]
        np.testing.assert_allclose(dr[:, :2] - start[:2], (1 + scale) * travelled, atol=1e-9)


def test_the_odometry_record_is_the_dead_reckoning_without_a_map():
    from dataclasses import replace

    rec = explore("loop", seed=0, max_steps=60)
    assert rec.dead_reckoning is None
    with pytest.raises(Exception, match="odometry"):
        odometry_record(rec)
    odo = odometry_record(replace(rec, dead_reckoning=rec.ground_truth.copy()))
    assert odo.errors.max_position == 0.0 and odo.global_estimate.shape == (60, 3)
    assert len(odo.graph) == 0 and odo.recognitions == [] and np.all(odo.place_cell == -1)


def test_the_odometry_drift_over_a_span_is_the_relative_motion_error():
    # truth: a straight line east; the odometry reads 10 % long with a start offset that must
    # not count (only the movement over the span does)
    n = 50
    gt = np.stack([np.arange(n) * 0.1, np.zeros(n), np.zeros(n)], axis=1)
    dr = np.stack([5.0 + np.arange(n) * 0.11, 3.0 + np.zeros(n), np.zeros(n)], axis=1)
    span = BlindSpan(11, 20)  # from view 10 (before) to view 30 (last blind): 20 moves
    assert odometry_drift(gt, dr, span) == pytest.approx(20 * 0.01)
    # a heading error of the odometry's frame at the span's start does not count either
    rot = math.radians(30)
    c, s = math.cos(rot), math.sin(rot)
    turned = np.stack(
        [c * dr[:, 0] - s * dr[:, 1], s * dr[:, 0] + c * dr[:, 1], dr[:, 2] + rot], axis=1
    )
    assert odometry_drift(gt, turned, span) == pytest.approx(20 * 0.01)


def test_recovery_is_the_first_view_that_stays_within_the_band():
    ref = np.full(100, 0.2)
    err = np.full(100, 1.0)
    err[40:] = 0.23  # within the band: 0.2 + max(0.2 x 0.2, 0.05) = 0.25
    err[45] = 0.26  # one view outside 0.25 breaks the streak
    assert steps_to_recover(err, ref, 10, 1.2, 0.05, hold=20) == 36  # view 46 - 10
    assert steps_to_recover(err, ref, 10, 1.2, 0.05, hold=3) == 30  # views 40-44 hold 5 >= 3
    err2 = err.copy()
    err2[60] = np.nan  # a view without an estimate is outside the band: 50-59 hold 10 < 20
    assert steps_to_recover(err2, ref, 50, 1.2, 0.05, hold=20) == 11
    assert steps_to_recover(np.full(100, 1.0), ref, 10, 1.2, 0.05, hold=20) is None
    # the ratio wins when the reference is large: 1.2 x 2.0 = 2.4 > 2.05
    assert steps_to_recover(np.full(30, 2.3), np.full(30, 2.0), 0, 1.2, 0.05, hold=5) == 0


def test_relocking_is_the_first_recognition_of_a_known_place_after_the_stretch():
    events = [()] * 30
    events[5] = ("switched", "recognised")  # before the stretch's end: not counted
    events[12] = ("created",)
    events[17] = ("lost",)
    events[21] = ("relocalised",)
    events[25] = ("recognised",)
    assert steps_to_relock(events, 10) == 11  # the relocalisation at view 21
    assert steps_to_relock(events, 22) == 3
    assert steps_to_relock(events, 26) is None
    assert steps_to_relock(events, 5) == 0


def test_on_ground_already_mapped_the_fused_model_relocks_soon_after_the_dark():
    from pathlib import Path

    from predinav.experiments.fusion import run_fusion

    # twice around a small ring: the stretch lies early in the second lap, on mapped ground
    scenario = str(Path(__file__).parent / "two_laps.toml")
    config = FusionConfig(scenario=scenario, runs=1, blind=BlindSpan(450, 60))
    (run,) = run_fusion(config).runs
    fused = run.blind["fused"]
    assert fused["steps_to_relock"] is not None and 0 <= fused["steps_to_relock"] <= 100
    k = run.blind["start"] + run.blind["steps"] + fused["steps_to_relock"]
    events = run.modes["fused"].record.events
    assert "recognised" in events[k] or "relocalised" in events[k]
    assert not any("recognised" in e for e in events[run.blind["start"] : k])


def test_fusion_config_names_the_runs_and_checks_itself():
    cfg = FusionConfig(runs=3, seed=4)
    assert cfg.units() == [("loop", 4), ("loop", 5), ("loop", 6)]
    gen = FusionConfig(kinds=("rooms",), worlds=2, seed=7)
    assert gen.units() == [("generate:rooms:7", 7), ("generate:rooms:8", 8)]
    from predinav.model.params import ParameterError

    with pytest.raises(ParameterError, match="kinds"):
        FusionConfig(kinds=("caves",))
    with pytest.raises(ParameterError, match="recovery_ratio"):
        FusionConfig(recovery_ratio=0.5)


def test_vision_mode_is_the_drift_experiments_run():
    # the vision run of the fusion experiment is drift's run_one with nothing added, so its
    # figures are drift's
    cfg = FusionConfig(runs=1, max_steps=120)
    a = run_one(cfg.drift_config("loop", 0, None, None), 0)
    b = run_one(DriftConfig(runs=1, max_steps=120), 0)
    assert a.record.global_estimate.tobytes() == b.record.global_estimate.tobytes()


def test_a_tiny_fusion_run_writes_fusion_json_with_the_keys(tmp_path, capsys):
    out = tmp_path / "f"
    code = main(
        [
            "experiment",
            "fusion",
            "--runs",
            "2",
            "--max-steps",
            "260",
            "--blind-from",
            "150",
            "--blind-steps",
            "40",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    data = json.loads((out / "fusion.json").read_text())
    assert (out / "fusion.png").stat().st_size > 10_000
    drift_keys = {
        "mean_error_bu",
        "max_error_bu",
        "closure_error_bu",
        "loop_closure_rate",
        "mean_heading_error_deg",
        "recognition_precision",
        "global_estimate_pct",
    }
    assert set(data["summary"]) == {"vision", "odometry", "fused"}
    for mode in ("vision", "odometry", "fused"):
        assert drift_keys <= set(data["summary"][mode])
    assert [r["seed"] for r in data["runs"]] == [0, 1]
    run = data["runs"][0]
    assert {"vision", "odometry", "fused", "blind"} <= set(run)
    assert run["odometry"]["place_cells"] == 0 and run["fused"]["place_cells"] > 0
    # the fused run's filter reports the noise it measured; the other modes have none
    noise = run["fused"]["measured_noise"]
    assert set(noise) == {"view", "motion"} and all(len(v) == 3 for v in noise.values())
    assert "measured_noise" not in run["vision"] and "measured_noise" not in run["odometry"]
    assert run["blind"]["start"] == 150 and run["blind"]["odometry_drift_bu"] > 0
    for mode in ("vision", "odometry", "fused"):
        keys = {"error_at_start_bu", "error_at_end_bu", "steps_to_recover", "steps_to_relock"}
        assert keys <= set(run["blind"][mode])
    assert run["blind"]["odometry"]["steps_to_relock"] is None  # it has no map
    for mode in ("vision", "fused"):
        relock = [r["blind"][mode]["steps_to_relock"] for r in data["runs"]]
        assert data["summary"][mode]["relocked"] == sum(v is not None for v in relock)
    assert data["parameters"]["odometry"]["kind"] == "wheel"
    assert "fused beats both" in capsys.readouterr().out
