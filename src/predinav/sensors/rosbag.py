"""ROS 2 ``sensor_msgs/msg/LaserScan`` messages from rosbag2 files, with the ``rosbags`` library.

``rosbags`` (pure Python, no ROS installation needed) is an optional dependency: install it with
``pip install 'predinav[ros]'``. Beam i of a LaserScan has the bearing
``angle_min + i * angle_increment``; readings outside ``[range_min, range_max]`` (and inf / NaN,
the REP 117 "no return" values) are no hit; the timestamp is the header stamp.

Garbage is refused with DatasetError naming the bag, the message's index and topic, and the
field: a message the deserialiser cannot decode, a non-finite or impossible beam geometry
(``angle_min``, ``angle_increment``, beams spanning more than a full turn, ``range_min`` /
``range_max``), a header stamp outside the ROS time range or earlier than the previous
message's, non-finite intensities, and a bag without a single LaserScan message. Ranges keep the
REP 117 conventions: inf, -inf and NaN readings are allowed and mean no hit.
"""

from __future__ import annotations

import math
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


_FULL_TURN = 2.0 * math.pi + 1e-6


def _field(msg: object, name: str) -> float:
    value = msg
    for part in name.split("."):
        value = getattr(value, part)
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ScanError(f"field {name} is {value!r}, not a number") from None


def laserscan_to_scan(msg: object) -> RangeScan:
    """A deserialised LaserScan message as a :class:`RangeScan` (ScanError naming the field of
    a value no scanner reports)."""
    ranges = np.asarray(msg.ranges, dtype=np.float64)  # type: ignore[attr-defined]
    intensities = np.asarray(msg.intensities, dtype=np.float64)  # type: ignore[attr-defined]
    angle_min = _field(msg, "angle_min")
    increment = _field(msg, "angle_increment")
    range_min, range_max = _field(msg, "range_min"), _field(msg, "range_max")
    sec, nanosec = _field(msg, "header.stamp.sec"), _field(msg, "header.stamp.nanosec")
    for name, value in (("angle_min", angle_min), ("angle_increment", increment),
                        ("range_min", range_min), ("range_max", range_max)):
        if not math.isfinite(value):
            raise ScanError(f"field {name} is {value!r}, not a finite number")
    if ranges.ndim != 1 or ranges.size == 0:
        raise ScanError("field ranges is empty: a scan without beams")
    if increment == 0.0 and ranges.size > 1:
        raise ScanError(f"field angle_increment is 0 for {ranges.size} beams")
    if abs(increment) * (ranges.size - 1) > _FULL_TURN or abs(angle_min) > _FULL_TURN:
        raise ScanError(
            f"fields angle_min {angle_min:g} and angle_increment {increment:g} rad for "
            f"{ranges.size} beams: the beams span more than a full turn"
        )
    if not 0 <= range_min < range_max:
        raise ScanError(
            f"fields range_min {range_min:g} and range_max {range_max:g}: need "
            "0 <= range_min < range_max"
        )
    if not (0 <= nanosec < 1e9 and abs(sec) < 2**32):
        raise ScanError(f"field header.stamp ({sec:g} s, {nanosec:g} ns) is not a ROS time")
    if intensities.size == ranges.size and not np.all(np.isfinite(intensities)):
        bad = int(np.flatnonzero(~np.isfinite(intensities))[0])
        raise ScanError(f"field intensities[{bad}] is {intensities[bad]!r}, not finite")
    return RangeScan.from_sweep(
        angle_min, increment, ranges, max_range=range_max, min_range=range_min,
        timestamp=sec + 1e-9 * nanosec,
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
        raise DatasetError(f"{path}: cannot open rosbag2: {_one_line(exc)}") from None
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
        previous = -math.inf
        number = -1
        messages = reader.messages(connections=conns)
        while True:
            try:
                conn, _t, raw = next(messages)
            except StopIteration:
                break
            except Exception as exc:  # a corrupt storage file: rosbags' or sqlite's own errors
                raise DatasetError(
                    f"{path}: cannot read message {number + 1}: {_one_line(exc)}"
                ) from None
            number += 1
            try:
                msg = typestore.deserialize_cdr(raw, conn.msgtype)
            except Exception as exc:  # the deserialiser raises whatever the bytes provoke
                raise DatasetError(
                    f"{path}: message {number} on {conn.topic}: not a valid {LASERSCAN} "
                    f"({type(exc).__name__}: {_one_line(exc)})"
                ) from None
            try:
                scan = laserscan_to_scan(msg)
            except ScanError as exc:
                raise DatasetError(f"{path}: message {number} on {conn.topic}: {exc}") from None
            if scan.timestamp < previous:
                raise DatasetError(
                    f"{path}: message {number} on {conn.topic}: field header.stamp "
                    f"{scan.timestamp!r} is earlier than the previous message's {previous!r}"
                )
            previous = scan.timestamp
            yield scan
        if number < 0:
            raise DatasetError(f"{path}: no LaserScan message on {', '.join(topics)}")
    finally:
        reader.close()


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 200 else text[:197] + "..."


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
