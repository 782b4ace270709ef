"""RatInABox as a source of motion (optional extra): the Sargolini replay and random foraging."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest

from predinav.cli import main
from predinav.errors import DependencyMissing
from predinav.model.params import NavigatorParams
from predinav.motion import track_motion
from predinav.sim import load_scenario


def test_missing_ratinabox_gives_the_install_hint(monkeypatch):
    from predinav.motion import sources

    real = importlib.import_module

    def fake(name, *args, **kwargs):
        if name == "ratinabox":
            raise ImportError("No module named 'ratinabox'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(sources.importlib, "import_module", fake)
    with pytest.raises(DependencyMissing, match=r"pip install \"predinav\[ratinabox\]\""):
        sources.load_sargolini()


def test_sargolini_data_as_shipped():
    pytest.importorskip("ratinabox")
    from predinav.motion import load_sargolini

    traj = load_sargolini()
    assert traj.t.shape == (29800,) and traj.pos.shape == (29800, 2)
    assert traj.t[0] == 0.0 and traj.t[-1] == pytest.approx(599.64)
    dt = np.diff(traj.t)
    assert np.median(dt) == pytest.approx(0.02) and np.mean(dt > 0.021) < 0.005  # 50 Hz, few gaps
    assert traj.pos.min() > 0.0 and traj.pos.max() < 1.0  # the 1 m box


def test_foraging_is_seeded_free_and_leaves_numpy_global_state_alone():
    pytest.importorskip("ratinabox")
    from predinav.motion import FollowerParams, FreeSpace, foraging_path, free_path

    arena = load_scenario("arena")
    before = np.random.get_state()[1].copy()  # noqa: NPY002 - checking RatInABox's global use
    a, _ = foraging_path(arena.world, arena.radius, 4.0, seed=5)
    b, _ = foraging_path(arena.world, arena.radius, 4.0, seed=5)
    c, _ = foraging_path(arena.world, arena.radius, 4.0, seed=6)
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (200, 2)
    fp = FollowerParams()
    space = FreeSpace(arena.world, arena.radius, fp.margin, fp.grid_resolution)
    path = free_path(space, a, arena.speed)
    assert all(arena.world.is_free(x, y, arena.radius) for x, y in path)


def test_sargolini_replay_tracks_end_to_end():
    pytest.importorskip("ratinabox")
    from predinav.motion import track_motion
    from predinav.motion.sources import box_mapping, load_sargolini

    arena = load_scenario("arena")
    result = track_motion(arena, "sargolini", steps=400, seed=0)
    rec = result.record
    assert rec.steps == 400
    # the agent starts where the rat started, scaled onto the arena
    start = box_mapping(arena.world, arena.radius).to_world(load_sargolini().pos[0])
    assert np.hypot(*(rec.ground_truth[0, :2] - start)) < 0.3  # within the 0.2 s smoothing
    # it moved like the rat, in free space, and the model tracked it
    assert result.path_length_bu > 10.0 and result.rat_seconds > 2.0
    assert all(arena.world.is_free(x, y, arena.radius) for x, y, _ in rec.ground_truth)
    s = result.summary()
    assert s["place_cells"] >= 3
    # measured 0.03 BU (0.30 BU with an earlier model); the bound leaves room for model changes
    assert np.isfinite(s["mean_error_bu"]) and s["mean_error_bu"] < 0.75
    assert s["global_estimate_pct"] == 100.0  # no link was removed in this slice


def test_track_command_writes_its_outputs(tmp_path, capsys):
    pytest.importorskip("ratinabox")
    out = tmp_path / "out"
    assert (
        main(["track", "arena", "--motion", "sargolini", "--steps", "150", "--out", str(out)]) == 0
    )
    text = capsys.readouterr().out
    assert "tracking error: mean" in text
    data = json.loads((out / "track.json").read_text())
    assert data["steps"] == 150 and data["motion"] == "sargolini"
    assert data["config"]["angle_noise_deg"] == 0.5
    assert data["config"]["model"] == json.loads(json.dumps(NavigatorParams().to_dict()))
    gt = [ln for ln in (out / "gt.tum").read_text().splitlines() if not ln.startswith("#")]
    assert len(gt) == 150
    assert (out / "track.png").read_bytes().startswith(b"\x89PNG")


def test_track_runs_and_records_the_parameters_set(tmp_path, capsys):
    argv = ["track", "arena", "--motion", "sargolini", "--steps", "150"]
    out = tmp_path / "out"
    assert main([*argv, "--set", "graph.drift_bound=0.6", "--out", str(out)]) == 0
    data = json.loads((out / "track.json").read_text())
    assert data["config"]["model"]["graph"]["drift_bound"] == 0.6
    # the run is the one the library gives with those parameters
    from dataclasses import replace

    params = NavigatorParams()
    params = replace(params, graph=replace(params.graph, drift_bound=0.6))
    want = track_motion("arena", "sargolini", 150, 0, params=params).summary()
    assert data["mean_error_bu"] == want["mean_error_bu"]


def test_track_with_a_map_file_keeps_the_graph(tmp_path, capsys):
    pytest.importorskip("ratinabox")
    from predinav.store import MapStore

    path = tmp_path / "rat.map"
    assert (
        main(["track", "arena", "--motion", "sargolini", "--steps", "120", "--map", str(path)]) == 0
    )
    with MapStore.open(path, readonly=True) as store:
        info = store.info()
        first = store.load_graph()
    assert info.place_cells >= 2 and info.state["step"] == 119
    # the same start again: the navigator resumes at the first place cell and reuses the map
    assert (
        main(["track", "arena", "--motion", "sargolini", "--steps", "120", "--map", str(path)]) == 0
    )
    with MapStore.open(path, readonly=True) as store:
        again = store.info().place_cells
    assert again <= info.place_cells + 1 and len(first) == info.place_cells


def test_track_makes_a_new_map_with_the_turn_it_is_given_and_keeps_an_old_maps(tmp_path, capsys):
    pytest.importorskip("ratinabox")
    from predinav.store import MapStore

    path = tmp_path / "rat.map"
    args = ["track", "arena", "--motion", "sargolini", "--steps", "40", "--map", str(path)]
    assert main([*args, "--renew-turn", "0"]) == 0
    with MapStore.open(path, readonly=True) as store:
        assert store.params.renew_turn_deg is None  # 0: the paper's place cells
    assert main([*args, "--renew-turn", "0"]) == 0  # the same again is fine
    assert main([*args, "--renew-turn", "45"]) == 1
    assert "--renew-turn 45: a map keeps the parameters it was made with" in capsys.readouterr().err
    with MapStore.open(path) as store:  # the refused run left the map closed, unchanged
        assert store.params.renew_turn_deg is None


def test_track_with_odometry_scores_the_dead_reckoning_beside_the_estimate(tmp_path, capsys):
    pytest.importorskip("ratinabox")
    out = tmp_path / "out"
    args = ["track", "arena", "--motion", "sargolini", "--steps", "300", "--out", str(out)]
    exact_but_scale = "scale=0.1,forward=0,forward-floor=0,turn=0,turn-floor=0,bias=0,bias-walk=0"
    assert main([*args, "--odometry", "wheel", "--odometry-noise", exact_but_scale]) == 0
    assert "odometry alone (dead reckoning): mean" in capsys.readouterr().out
    data = json.loads((out / "track.json").read_text())
    assert data["config"]["odometry"]["kind"] == "wheel"
    assert data["config"]["odometry"]["scale_error"] == 0.1
    # only a 10 % scale error: dead reckoning puts the agent at start + 1.1 (truth - start)
    gt = np.array([[float(v) for v in ln.split()[1:3]]
                   for ln in (out / "gt.tum").read_text().splitlines() if not ln.startswith("#")])
    expected = 0.1 * float(np.hypot(*(gt[-1] - gt[0])))
    assert data["odometry_final_error_bu"] == pytest.approx(expected, abs=2e-3)
    assert data["mean_error_bu"] < data["odometry_mean_error_bu"]
    assert isinstance(data["dead_reckoned_steps"], int)


def test_track_refuses_odometry_noise_without_odometry(capsys):
    assert main(["track", "arena", "--odometry-noise", "scale=0.1"]) != 0
    assert "--odometry-noise needs --odometry" in capsys.readouterr().err


def test_track_makes_a_new_map_with_the_refinement_it_is_given_and_keeps_an_old_maps(
    tmp_path, capsys
):
    pytest.importorskip("ratinabox")
    from predinav.store import MapStore

    path = tmp_path / "rat.map"
    args = ["track", "arena", "--motion", "sargolini", "--steps", "40", "--map", str(path)]
    assert main([*args, "--refine-steps", "8"]) == 0
    with MapStore.open(path, readonly=True) as store:
        assert store.params.graph.refine_steps == 8  # saved with the map's parameters
    assert main([*args, "--refine-steps", "8"]) == 0  # the same again is fine
    assert main([*args, "--refine-steps", "0"]) == 1
    assert "--refine-steps 0: a map keeps the parameters it was made with" in (
        capsys.readouterr().err
    )
