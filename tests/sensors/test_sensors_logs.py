"""CARMEN ROBOTLASER1 lines, g2o pose graphs and their least-squares optimum, rosbag2 scans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from predinav.errors import DatasetError
from predinav.evaluation.trajectory import se2_compose, se2_relative, wrap_angle
from predinav.sensors import RangeScan
from predinav.sensors.carmen import parse_robotlaser1, read_robotlaser1
from predinav.sensors.g2o import _problem, optimize, parse_g2o


def robotlaser_line(ranges, start=-1.570796, res=0.017453, max_range=50.0, remissions=(),
                    pose=(1.0, 2.0, 0.5), t=1000.25) -> str:
    fields = ["ROBOTLASER1", "0", f"{start}", f"{res * len(ranges)}", f"{res}", f"{max_range}",
              "0.1", "0", str(len(ranges)), *map(str, ranges), str(len(remissions)),
              *map(str, remissions), *map(str, pose), *map(str, pose),
              "0.3", "0.01", "0", "0", "0", f"{t}", "host", "12.5"]
    return " ".join(fields)


def test_parse_robotlaser1() -> None:
    msg = parse_robotlaser1(robotlaser_line([1.0, 2.0, 51.0], remissions=(5, 6, 7)))
    scan = msg.scan
    assert np.allclose(scan.angles, [-1.570796, -1.570796 + 0.017453, -1.570796 + 2 * 0.017453])
    assert scan.ranges.tolist() == [1.0, 2.0, 51.0]
    assert scan.hit.tolist() == [True, True, False]  # at or beyond maximum_range: no return
    assert scan.intensities.tolist() == [5.0, 6.0, 7.0]
    assert scan.timestamp == 1000.25 and scan.max_range == 50.0
    assert msg.robot_pose.tolist() == [1.0, 2.0, 0.5] and msg.hostname == "host"
    assert msg.translational_velocity == 0.3 and msg.logger_timestamp == 12.5
    assert np.allclose(msg.laser_offset, 0.0)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (robotlaser_line([1.0, 2.0]).replace(" 2 1.0 2.0 ", " 3 1.0 2.0 "), "malformed"),
        (robotlaser_line([1.0, 2.0]).replace(" 2.0 ", " two "), "malformed"),
        (robotlaser_line([1.0, 2.0]) + " extra", "expected 14"),
        ("FLASER 1 2 3", "not a ROBOTLASER1"),
    ],
)
def test_parse_robotlaser1_errors_name_the_line(line: str, message: str) -> None:
    with pytest.raises(DatasetError, match=message) as info:
        read_robotlaser1(["# comment", line], source="log.clf") if line.startswith(
            "ROBOTLASER1") else parse_robotlaser1(line, "log.clf:2")
    assert "log.clf:2" in str(info.value)


def _loop_graph_lines(noise: float = 0.0, seed: int = 0) -> tuple[list[str], np.ndarray]:
    """A square loop of 4 x 5 poses with odometry edges and one loop closure; vertices perturbed."""
    truth = []
    pose = np.array([0.0, 0.0, 0.0])
    for side in range(4):
        for _ in range(5):
            truth.append(pose.copy())
            pose = se2_compose(pose, [1.0, 0.0, 0.0])
        pose = se2_compose(pose, [0.0, 0.0, math.pi / 2])
        del side
    truth = np.array(truth)
    rng = np.random.default_rng(seed)
    lines = []
    for k, p in enumerate(truth):
        q = p + (rng.normal(0, noise, 3) if k else 0.0)
        lines.append(f"VERTEX_SE2 {k + 10} {q[0]} {q[1]} {q[2]}")
    info = "100 0 0 100 0 1000"
    n = len(truth)
    for k in range(n - 1):
        z = se2_relative(truth[k], truth[k + 1])
        lines.append(f"EDGE_SE2 {k + 10} {k + 11} {z[0]} {z[1]} {z[2]} {info}")
    z = se2_relative(truth[n - 1], truth[0])
    lines.append(f"EDGE_SE2 {n - 1 + 10} 10 {z[0]} {z[1]} {z[2]} {info}")
    return lines, truth


def test_parse_g2o_graph() -> None:
    lines, truth = _loop_graph_lines()
    f = parse_g2o(["# header", *lines], "sq.g2o")
    g = f.graph
    assert g.ids.tolist() == list(range(10, 30))
    assert g.edges.shape == (20, 2) and g.sequential.sum() == 19
    assert np.allclose(g.information[0], np.diag([100.0, 100.0, 1000.0]))
    assert np.allclose(g.chain(), truth, atol=1e-12)
    assert g.chi2(truth) < 1e-20


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ("VERTEX_SE2 1 0 0", "VERTEX_SE2 needs"),
        ("EDGE_SE2 10 99 1 0 0 1 0 0 1 0 1", "unknown vertex"),
        ("EDGE_SE2 10 11 1 0 0 1 0 0 -1 0 1", "not positive definite"),
        ("VERTEX_XY 3 1 2", "unsupported"),
        ("EDGE_SE2 10 11 1 0 zero 1 0 0 1 0 1", "malformed"),
    ],
)
def test_parse_g2o_errors_name_the_line(bad: str, message: str) -> None:
    lines, _ = _loop_graph_lines()
    lines = [*lines[:20], bad, *lines[20:]]
    with pytest.raises(DatasetError, match=message) as info:
        parse_g2o(lines, "sq.g2o")
    assert "sq.g2o:21" in str(info.value)


def test_jacobian_matches_finite_differences() -> None:
    lines, _ = _loop_graph_lines(noise=0.1)
    g = parse_g2o(lines).graph
    fun, jac, _, v0 = _problem(g, g.poses.copy(), 0)
    j = jac(v0).toarray()
    eps = 1e-6
    num = np.column_stack([(fun(v0 + eps * e) - fun(v0 - eps * e)) / (2 * eps)
                           for e in np.eye(v0.size)])
    assert np.abs(j - num).max() < 1e-5 * max(1.0, np.abs(j).max())


@pytest.mark.parametrize("method", ["trf", "gauss-newton"])
def test_optimize_recovers_a_consistent_graph(method: str) -> None:
    # consistent measurements: the optimum is the truth (vertex 0 fixed at it), chi2 = 0
    lines, truth = _loop_graph_lines(noise=0.2, seed=3)
    g = parse_g2o(lines).graph
    res = optimize(g, method=method)
    assert res.success
    assert res.chi2_initial > 1.0
    assert res.chi2_final < 1e-12
    assert np.abs(res.poses[:, :2] - truth[:, :2]).max() < 1e-6
    assert np.abs(wrap_angle(res.poses[:, 2] - truth[:, 2])).max() < 1e-6


def test_optimize_methods_agree_on_an_inconsistent_graph() -> None:
    lines, _ = _loop_graph_lines(noise=0.1, seed=4)
    # an inconsistent loop closure (10 cm, 1 degree off): the optimum spreads the error
    last = lines[-1].split()
    last[3] = str(float(last[3]) + 0.1)
    last[5] = str(float(last[5]) + math.radians(1))
    lines[-1] = " ".join(last)
    g = parse_g2o(lines).graph
    a = optimize(g, method="trf")
    b = optimize(g, method="gauss-newton")
    assert a.chi2_final == pytest.approx(b.chi2_final, rel=1e-8)
    assert np.abs(a.poses[:, :2] - b.poses[:, :2]).max() < 1e-6
    assert np.abs(wrap_angle(a.poses[:, 2] - b.poses[:, 2])).max() < 1e-6
    assert a.chi2_final > 1e-3  # the error cannot vanish
    # gradient zero at the optimum
    fun, jac, _, v = _problem(g, b.poses, 0)
    assert np.abs(jac(v).T @ fun(v)).max() < 1e-6
    with pytest.raises(DatasetError, match="unknown method"):
        optimize(g, method="magic")  # type: ignore[arg-type]


def test_rosbag_round_trip(tmp_path) -> None:
    pytest.importorskip("rosbags")
    from predinav.sensors.rosbag import read_rosbag_scans, write_rosbag_scans

    rng = np.random.default_rng(0)
    angles = np.radians(np.arange(-90.0, 90.0, 1.0))
    scans = []
    for k in range(5):
        ranges = rng.uniform(0.5, 30.0, angles.size)
        ranges[::17] = 50.0  # no return
        scans.append(RangeScan(angles, ranges, 50.0, timestamp=1700000000.0 + 0.25 * k,
                               intensities=rng.uniform(0, 100, angles.size), min_range=0.1))
    bag = write_rosbag_scans(tmp_path / "bag", scans, topic="/front/scan")
    back = read_rosbag_scans(bag)
    assert len(back) == 5
    for a, b in zip(scans, back, strict=True):
        assert np.allclose(b.angles, a.angles, atol=1e-6)
        assert np.array_equal(b.hit, a.hit)
        assert np.allclose(b.ranges[b.hit], a.ranges[a.hit], rtol=1e-6)
        assert np.allclose(b.intensities, a.intensities, rtol=1e-6)
        assert b.timestamp == pytest.approx(a.timestamp, abs=1e-6)
        assert (b.max_range, b.min_range) == pytest.approx((50.0, 0.1))
    with pytest.raises(DatasetError, match="no LaserScan topic"):
        read_rosbag_scans(bag, topic="/other")
    with pytest.raises(DatasetError, match="cannot open"):
        read_rosbag_scans(tmp_path / "missing")


def test_rosbag_without_rosbags_says_what_to_install(monkeypatch, tmp_path) -> None:
    import sys

    from predinav.errors import DependencyMissing
    from predinav.sensors.rosbag import read_rosbag_scans

    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)  # import fails
    with pytest.raises(DependencyMissing, match=r"pip install 'predinav\[ros\]'"):
        read_rosbag_scans(tmp_path)
