"""The drift and spacing experiments, kept short (a few hundred steps of the loop's route)."""

import json

import numpy as np
import pytest

from predinav.cli import main
from predinav.evaluation.trajectory import read_tum
from predinav.experiments.common import explore
from predinav.experiments.drift import DriftConfig, run_drift
from predinav.experiments.spacing import SpacingConfig, run_spacing


@pytest.fixture(scope="module")
def short_run():
    return explore("loop", seed=3, max_steps=260)


def test_exploration_tracks_and_builds_a_chain(short_run):
    r = short_run
    assert r.steps == 260 and r.ground_truth.shape == r.global_estimate.shape == (260, 3)
    # 260 steps north at 0.05 BU: 13 BU, a place cell every ~1.5 BU
    assert 7 <= len(r.graph) <= 11
    assert len(r.graph.edges()) == len(r.graph) - 1  # a chain, nothing recognised yet
    e = r.errors
    assert e.mean_position < 0.3 and e.max_position < 0.6 and e.mean_heading < 2.0
    # the first place cell was created at the start: its true origin is the start
    np.testing.assert_allclose(r.cell_true_origin[0], r.start_pose[:2], atol=1e-9)


def test_same_seed_same_run_bit_for_bit(short_run):
    again = explore("loop", seed=3, max_steps=260)
    assert np.array_equal(again.global_estimate, short_run.global_estimate)
    assert np.array_equal(again.local, short_run.local)
    assert again.events == short_run.events
    other = explore("loop", seed=4, max_steps=260)
    assert not np.array_equal(other.local, short_run.local)


def test_drift_result_json_shape():
    res = run_drift(DriftConfig(runs=2, seed=0, max_steps=120))
    doc = res.to_json()
    keys = {"seed", "mean_error_bu", "max_error_bu", "mean_heading_error_deg", "place_cells",
            "loop_closed", "closure_error_bu", "steps"}  # fmt: skip
    assert [r["seed"] for r in doc["runs"]] == [0, 1]
    assert all(keys <= set(r) for r in doc["runs"])
    s = doc["summary"]
    assert {"mean_error_bu", "max_error_bu", "closure_error_bu", "loop_closure_rate"} <= set(s)
    assert s["max_error_bu"] == max(r["max_error_bu"] for r in doc["runs"])
    assert s["loop_closure_rate"] == 0.0 and s["closure_error_bu"] is None  # 6 BU: no loop yet
    assert doc["parameters"]["angle_noise_deg"] == 0.5 and "model" in doc["parameters"]
    json.dumps(doc)


def test_drift_command_writes_json_figures_and_tum(tmp_path, capsys):
    out = tmp_path / "drift"
    code = main(["experiment", "drift", "--runs", "1", "--seed", "2", "--max-steps", "80",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    doc = json.loads((out / "drift.json").read_text())
    assert doc["runs"][0]["steps"] == 80
    for name in ("drift.png", "graph.png"):
        assert (out / name).stat().st_size > 10_000
    gt, est = read_tum(out / "gt-2.tum"), read_tum(out / "est-2.tum")
    assert len(gt) == len(est) == 80
    err = np.hypot(*(gt.xy - est.xy).T)
    assert np.max(err) == pytest.approx(doc["runs"][0]["max_error_bu"], abs=1e-6)
    assert "summary" in capsys.readouterr().out


def test_experiment_errors_are_one_line(capsys):
    assert main(["experiment", "drift", "--scenario", "nowhere", "--max-steps", "5"]) == 1
    assert "nowhere" in capsys.readouterr().err


def test_spacing_probe_precision_of_the_barycenter_falls_with_spacing():
    cfg = SpacingConfig(spacings=(0.1, 0.3), runs=0, probe_every=12.0, probe_repeats=6,
                        figure_spacings=(0.3,))  # fmt: skip
    res = run_spacing(cfg)
    assert [p.spacing for p in res.points] == [0.1, 0.3]
    assert res.activities[0.3].shape == (11, 11)
    for p in res.points:
        assert p.probe.n_probes >= 3 and p.probe.error_bu < 0.15
    # the paper's estimate (3 x 3 barycenter) is as coarse as the cells (Sec. 5.2)
    fine, coarse = res.points
    assert fine.probe.barycenter_error_bu < coarse.probe.barycenter_error_bu
    doc = res.to_json()
    assert {"spacing", "mean_error_bu", "noise_sensitivity_bu"} <= set(doc["spacings"][0])


def test_spacing_with_odometry_gives_its_drift_runs_the_measurements(tmp_path, capsys):
    from cli_errors import one_line_error

    from predinav.sim import OdometryParams

    base = dict(spacings=(0.3,), runs=1, probe_every=12.0, probe_repeats=3, max_steps=300,
                figure_spacings=(0.3,))  # fmt: skip
    vision = run_spacing(SpacingConfig(**base))
    fused = run_spacing(SpacingConfig(**base, odometry=OdometryParams.defaults("wheel")))
    # the probe takes no motion; the drift runs do
    assert fused.points[0].probe == vision.points[0].probe
    assert fused.points[0].mean_error_bu != vision.points[0].mean_error_bu
    assert fused.to_json()["parameters"]["odometry"]["kind"] == "wheel"
    assert vision.to_json()["parameters"]["odometry"] is None
    out = tmp_path / "o"
    one_line_error(capsys, ["experiment", "spacing", "--odometry-noise", "scale=0.1", "--out",
                            str(out)], "--odometry-noise needs --odometry")  # fmt: skip
    assert not out.exists()
    args = ["experiment", "spacing", "--spacings", "0.3", "--runs", "1", "--max-steps", "100",
            "--odometry", "imu", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    doc = json.loads((out / "spacing.json").read_text())
    assert doc["parameters"]["odometry"]["kind"] == "imu"
