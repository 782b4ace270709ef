"""CARMEN ``ROBOTLASER1`` log lines (the laser messages of CARMEN logs and of the g2o datasets).

The format (CARMEN logger, one message per line, whitespace separated)::

    ROBOTLASER1 laser_type start_angle field_of_view angular_resolution maximum_range accuracy
        remission_mode num_readings [range_readings] num_remissions [remission_values]
        laser_pose_x laser_pose_y laser_pose_theta robot_pose_x robot_pose_y robot_pose_theta
        laser_tv laser_rv forward_safety_dist side_safety_dist turn_axis
        timestamp hostname logger_timestamp

Angles in rad, lengths in metres; beam i has the bearing ``start_angle + i * angular_resolution``.
Readings at or above ``maximum_range`` mean no return.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from predinav.errors import DatasetError
from predinav.evaluation.trajectory import se2_relative
from predinav.sensors.scan import RangeScan, ScanError

TAG = "ROBOTLASER1"


@dataclass(frozen=True, eq=False)
class RobotLaserMessage:
    """One ``ROBOTLASER1`` message: the scan and the poses and motion logged with it."""

    scan: RangeScan
    laser_pose: np.ndarray  # (3,) x, y, theta of the scanner in the log's world frame
    robot_pose: np.ndarray  # (3,) x, y, theta of the robot
    translational_velocity: float
    rotational_velocity: float
    hostname: str
    logger_timestamp: float

    @property
    def laser_offset(self) -> np.ndarray:
        """The scanner's pose in the robot frame (3,): robot^-1 * laser."""
        return se2_relative(self.robot_pose, self.laser_pose)


def parse_robotlaser1(line: str, where: str = "ROBOTLASER1 line") -> RobotLaserMessage:
    """Parse one ``ROBOTLASER1`` line; a malformed line raises DatasetError naming ``where``."""
    tok = line.split()
    if not tok or tok[0] != TAG:
        raise DatasetError(f"{where}: not a {TAG} line")
    try:
        start, fov, res, max_range, _accuracy = (float(v) for v in tok[2:7])
        n = int(tok[8])
        if n < 0:
            raise ValueError("negative number of readings")
        ranges = np.array(tok[9:9 + n], dtype=np.float64)
        if ranges.size != n:
            raise ValueError(f"{n} readings announced, {ranges.size} present")
        k = 9 + n
        n_rem = int(tok[k])
        if n_rem < 0:
            raise ValueError("negative number of remissions")
        remissions = np.array(tok[k + 1:k + 1 + n_rem], dtype=np.float64)
        k += 1 + n_rem
        rest = tok[k:]
        if len(rest) != 14:
            raise ValueError(f"{len(rest)} fields after the readings, expected 14 "
                             "(poses, velocities, safety distances, turn axis, timestamps, host)")
        laser_pose = np.array(rest[0:3], dtype=np.float64)
        robot_pose = np.array(rest[3:6], dtype=np.float64)
        tv, rv = float(rest[6]), float(rest[7])
        timestamp = float(rest[11])
        hostname = rest[12]
        logger_timestamp = float(rest[13])
    except (ValueError, IndexError) as exc:
        raise DatasetError(f"{where}: malformed {TAG} message ({exc})") from exc
    del fov  # implied by start, resolution and the number of readings
    try:
        scan = RangeScan.from_sweep(start, res, ranges, max_range, timestamp=timestamp,
                                    intensities=remissions if n_rem == n else None)
    except ScanError as exc:
        raise DatasetError(f"{where}: {exc}") from exc
    return RobotLaserMessage(scan, laser_pose, robot_pose, tv, rv, hostname, logger_timestamp)


def read_robotlaser1(lines: Iterable[str], source: str = "<log>") -> list[RobotLaserMessage]:
    """Every ``ROBOTLASER1`` message of a CARMEN log (other lines are not laser messages)."""
    out = []
    for number, line in enumerate(lines, start=1):
        if line.startswith(TAG):
            out.append(parse_robotlaser1(line, f"{source}:{number}"))
    return out
