"""``predinav dataset killian`` and its runner on a short slice of the log (cut at test time)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from predinav.evaluation.trajectory import ate, read_tum, rpe
from predinav.experiments.killian import KillianConfig, _recall, run, write_outputs
from predinav.sensors.killian import load_killian

N = 120
KEYS = {"rpe_trans_pct", "rpe_rot_deg_per_m", "ate_rmse_m"}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def log(cache):
    return load_killian(scans=N, cache_dir=cache, method="gauss-newton")


@pytest.fixture(scope="module")
def result(log):
    return run(KillianConfig(scans=N), log=log)


def test_summary_has_the_keys_of_issue_7(result, log) -> None:
    s = result.summary()
    for key in ("scans", "place_cells", "seconds", "realtime_factor", "model", "odometry"):
        assert key in s
    assert s["scans"] == N
    assert KEYS <= set(s["model"]) and KEYS <= set(s["odometry"])
    assert set(s["model"]["loop_closures"]) == {"found", "true_positive", "precision", "recall"}
    assert s["place_cells"] == len(result.place_cells) >= 1
    assert s["seconds"] > 0
    assert s["realtime_factor"] == pytest.approx(log.duration / s["seconds"])
    # the odometry figures are those of the log's own odometry against the reference
    assert s["odometry"]["ate_rmse_m"] == pytest.approx(ate(log.reference, log.odometry).rmse)
    assert s["odometry"]["rpe_trans_pct"] == pytest.approx(
        rpe(log.reference, log.odometry, 10.0).trans_pct)
    assert 0.0 < s["odometry"]["rpe_trans_pct"] < 2.0  # scan-matched odometry, ~0.7 % here


def test_model_saw_only_scans_and_estimates_every_scan_or_says_so(result) -> None:
    # every scan has a global estimate unless the model reported none or its cell is cut off
    assert len(result.estimate) + result.no_estimate <= N
    assert len(result.estimate) >= 1
    assert np.all(np.isin(result.estimate.t, result.log.timestamps))
    # the first estimate is anchored at the reference start pose
    assert np.allclose(result.estimate.poses[0], result.log.reference.poses[0], atol=1e-9)


def test_closures_are_judged_by_the_reference(result) -> None:
    ref = result.log.reference.xy
    for (j, k), true in zip(result.closures, result.closure_true, strict=True):
        assert j <= k
        assert bool(true) == (np.linalg.norm(ref[j] - ref[k]) <= 2.0)


def test_recall_counts_loop_edges_joined_by_true_closures() -> None:
    from types import SimpleNamespace

    from predinav.evaluation.trajectory import Trajectory

    # a path out and back along x: scan k at x = k for k < 10, then x = 19 - k
    x = np.array([k if k < 10 else 19 - k for k in range(20)], dtype=float)
    ref = Trajectory(np.arange(20.0), np.column_stack([x, np.zeros(20), np.zeros(20)]))
    edges = np.array([[0, 19], [2, 17], [5, 14], [8, 11]])  # the log's loop edges: same places
    fake = SimpleNamespace(reference=ref, loop_edges=edges)
    assert _recall(fake, np.array([[2, 17]]), 0.5) == 0.25  # joins exactly one edge
    assert _recall(fake, np.array([[17, 2]]), 0.5) == 0.25  # in either order
    assert _recall(fake, np.array([[2, 18]]), 2.0) == 0.5  # within 2 m of (2, 17) and (0, 19)
    assert _recall(fake, np.array([[2, 3]]), 0.5) == 0.0  # not a loop edge's pair of places
    assert _recall(fake, np.zeros((0, 2), dtype=np.int64), 2.0) == 0.0


def test_write_outputs(result, tmp_path) -> None:
    files = write_outputs(result, tmp_path / "data")
    # the experiment writes the data only; the figure is the CLI's
    assert "figure" not in files and not (tmp_path / "data" / "killian.png").exists()
    s = json.loads(files["json"].read_text())
    assert s["scans"] == N and set(s["model"]) >= KEYS
    est = read_tum(files["est"])
    assert len(est) == len(result.estimate)
    assert np.allclose(est.xy, result.estimate.xy, atol=1e-6)
    ref = read_tum(files["ref"])
    assert np.allclose(ref.xy, result.log.reference.xy, atol=1e-6)
    odo = read_tum(files["odometry"])
    assert len(odo) == N
    from PIL import Image

    from predinav.commands.dataset import write_outputs as write_with_figure

    files = write_with_figure(result, tmp_path / "out")
    assert files["figure"] == tmp_path / "out" / "killian.png"
    assert {f.name for f in (tmp_path / "data").iterdir()} | {"killian.png"} == {
        f.name for f in (tmp_path / "out").iterdir()
    }
    img = np.asarray(Image.open(files["figure"]).convert("RGB")).astype(int)
    assert img.shape[0] > 500 and img.shape[1] > 500
    # the three trajectories' colours are drawn
    for colour in ("#222222", "#e07b00", "#00a0c8"):
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
        assert np.any(np.abs(img - rgb).sum(axis=2) < 30), colour


def test_cli_dataset_killian(tmp_path, log, result, monkeypatch, capsys) -> None:
    from predinav import cli
    from predinav.experiments import killian as experiment
    from predinav.sensors import killian as killian_mod

    # the CLI's own wiring: it loads the log, runs, writes and prints (loading and running are
    # tested above; here they hand back the slice and its result)
    calls = {}

    def fake_load(**kw):
        calls["load"] = kw
        return log

    def fake_run(config, log=None, progress=None):
        calls["config"] = config
        return result

    monkeypatch.setattr(killian_mod, "load_killian", fake_load)
    monkeypatch.setattr(experiment, "run", fake_run)
    code = cli.main(["dataset", "killian", "--scans", str(N), "--out", str(tmp_path / "k"),
                     "--detector", "perception", "--spacing", "0.4", "--quiet"])
    assert code == 0
    assert calls["load"]["scans"] == N
    assert calls["config"].scan.detector == "perception"
    assert calls["config"].params.grid_modules[0].spacing == 0.4
    out = capsys.readouterr().out
    assert "place cells" in out and "odometry" in out and "loop closures" in out
    s = json.loads((tmp_path / "k" / "killian.json").read_text())
    assert s["scans"] == N
    assert (tmp_path / "k" / "est.tum").is_file() and (tmp_path / "k" / "killian.png").is_file()
    assert cli.main(["dataset", "killian", "--scans", "1"]) == 1
    err = capsys.readouterr().err
    assert "--scans" in err and "in 2.." in err and "got 1" in err


def test_the_model_tracks_the_first_300_scans_from_the_scans_alone(cache) -> None:
    """The figures of issue 7 on a slice: 3.1 %, 0.26 deg/m, 0.65 m and 1 true closure of 1
    measured (the whole log: see the README)."""
    log = load_killian(scans=300, cache_dir=cache, method="gauss-newton")
    result = run(KillianConfig(scans=300), log=log)
    s = result.summary()
    assert s["no_estimate_scans"] == 0 and s["estimated_scans"] == 300
    assert s["model"]["rpe_trans_pct"] < 6.0
    assert s["model"]["rpe_rot_deg_per_m"] < 0.6
    assert s["model"]["ate_rmse_m"] < 2.0
    ratio = result.estimate.path_length / log.reference.path_length
    assert 0.97 < ratio < 1.03  # the movement along corridors is not lost
    lc = s["model"]["loop_closures"]
    assert lc["found"] == lc["true_positive"]  # every closure found is true
