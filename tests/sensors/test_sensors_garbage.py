"""The readers refuse garbage, naming the file, the line (or message) and the field: non-finite
values, impossible beam geometry, time running backwards, files with nothing to read, corrupted
rosbag messages; a stored context longer than max_cues is not cut silently."""

from __future__ import annotations

import sqlite3
import warnings

import numpy as np
import pytest
from test_sensors_logs import robotlaser_line

from predinav.errors import ContextTruncatedWarning, DatasetError
from predinav.sensors import RangeScan
from predinav.sensors.carmen import read_carmen_log, read_robotlaser1
from predinav.sensors.g2o import parse_g2o

GOOD = robotlaser_line([1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        (" 2.0 3.0 ", " nan 3.0 ", r"range_readings\[1\]"),
        (" 2.0 3.0 ", " inf 3.0 ", r"range_readings\[1\]"),
        (" 1.0 2.0 0.5 1.0 2.0 0.5 ", " 1.0 nan 0.5 1.0 2.0 0.5 ", r"laser_pose\[1\]"),
        (" 1.0 2.0 0.5 0.3 ", " 1.0 2.0 inf 0.3 ", r"robot_pose\[2\]"),
        (" 0.3 0.01 ", " 1e999 0.01 ", "laser_tv"),
        (" 0.3 0.01 ", " 0.3 -inf ", "laser_rv"),
        (" 1000.25 ", " nan ", "timestamp"),
        (" 50.0 ", " inf ", "maximum_range"),
        ("ROBOTLASER1 0 -1.570796 ", "ROBOTLASER1 0 nan ", "start_angle"),
    ],
)
def test_non_finite_carmen_fields_are_refused(old, new, field):
    assert old in GOOD
    with pytest.raises(DatasetError, match=field) as info:
        read_robotlaser1(["# log", GOOD.replace(old, new, 1)], "log.clf")
    assert str(info.value).startswith("log.clf:2: ") and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("line", "needle"),
    [
        (robotlaser_line([1.0, 2.0, 3.0], res=0.0), "angular_resolution is 0"),
        (robotlaser_line([1.0] * 400, res=0.017453), "more than a full turn"),
        (robotlaser_line([]), "num_readings is 0"),
        (robotlaser_line([1.0, 2.0], max_range=-1.0), "maximum_range must be > 0"),
        (robotlaser_line([1.0, -2.0]), "negative"),
    ],
)
def test_impossible_beam_geometry_is_refused(line, needle):
    with pytest.raises(DatasetError, match=needle) as info:
        read_robotlaser1([line], "log.clf")
    assert "log.clf:1" in str(info.value)


def test_time_running_backwards_is_refused():
    lines = [robotlaser_line([1.0], t=10.0), robotlaser_line([1.0], t=10.0),
             robotlaser_line([1.0], t=9.5)]  # fmt: skip
    with pytest.raises(DatasetError, match="log.clf:3: .*timestamp 9.5 is earlier"):
        read_robotlaser1(lines, "log.clf")
    assert len(read_robotlaser1(lines[:2], "log.clf")) == 2  # equal times are fine


