"""ROS 2 ``sensor_msgs/msg/LaserScan`` messages from rosbag2 files, with the ``rosbags`` library.

``rosbags`` (pure Python, no ROS installation needed) is an optional dependency: install it with
``pip install 'predinav[ros]'``. Beam i of a LaserScan has the bearing
``angle_min + i * angle_increment``; readings outside ``[range_min, range_max]`` (and inf / NaN,
the REP 117 "no return" values) are no hit; the timestamp is the header stamp.
"""

from __future__ import annotations

from collections.abc import Iterator
from os import PathLike
from pathlib import Path

import numpy as np

from predinav.errors import DatasetError, DependencyMissing
from predinav.sensors.scan import RangeScan, ScanError

LASERSCAN = "sensor_msgs/msg/LaserScan"


def _rosbags():
    try:
        from rosbags.rosbag2 import Reader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise DependencyMissing(
            "reading rosbag2 files needs the rosbags library: pip install 'predinav[ros]'"
        ) from exc
    return Reader, get_typestore(Stores.LATEST)


def laserscan_to_scan(msg: object) -> RangeScan:
    """A deserialised LaserScan message as a :class:`RangeScan`."""
    ranges = np.asarray(msg.ranges, dtype=np.float64)  # type: ignore[attr-defined]
    intensities = np.asarray(msg.intensities, dtype=np.float64)  # type: ignore[attr-defined]
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return RangeScan.from_sweep(
        float(msg.angle_min), float(msg.angle_increment), ranges,  # type: ignore[attr-defined]
        max_range=float(msg.range_max),  # type: ignore[attr-defined]
        min_range=float(msg.range_min),  # type: ignore[attr-defined]
        timestamp=float(stamp.sec) + 1e-9 * float(stamp.nanosec),
        intensities=intensities if intensities.size == ranges.size else None,
    )


def iter_rosbag_scans(path: str | PathLike[str], topic: str | None = None
                      ) -> Iterator[RangeScan]:
    """The LaserScan messages of a rosbag2 directory, in log order.

    ``topic`` selects one topic; by default the bag must have exactly one LaserScan topic.
    """
    reader_cls, typestore = _rosbags()
    path = Path(path)
    try:
        reader = reader_cls(path)
        reader.open()
    except Exception as exc:  # rosbags raises its own ReaderError and OSError subclasses
        raise DatasetError(f"{path}: cannot open rosbag2: {exc}") from exc
    try:
        conns = [c for c in reader.connections if c.msgtype == LASERSCAN]
        topics = sorted({c.topic for c in conns})
        if topic is not None:
            conns = [c for c in conns if c.topic == topic]
            if not conns:
                raise DatasetError(f"{path}: no LaserScan topic {topic!r} (LaserScan topics: "
                                   f"{', '.join(topics) or 'none'})")
        elif len(topics) != 1:
            raise DatasetError(f"{path}: {len(topics)} LaserScan topics "
                               f"({', '.join(topics) or 'none'}): choose one with topic=")
        for number, (conn, _t, raw) in enumerate(reader.messages(connections=conns)):
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            try:
                yield laserscan_to_scan(msg)
            except ScanError as exc:
                raise DatasetError(f"{path}: message {number} on {conn.topic}: {exc}") from exc
    finally:
        reader.close()


def read_rosbag_scans(path: str | PathLike[str], topic: str | None = None) -> list[RangeScan]:
    """Every LaserScan of a rosbag2 directory (see :func:`iter_rosbag_scans`)."""
    return list(iter_rosbag_scans(path, topic))


def write_rosbag_scans(path: str | PathLike[str], scans: list[RangeScan], topic: str = "/scan",
                       frame_id: str = "laser") -> Path:
    """Write scans as LaserScan messages into a new rosbag2 directory (sqlite3 storage).

    The scans must have evenly spaced beams (a LaserScan stores angle_min and angle_increment).
    """
    from rosbags.rosbag2 import Writer

    _, typestore = _rosbags()
    types = typestore.types
    path = Path(path)
    with Writer(path, version=8) as writer:
        conn = writer.add_connection(topic, LASERSCAN, typestore=typestore)
        for k, scan in enumerate(scans):
            inc = np.diff(scan.angles)
            if inc.size and np.ptp(inc) > 1e-9 * max(1.0, float(np.abs(inc).max())):
                raise ScanError(f"scan {k}: beams are not evenly spaced; a LaserScan needs them")
            sec = int(np.floor(scan.timestamp))
            nanosec = min(int(round((scan.timestamp - sec) * 1e9)), 999_999_999)
            header = types["std_msgs/msg/Header"](
                stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                frame_id=frame_id,
            )
            ranges = np.where(scan.hit, scan.ranges, np.inf).astype(np.float32)
            intensities = (scan.intensities if scan.intensities is not None
                           else np.zeros(0)).astype(np.float32)
            msg = types[LASERSCAN](
                header=header, angle_min=float(scan.angles[0]),
                angle_max=float(scan.angles[-1]),
                angle_increment=float(inc[0]) if inc.size else 0.0, time_increment=0.0,
                scan_time=0.0, range_min=scan.min_range, range_max=scan.max_range,
                ranges=ranges, intensities=intensities,
            )
            stamp_ns = sec * 1_000_000_000 + nanosec
            writer.write(conn, stamp_ns, typestore.serialize_cdr(msg, LASERSCAN))
    return path
