"""Fuzz the readers: CARMEN ROBOTLASER1 logs, g2o pose graphs, rosbag2 LaserScan messages and
the Killian loader, from random bytes and from valid input with tokens and bytes replaced."""

from __future__ import annotations

import sqlite3
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from fuzz_common import FUZZ, assert_one_line
from hypothesis import given
from hypothesis import strategies as st

from predinav.errors import DatasetError
from predinav.sensors.carmen import read_carmen_log
from predinav.sensors.g2o import parse_g2o
from predinav.sensors.scan import ScanError


def _laser(ranges, t, start=-1.5708, res=0.017453) -> str:
    fields = ["ROBOTLASER1", "0", str(start), str(res * len(ranges)), str(res), "50.0", "0.1",
              "0", str(len(ranges)), *map(str, ranges), "0", "1.0", "2.0", "0.5", "1.0", "2.0",
              "0.5", "0.3", "0.01", "0", "0", "0", str(t), "host", str(t + 0.1)]  # fmt: skip
    return " ".join(fields)


LOG = [_laser([1.0, 2.0, 3.0, 50.0], 10.0 + k) for k in range(3)]
G2O = [
    "VERTEX_SE2 0 0 0 0", _laser([1.0, 2.0, 3.0], 1.0),
    "VERTEX_SE2 1 1 0 0.1", _laser([1.5, 2.0, 3.0], 2.0),
    "VERTEX_SE2 2 2 0.1 0.2", _laser([2.0, 2.0, 3.0], 3.0),
    "EDGE_SE2 0 1 1 0 0.1 100 0 0 100 0 1000",
    "EDGE_SE2 1 2 1 0.1 0.1 100 0 0 100 0 1000",
    "EDGE_SE2 0 2 2 0.1 0.2 50 0 0 50 0 500",
]  # fmt: skip

tokens = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "1e999", "-1e999", "0", "-1", "1e308", "-0", "",
                     "9" * 400, "x", "1.5", "4294967296", "ROBOTLASER1", "#", "\x00"]),
    st.floats(allow_nan=True).map(repr), st.integers(-(10**20), 10**20).map(str),
    st.text(max_size=6),
)  # fmt: skip


@st.composite
def mutated_lines(draw, lines):
    out = [line.split(" ") for line in lines]
    for _ in range(draw(st.integers(1, 4))):
        row = draw(st.integers(0, len(out) - 1))
        action = draw(st.sampled_from(["replace", "delete", "insert", "drop_line", "dup_line"]))
        tok = out[row]
        if action == "replace" and tok:
            tok[draw(st.integers(0, len(tok) - 1))] = draw(tokens)
        elif action == "delete" and tok:
            del tok[draw(st.integers(0, len(tok) - 1))]
        elif action == "insert":
            tok.insert(draw(st.integers(0, len(tok))), draw(tokens))
        elif action == "drop_line" and len(out) > 1:
            del out[row]
        elif action == "dup_line":
            out.insert(row, list(tok))
    return [" ".join(t) for t in out]


def _check_messages(msgs) -> None:
    prev = -np.inf
    for m in msgs:
        s = m.scan
        assert len(s) >= 1 and np.all(np.isfinite(s.angles)) and np.all(np.isfinite(s.ranges))
        assert np.isfinite(s.max_range) and s.max_range > 0 and np.isfinite(s.timestamp)
        assert np.all(np.isfinite(m.laser_pose)) and np.all(np.isfinite(m.robot_pose))
        assert np.isfinite(m.translational_velocity) and np.isfinite(m.rotational_velocity)
        assert s.timestamp >= prev
        prev = s.timestamp