@pytest.mark.parametrize(
    "content",
    [b"", b"\x00\x01\x02\xff" * 64, bytes(np.random.default_rng(0).integers(0, 256, 4096,
                                                                               dtype=np.uint8)),
     b"# only comments\nODOM 1 2 3\n", b"ROBOTLASER1\x00 0 1 2\n"],
)
def test_a_log_with_nothing_to_read_is_refused(tmp_path, content):
    path = tmp_path / "log.clf"
    path.write_bytes(content)
    with pytest.raises(DatasetError) as info:
        read_carmen_log(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and "\n" not in msg
    assert any(w in msg for w in ("no ROBOTLASER1", "not a text file", "malformed"))


def test_a_carmen_log_file_reads(tmp_path):
    path = tmp_path / "log.clf"
    path.write_text("# CARMEN\n" + GOOD + "\n" + robotlaser_line([4.0], t=1001.0) + "\n")
    msgs = read_carmen_log(path)
    assert [m.scan.ranges.tolist() for m in msgs] == [[1.0, 2.0, 3.0], [4.0]]


G2O = ["VERTEX_SE2 0 0 0 0", "VERTEX_SE2 1 1 0 0", "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1"]


@pytest.mark.parametrize(
    ("k", "old", "new", "needle"),
    [
        (1, "1 0 0", "nan 0 0", "VERTEX_SE2 field x"),
        (1, "1 0 0", "1 0 inf", "VERTEX_SE2 field theta"),
        (2, "1 0 0 1", "1 0 1e400 1", "EDGE_SE2 field dtheta"),
        (2, "1 0 0 1 0 0 1 0 1", "1 0 0 1 nan 0 1 0 1", "EDGE_SE2 field I12"),
        (2, "1 0 0 1 0 0 1 0 1", "1 0 0 1 0 0 0 0 1", "not positive definite"),
        (2, "1 0 0 1 0 0 1 0 1", "1 0 0 1e308 1e308 0 1e308 0 1", "not positive definite"),
        (1, "VERTEX_SE2 1", "VERTEX_SE2 99999999999999999999", "out of range"),
        (2, "EDGE_SE2 0 1", "EDGE_SE2 0 1.5", "malformed EDGE_SE2 field j"),
    ],
)
def test_g2o_garbage_is_refused(k, old, new, needle):
    lines = list(G2O)
    assert old in lines[k]
    lines[k] = lines[k].replace(old, new, 1)
    with pytest.raises(DatasetError, match=needle) as info:
        parse_g2o(lines, "graph.g2o")
    assert str(info.value).startswith(f"graph.g2o:{k + 1}: ")


def test_g2o_laser_time_running_backwards_is_refused():
    lines = ["VERTEX_SE2 0 0 0 0", robotlaser_line([1.0], t=5.0),
             "VERTEX_SE2 1 1 0 0", robotlaser_line([1.0], t=4.0)]  # fmt: skip
    with pytest.raises(DatasetError, match="graph.g2o:4: .*earlier"):
        parse_g2o(lines, "graph.g2o")


@pytest.mark.parametrize("lines", [[], ["# nothing"], ["VERTEX_SE2 0 0 0 0", "VERTEX_SE2 0 1 0 0"]])
def test_g2o_with_nothing_to_read_or_twice_the_same_vertex(lines):
    with pytest.raises(DatasetError, match="no VERTEX_SE2|declared twice"):
        parse_g2o(lines, "graph.g2o")


def test_killian_file_with_nothing_readable(tmp_path):
    from predinav.sensors.killian import load_killian

    for content in (b"", b"\x89PNG\r\n\x1a\n" + bytes(range(256)), b"PK\x03\x04broken zip"):
        path = tmp_path / "k.g2o"
        path.write_bytes(content)
        with pytest.raises(DatasetError) as info:
            load_killian(path=path, cache_dir=False)
        assert str(path) in str(info.value) and "\n" not in str(info.value)


# rosbag2 ---------------------------------------------------------------------------------------
def _bag(tmp_path, scans=None):
    from predinav.sensors.rosbag import write_rosbag_scans

    angles = np.radians(np.arange(-90.0, 90.0, 1.0))
    scans = scans or [RangeScan(angles, np.full(angles.size, 3.0), 50.0, timestamp=100.0 + k)
                      for k in range(4)]  # fmt: skip
    return write_rosbag_scans(tmp_path / "bag", scans)


def _rows(bag):
    db = next(bag.glob("*.db3"))
    return db, sqlite3.connect(db)


def test_a_corrupted_rosbag_message_names_the_message(tmp_path):
    pytest.importorskip("rosbags")
    from predinav.sensors.rosbag import read_rosbag_scans

    bag = _bag(tmp_path)
    db, con = _rows(bag)
    (rowid, data), *_ = con.execute("SELECT id, data FROM messages ORDER BY timestamp LIMIT 1 "
                                    "OFFSET 2").fetchall()  # fmt: skip
    con.execute("UPDATE messages SET data = ? WHERE id = ?", (data[:37], rowid))
    con.commit()
    con.close()
    with pytest.raises(DatasetError, match="message 2 on /scan: not a valid") as info:
        read_rosbag_scans(bag)
    assert str(bag) in str(info.value) and "\n" not in str(info.value)


def _patched_bag(tmp_path, **fields):
    """A one-message bag whose LaserScan has ``fields`` replaced (serialised with rosbags)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.LATEST)
    t = ts.types
    base = dict(
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=10, nanosec=0),
                                        frame_id="laser"),
        angle_min=-1.0, angle_max=1.0, angle_increment=0.01, time_increment=0.0, scan_time=0.0,
        range_min=0.1, range_max=30.0, ranges=np.full(201, 2.0, np.float32),
        intensities=np.zeros(0, np.float32),
    )  # fmt: skip
    stamps = fields.pop("stamps", None)
    base.update(fields)
    path = tmp_path / "patched"
    with Writer(path, version=8) as w:
        conn = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        for k, sec in enumerate(stamps or [10]):
            base["header"] = t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=0), frame_id="laser"
            )
            msg = t["sensor_msgs/msg/LaserScan"](**base)
            w.write(conn, k, ts.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
    return path


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ({"angle_min": float("nan")}, "field angle_min is nan"),
        ({"angle_increment": float("inf")}, "field angle_increment is inf"),
        ({"angle_increment": 0.0}, "angle_increment is 0"),
        ({"angle_increment": 0.5}, "more than a full turn"),
        ({"range_max": float("nan")}, "field range_max"),
        ({"range_min": 40.0}, "range_min 40 and range_max 30"),
        ({"ranges": np.zeros(0, np.float32)}, "field ranges is empty"),
        ({"intensities": np.full(201, np.nan, np.float32)}, r"field intensities\[0\]"),
        ({"stamps": [10, 12, 11]}, "message 2 on /scan: field header.stamp"),
    ],
)
def test_rosbag_garbage_is_refused(tmp_path, fields, needle):
    pytest.importorskip("rosbags")
    from predinav.sensors.rosbag import read_rosbag_scans

    bag = _patched_bag(tmp_path, **fields)
    with pytest.raises(DatasetError, match=needle) as info:
        read_rosbag_scans(bag)
    assert str(bag) in str(info.value) and "\n" not in str(info.value)


def test_rosbag_keeps_rep_117_no_return_values(tmp_path):
    pytest.importorskip("rosbags")
    from predinav.sensors.rosbag import read_rosbag_scans

    ranges = np.full(201, 2.0, np.float32)
    ranges[[0, 1, 2]] = [np.inf, -np.inf, np.nan]
    (scan,) = read_rosbag_scans(_patched_bag(tmp_path, ranges=ranges))
    assert scan.hit.tolist()[:4] == [False, False, False, True]


def test_an_empty_bag_is_refused(tmp_path):
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from predinav.sensors.rosbag import read_rosbag_scans

    ts = get_typestore(Stores.LATEST)
    with Writer(tmp_path / "empty", version=8) as w:
        w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
    with pytest.raises(DatasetError, match="no LaserScan message"):
        read_rosbag_scans(tmp_path / "empty")


# a stored context beyond max_cues --------------------------------------------------------------
def test_a_stored_context_beyond_max_cues_warns():
    from dataclasses import replace

    from predinav.experiments.killian import building_params, stored_context, stored_scan_params

    angles = np.radians(np.arange(-90.0, 90.0, 1.0))
    scan = RangeScan(angles, 5.0 / np.maximum(np.cos(angles), 0.2), 50.0)  # a long flat wall
    params = building_params()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        n = len(stored_context(scan, stored_scan_params(), params, 7))  # under the cap: silent
    assert 10 < n < params.place_cell.max_cues
    small = replace(params, place_cell=replace(params.place_cell, max_cues=n - 1))
    with pytest.warns(ContextTruncatedWarning, match=f"scan 7: .* {n} cues, more than .* {n - 1}"):
        assert len(stored_context(scan, stored_scan_params(), small, 7)) == n
