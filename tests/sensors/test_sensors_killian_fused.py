"""``predinav dataset killian --odometry``: the model fed with the log's odometry as well, on a
slice of the log cut at test time."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from predinav.experiments.killian import KillianConfig, run, track_scans, write_outputs
from predinav.sensors.killian import load_killian
from predinav.sensors.scan import RangeScan

N = 300
TIMING = {"seconds", "realtime_factor", "cpu_seconds", "realtime_factor_cpu"}


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return load_killian(scans=N, cache_dir=tmp_path_factory.mktemp("cache"), method="gauss-newton")


@pytest.fixture(scope="module")
def plain(log):
    return run(KillianConfig(scans=N), log=log)


@pytest.fixture(scope="module")
def both(log):
    return run(KillianConfig(scans=N, odometry=True), log=log)


def _untimed(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in TIMING}


def test_without_odometry_there_is_no_fused_run(plain, tmp_path) -> None:
    assert plain.fused is None and plain.dead_reckoned == 0
    s = plain.summary()
    assert "fused" not in s and "fused_run" not in s and "odometry" not in s["config"]
    files = write_outputs(plain, tmp_path)
    assert "est_fused" not in files and not (tmp_path / "est-fused.tum").exists()


def test_the_scans_only_run_is_unchanged_by_the_fused_one(plain, both) -> None:
    a, b = plain.summary(), both.summary()
    assert b["model"] == a["model"]
    assert _untimed(b).keys() - _untimed(a).keys() == {"fused", "fused_run"}
    for key in _untimed(a):
        if key != "config":
            assert b[key] == a[key], key
    assert np.array_equal(both.estimate.poses, plain.estimate.poses)
    assert np.array_equal(both.closures, plain.closures)


def test_the_fused_section_has_the_model_keys_and_is_scored_alike(both, log) -> None:
    s = both.summary()
    assert set(s["fused"]) == set(s["model"])
    assert set(s["fused"]["loop_closures"]) == set(s["model"]["loop_closures"])
    fused = both.fused
    assert fused is not None and fused.fused is None
    # the fused section is the fused run's own scores, by the same code as the model's
    assert s["fused"] == fused.scores()
    from predinav.evaluation.trajectory import ate

    assert s["fused"]["ate_rmse_m"] == pytest.approx(ate(log.reference, fused.estimate).rmse)
    assert s["fused_run"]["estimated_scans"] == len(fused.estimate)
    assert s["fused_run"]["realtime_factor"] == pytest.approx(log.duration / fused.seconds)
    assert s["config"]["odometry"]["source"].startswith("the log's sequential edges")
    # the noise the filter measured, as the fused Navigator reports it (scales of 3 axes)
    noise = s["fused_run"]["measured_noise"]
    assert set(noise) == {"view", "motion"} and all(len(v) == 3 for v in noise.values())
    assert all(0.01 <= x <= 100.0 for v in noise.values() for x in v)
    assert noise["view"][0] == noise["view"][1] and noise["motion"][0] == noise["motion"][1]
    assert both.measured_noise is None  # the scans-only run has no self-motion to measure
    # the first estimate is anchored at the reference start pose, like the model's
    assert np.allclose(fused.estimate.poses[0], log.reference.poses[0], atol=1e-9)


def test_the_fused_run_is_deterministic(both, log) -> None:
    again = run(KillianConfig(scans=N, odometry=True), log=log)
    assert np.array_equal(again.fused.estimate.poses, both.fused.estimate.poses)
    assert np.array_equal(again.fused.closures, both.fused.closures)


def test_scans_with_nothing_seen_are_dead_reckoned_on_the_odometry(log) -> None:
    # six scans with no return at all, right after the first: the sensor's calibration (bias,
    # scale) has not been touched by any match yet, so dead reckoning is the raw odometry
    blank = set(range(1, 7))
    scans = []
    for k in range(N):
        s = log.scan(k)
        if k in blank:
            s = RangeScan(s.angles, np.full_like(s.ranges, log.max_range), s.max_range,
                          s.timestamp)
        scans.append(s)
    tracking = track_scans(scans, motions=log.self_motions)
    # every blank scan, and the matches the fusion's gate refused
    assert tracking.dead_reckoned >= len(blank) and tracking.no_estimate == 0
    # across the blank scans the pose follows the odometry: the same displacement, turned by
    # the model's heading offset from the log's frame
    k0, k1 = min(blank) - 1, max(blank)
    assert tracking.cell[k0] == tracking.cell[k1]  # no place cell made while blind
    odo = log.odometry.poses
    offset = tracking.local[k0, 2] - odo[k0, 2]
    c, s = np.cos(offset), np.sin(offset)
    d = odo[k1, :2] - odo[k0, :2]
    assert np.hypot(*d) > 1.0  # the robot moved while blind
    expected = tracking.local[k0, :2] + np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
    assert np.allclose(tracking.local[k1, :2], expected, atol=1e-9)
    from predinav.evaluation.trajectory import wrap_angle

    assert wrap_angle(tracking.local[k1, 2] - (odo[k1, 2] + offset)) == pytest.approx(0, abs=1e-9)
    # without the odometry the same scans have no estimate
    plain = track_scans(scans)
    assert plain.no_estimate == len(blank) and plain.dead_reckoned == 0


def test_motions_and_scans_must_match_in_number(log) -> None:
    from predinav.errors import DatasetError

    with pytest.raises(DatasetError, match="differ in number"):
        track_scans([log.scan(k) for k in range(5)], motions=log.self_motions[:4])


def test_fusion_on_the_slice_does_better_than_the_scans_alone(both) -> None:
    s = both.summary()
    m, f = s["model"], s["fused"]
    assert f["rpe_trans_pct"] < m["rpe_trans_pct"]
    assert f["ate_rmse_m"] < m["ate_rmse_m"]
    assert s["fused_run"]["no_estimate_scans"] == 0
    lc = f["loop_closures"]
    assert lc["found"] == lc["true_positive"]


def test_cli_prints_the_fused_row(tmp_path, log, both, monkeypatch, capsys) -> None:
    from predinav import cli
    from predinav.experiments import killian as experiment
    from predinav.sensors import killian as killian_mod

    calls = {}
    monkeypatch.setattr(killian_mod, "load_killian", lambda **kw: log)

    def fake_run(config, log=None, progress=None):
        calls["config"] = config
        return both

    monkeypatch.setattr(experiment, "run", fake_run)
    out_dir = tmp_path / "k"
    code = cli.main(["dataset", "killian", "--scans", str(N), "--odometry", "--out",
                     str(out_dir), "--quiet"])
    assert code == 0 and calls["config"].odometry is True
    out = capsys.readouterr().out
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines()
            if line.split() and line.split()[0] in ("model", "fused", "odometry")}
    s = both.summary()
    assert float(rows["fused"][0]) == pytest.approx(s["fused"]["rpe_trans_pct"], abs=0.006)
    assert float(rows["fused"][2]) == pytest.approx(s["fused"]["ate_rmse_m"], abs=0.006)
    assert "loop closures (fused)" in out
    written = json.loads((out_dir / "killian.json").read_text())
    assert set(written["fused"]) == set(written["model"])
    assert (out_dir / "est-fused.tum").is_file()
    # the figure draws the fourth line
    from PIL import Image

    img = np.asarray(Image.open(out_dir / "killian.png").convert("RGB")).astype(int)
    rgb = np.array([0xC8, 0x00, 0x8C])
    assert np.any(np.abs(img - rgb).sum(axis=2) < 30)


def test_cli_without_odometry_draws_no_fused_line(tmp_path, log, plain, monkeypatch) -> None:
    from PIL import Image

    from predinav.commands.dataset import write_outputs as write_with_figure

    files = write_with_figure(plain, tmp_path)
    img = np.asarray(Image.open(files["figure"]).convert("RGB")).astype(int)
    rgb = np.array([0xC8, 0x00, 0x8C])
    assert not np.any(np.abs(img - rgb).sum(axis=2) < 30)
    # and with a fused run of its own (here the same run twice) it does
    files = write_with_figure(replace(plain, fused=plain), tmp_path / "f")
    img = np.asarray(Image.open(files["figure"]).convert("RGB")).astype(int)
    assert np.any(np.abs(img - rgb).sum(axis=2) < 30)