def _carmen(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "log.clf"
        path.write_bytes(data)
        try:
            msgs = read_carmen_log(path)
        except DatasetError as exc:
            assert_one_line(exc)
        else:
            assert msgs
            _check_messages(msgs)
        assert path.read_bytes() == data


@FUZZ
@given(st.binary(max_size=3000))
def test_carmen_random_bytes(data):
    _carmen(data)


@FUZZ
@given(mutated_lines(LOG))
def test_carmen_mutated_log(lines):
    _carmen("\n".join(lines).encode("utf-8", "surrogatepass"))


def _g2o(lines) -> None:
    try:
        g = parse_g2o(lines, "graph.g2o")
    except DatasetError as exc:
        assert_one_line(exc)
        return
    graph = g.graph
    assert graph.ids.size >= 1 and np.all(np.isfinite(graph.poses))
    assert np.all(np.isfinite(graph.measurements)) and np.all(np.isfinite(graph.information))
    if len(graph.edges):
        assert np.all(np.linalg.eigvalsh(graph.information) > 0)
    _check_messages(g.lasers)


@FUZZ
@given(mutated_lines(G2O))
def test_g2o_mutated(lines):
    _g2o(lines)


@FUZZ
@given(st.lists(st.text(max_size=80), max_size=20))
def test_g2o_random_lines(lines):
    _g2o(lines)


@FUZZ
@given(mutated_lines(G2O))
def test_killian_loader_on_mutated_files(lines):
    """The Killian loader reads any g2o file given to it (here a small one, not the log)."""
    from predinav.sensors.killian import load_killian

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "k.g2o"
        data = "\n".join(lines).encode("utf-8", "surrogatepass")
        path.write_bytes(data)
        try:
            log = load_killian(path=path, cache_dir=False, method="gauss-newton")
        except DatasetError as exc:
            assert_one_line(exc)
        else:
            assert len(log) >= 2 and np.all(np.isfinite(log.reference.poses))
            assert np.all(np.diff(log.timestamps) >= 0)
        assert path.read_bytes() == data


# rosbag2 -------------------------------------------------------------------------------------
floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0]))
floats32 = st.floats(allow_nan=True, allow_infinity=True, width=32)


@FUZZ
@given(st.fixed_dictionaries({
    "angle_min": floats, "angle_increment": floats, "range_min": floats, "range_max": floats,
    "sec": st.integers(-(2**40), 2**40), "nanosec": st.integers(-10, 2**32),
    "ranges": st.lists(floats32, max_size=20), "intensities": st.lists(floats32, max_size=20),
}))  # fmt: skip
def test_laserscan_fields(f):
    from predinav.sensors.rosbag import laserscan_to_scan

    stamp = SimpleNamespace(sec=f["sec"], nanosec=f["nanosec"])
    msg = SimpleNamespace(header=SimpleNamespace(stamp=stamp), angle_min=f["angle_min"],
                          angle_increment=f["angle_increment"], range_min=f["range_min"],
                          range_max=f["range_max"], ranges=np.array(f["ranges"], np.float32),
                          intensities=np.array(f["intensities"], np.float32))  # fmt: skip
    try:
        with np.errstate(over="ignore"):
            scan = laserscan_to_scan(msg)
    except ScanError as exc:
        assert_one_line(exc)
    else:
        assert len(scan) >= 1 and np.all(np.isfinite(scan.angles))
        assert np.isfinite(scan.timestamp) and 0 <= scan.min_range < scan.max_range


_TEMPLATE: list[Path] = []


def _bag_template() -> Path:
    """A fresh copy of a three-message bag (written once: writing one takes a quarter second)."""
    import shutil

    if not _TEMPLATE:
        import atexit

        _TEMPLATE.append(_write_bag())
        atexit.register(shutil.rmtree, _TEMPLATE[0].parent, True)
    d = Path(tempfile.mkdtemp(prefix="predinav-fuzz-bag-"))
    return Path(shutil.copytree(_TEMPLATE[0], d / "bag"))


def _write_bag() -> Path:
    from predinav.sensors import RangeScan
    from predinav.sensors.rosbag import write_rosbag_scans

    d = Path(tempfile.mkdtemp(prefix="predinav-fuzz-bag-"))
    angles = np.radians(np.arange(-90.0, 90.0, 2.0))
    scans = [RangeScan(angles, np.full(angles.size, 2.0 + k), 30.0, timestamp=50.0 + k)
             for k in range(3)]  # fmt: skip
    return write_rosbag_scans(d / "bag", scans)


@FUZZ
@given(st.integers(0, 2), st.lists(st.tuples(st.integers(0, 2000), st.integers(0, 255)),
                                   max_size=6), st.integers(0, 2000))  # fmt: skip
def test_rosbag_corrupted_messages(which, flips, cut):
    pytest.importorskip("rosbags")
    import shutil

    from predinav.sensors.rosbag import read_rosbag_scans

    template = _bag_template()
    try:
        db = next(template.glob("*.db3"))
        con = sqlite3.connect(db)
        rowid, data = con.execute(
            "SELECT id, data FROM messages ORDER BY timestamp LIMIT 1 OFFSET ?", (which,)
        ).fetchone()
        data = bytearray(data)
        for pos, value in flips:
            if pos < len(data):
                data[pos] = value
        con.execute("UPDATE messages SET data = ? WHERE id = ?", (bytes(data[:cut]), rowid))
        con.commit()
        con.close()
        before = db.read_bytes()
        try:
            scans = read_rosbag_scans(template)
        except DatasetError as exc:
            assert_one_line(exc)
        else:
            assert len(scans) == 3
            assert all(np.isfinite(s.timestamp) for s in scans)
        assert db.read_bytes() == before
    finally:
        shutil.rmtree(template.parent, ignore_errors=True)
