"""Evaluation against ground truth: global estimates, errors, ATE / RPE, TUM trajectory files."""

from predinav.evaluation.trajectory import (
    Trajectory,
    TrajectoryError,
    align_se2,
    associate,
    ate,
    read_tum,
    rpe,
    trajectory_errors,
    write_tum,
)

__all__ = [
    "Trajectory",
    "TrajectoryError",
    "align_se2",
    "associate",
    "ate",
    "read_tum",
    "rpe",
    "trajectory_errors",
    "write_tum",
]
