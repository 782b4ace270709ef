"""Our ATE / RPE equal evo's on the same TUM files (issue 6; evo: the optional ``eval`` extra)."""

from __future__ import annotations

import numpy as np
import pytest

from predinav.evaluation.trajectory import Trajectory, ate, read_tum, rpe, write_tum

evo_metrics = pytest.importorskip("evo.core.metrics")
evo_sync = pytest.importorskip("evo.core.sync")
evo_files = pytest.importorskip("evo.tools.file_interface")


def _pair(tmp_path, seed: int):
    rng = np.random.default_rng(seed)
    n = 600
    turn = np.convolve(rng.normal(0, 0.2, n), np.ones(9) / 9, mode="same")
    yaw = np.cumsum(turn)
    speed = rng.uniform(0.0, 0.4, n)  # uneven steps, some nearly still
    xy = np.cumsum(speed[:, None] * np.column_stack([np.cos(yaw), np.sin(yaw)]), axis=0)
    ref = Trajectory(np.arange(n) * 0.5, np.column_stack([xy, yaw]))
    # an estimate with a random-walk drift in position and heading, then moved rigidly
    dyaw = np.cumsum(rng.normal(0, 0.004, n))
    dxy = np.cumsum(rng.normal(0, 0.02, (n, 2)), axis=0)
    est = Trajectory(ref.t, np.column_stack([xy + dxy, yaw + dyaw])).transformed(0.8, (3.0, -2.0))
    write_tum(tmp_path / "ref.tum", ref)
    write_tum(tmp_path / "est.tum", est)
    return tmp_path / "ref.tum", tmp_path / "est.tum"


@pytest.mark.parametrize("seed", [0, 1])
def test_ate_equals_evo(tmp_path, seed: int) -> None:
    ref_path, est_path = _pair(tmp_path, seed)
    ours = ate(read_tum(ref_path), read_tum(est_path))
    traj_ref = evo_files.read_tum_trajectory_file(str(ref_path))
    traj_est = evo_files.read_tum_trajectory_file(str(est_path))
    traj_ref, traj_est = evo_sync.associate_trajectories(traj_ref, traj_est)
    traj_est.align(traj_ref, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((traj_ref, traj_est))
    theirs = ape.get_statistic(evo_metrics.StatisticsType.rmse)
    assert ours.rmse > 0.1  # a real error, not a trivial zero
    assert ours.rmse == pytest.approx(theirs, rel=1e-6)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("delta", [2.0, 10.0])
def test_rpe_equals_evo(tmp_path, seed: int, delta: float) -> None:
    ref_path, est_path = _pair(tmp_path, seed)
    ours = rpe(read_tum(ref_path), read_tum(est_path), delta=delta)
    traj_ref = evo_files.read_tum_trajectory_file(str(ref_path))
    traj_est = evo_files.read_tum_trajectory_file(str(est_path))
    traj_ref, traj_est = evo_sync.associate_trajectories(traj_ref, traj_est)
    for relation, value in (
        (evo_metrics.PoseRelation.translation_part, ours.trans_pct * delta / 100.0),
        (evo_metrics.PoseRelation.rotation_angle_deg, ours.rot_deg_per_m * delta),
    ):
        metric = evo_metrics.RPE(relation, delta=delta, delta_unit=evo_metrics.Unit.meters,
                                 rel_delta_tol=0.1, all_pairs=True, pairs_from_reference=True)
        metric.process_data((traj_ref, traj_est))
        assert len(metric.error) == ours.pairs.shape[0]
        assert value > 0
        assert value == pytest.approx(metric.get_statistic(evo_metrics.StatisticsType.mean),
                                      rel=1e-6)
