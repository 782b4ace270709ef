"""CARMEN ``ROBOTLASER1`` log lines (the laser messages of CARMEN logs and of the g2o datasets).

The format (CARMEN logger, one message per line, whitespace separated)::

    ROBOTLASER1 laser_type start_angle field_of_view angular_resolution maximum_range accuracy
        remission_mode num_readings [range_readings] num_remissions [remission_values]
        laser_pose_x laser_pose_y laser_pose_theta robot_pose_x robot_pose_y robot_pose_theta
        laser_tv laser_rv forward_safety_dist side_safety_dist turn_axis
        timestamp hostname logger_timestamp

Angles in rad, lengths in metres; beam i has the bearing ``start_angle + i * angular_resolution``.
Readings at or above ``maximum_range`` mean no return.

Garbage is refused, naming the file, the line and the field: a value that is not a finite number
(CARMEN writes no NaN or inf: a missed beam reads ``maximum_range``), a beam geometry no scanner
has (no readings, a zero or non-finite resolution, beams spanning more than a full turn), a
timestamp earlier than the previous message's, and a log with no ``ROBOTLASER1`` message at all.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from predinav.errors import DatasetError
from predinav.evaluation.trajectory import se2_relative
from predinav.sensors.scan import RangeScan, ScanError

TAG = "ROBOTLASER1"

_FULL_TURN = 2.0 * math.pi + 1e-6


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


def _finite(where: str, field: str, values: np.ndarray | float) -> None:
    arr = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))[0]
        at = f"[{bad}]" if arr.ndim else ""
        raise DatasetError(
            f"{where}: {TAG} field {field}{at} is {arr.ravel()[bad]!r}, not a finite number"
        )


def parse_robotlaser1(line: str, where: str = "ROBOTLASER1 line") -> RobotLaserMessage:
    """Parse one ``ROBOTLASER1`` line; a malformed line raises DatasetError naming ``where``."""
    tok = line.split()
    if not tok or tok[0] != TAG:
        raise DatasetError(f"{where}: not a {TAG} line")
    try:
        start, fov, res, max_range, _accuracy = (float(v) for v in tok[2:7])
        if len(tok) < 9:
            raise ValueError("the line ends before num_readings")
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
        if remissions.size != n_rem:
            raise ValueError(f"{n_rem} remissions announced, {remissions.size} present")
        k += 1 + n_rem
        rest = tok[k:]
        if len(rest) != 14:
            raise ValueError(f"{len(rest)} fields after the readings, expected 14 "
                             "(poses, velocities, safety distances, turn axis, timestamps, host)")
        laser_pose = np.array(rest[0:3], dtype=np.float64)
        robot_pose = np.array(rest[3:6], dtype=np.float64)
        tv, rv = float(rest[6]), float(rest[7])
        safety = np.array(rest[8:11], dtype=np.float64)
        timestamp = float(rest[11])
        hostname = rest[12]
        logger_timestamp = float(rest[13])
    except (ValueError, IndexError) as exc:
        raise DatasetError(f"{where}: malformed {TAG} message ({exc})") from None
    for field, value in (
        ("start_angle", start), ("field_of_view", fov), ("angular_resolution", res),
        ("maximum_range", max_range), ("accuracy", _accuracy), ("range_readings", ranges),
        ("remission_values", remissions), ("laser_pose", laser_pose),
        ("robot_pose", robot_pose), ("laser_tv", tv), ("laser_rv", rv),
        ("safety distances and turn axis", safety), ("timestamp", timestamp),
        ("logger_timestamp", logger_timestamp),
    ):
        _finite(where, field, value)
    if n == 0:
        raise DatasetError(f"{where}: {TAG} field num_readings is 0: a scan without beams")
    if res == 0.0 and n > 1:
        raise DatasetError(f"{where}: {TAG} field angular_resolution is 0 for {n} beams")
    if abs(res) * (n - 1) > _FULL_TURN or abs(fov) > _FULL_TURN or abs(start) > _FULL_TURN:
        raise DatasetError(
            f"{where}: {TAG} beam geometry spans more than a full turn (start_angle {start:g}, "
            f"field_of_view {fov:g}, angular_resolution {res:g} rad for {n} beams)"
        )
    if not max_range > 0:
        raise DatasetError(f"{where}: {TAG} field maximum_range must be > 0, got {max_range:g}")
    try:
        scan = RangeScan.from_sweep(start, res, ranges, max_range, timestamp=timestamp,
                                    intensities=remissions if n_rem == n else None)
    except ScanError as exc:
        raise DatasetError(f"{where}: {exc}") from None
    return RobotLaserMessage(scan, laser_pose, robot_pose, tv, rv, hostname, logger_timestamp)


def read_robotlaser1(lines: Iterable[str], source: str = "<log>") -> list[RobotLaserMessage]:
    """Every ``ROBOTLASER1`` message of a CARMEN log (other lines are not laser messages).

    DatasetError if there is none, or if a message's timestamp is earlier than the previous
    one's."""
    out = []
    previous = -math.inf
    for number, line in enumerate(lines, start=1):
        if line.startswith(TAG):
            msg = parse_robotlaser1(line, f"{source}:{number}")
            if msg.scan.timestamp < previous:
                raise DatasetError(
                    f"{source}:{number}: {TAG} field timestamp {msg.scan.timestamp!r} is earlier "
                    f"than the previous message's {previous!r}: time must not run backwards"
                )
            previous = msg.scan.timestamp
            out.append(msg)
    if not out:
        raise DatasetError(f"{source}: no {TAG} message found: not a CARMEN laser log")
    return out


def read_carmen_log(path: str | os.PathLike[str]) -> list[RobotLaserMessage]:
    """Every ``ROBOTLASER1`` message of the CARMEN log file at ``path`` (a text file)."""
    path = Path(path)
    try:
        if not path.is_file():
            raise DatasetError(f"{path}: not a file")
        data = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetError(
            f"{path}: not a text file (byte {exc.start} is not UTF-8): not a CARMEN log"
        ) from None
    if "\x00" in text:
        raise DatasetError(f"{path}: not a text file (it holds NUL bytes): not a CARMEN log")
    return read_robotlaser1(text.splitlines(), str(path))
