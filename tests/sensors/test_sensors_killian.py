"""The Killian Court log from rtb-data: a slice of a few hundred scans cut at test time."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest

from predinav.errors import DatasetError
from predinav.evaluation.trajectory import se2_relative, wrap_angle
from predinav.sensors import killian as killian_mod
from predinav.sensors.killian import killian_path, load_killian

N = 300


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("killian-cache")


@pytest.fixture(scope="module")
def log(cache):
    return load_killian(scans=N, cache_dir=cache, method="gauss-newton")


@pytest.fixture(scope="module")
def raw_lines():
    with zipfile.ZipFile(killian_path()) as z:
        return z.read("killian.g2o").decode().splitlines()


def test_slice_content(log) -> None:
    assert len(log) == N and log.ranges.shape == (N, 180)
    assert log.angles[0] == pytest.approx(-math.pi / 2, abs=1e-5)
    assert np.allclose(np.diff(log.angles), math.radians(1.0), atol=1e-5)
    assert log.max_range == 50.0
    assert np.all(np.diff(log.timestamps) > 0)
    assert log.duration == pytest.approx(log.timestamps[-1] - log.timestamps[0])
    scan = log.scan(10)
    assert scan.timestamp == log.timestamps[10] and len(scan) == 180
    # readings of 50 m and more are no return
    assert not scan.hit[log.ranges[10] >= 50.0].any()
    assert len(log.scans) == N


def test_reference_stays_near_the_vertices(log) -> None:
    dev = log.reference_deviation
    assert dev.max() < 0.03  # within a few cm (2 cm over the whole log)
    assert dev.max() > 0.0  # the vertices are not exactly the optimum


def test_odometry_is_the_chained_sequential_edges(log, raw_lines) -> None:
    edges = {}
    for line in raw_lines:
        t = line.split()
        if t and t[0] == "EDGE_SE2" and int(t[2]) == int(t[1]) + 1:
            edges[int(t[1])] = np.array([float(v) for v in t[3:6]])
    odo = log.odometry.poses
    assert np.allclose(odo[0], log.vertices[0])
    steps = se2_relative(odo[:-1], odo[1:])
    expected = np.array([edges[k] for k in range(N - 1)])
    assert np.allclose(steps[:, :2], expected[:, :2], atol=1e-9)
    assert np.allclose(wrap_angle(steps[:, 2] - expected[:, 2]), 0.0, atol=1e-9)


def test_loop_edges_are_the_other_edges(log, raw_lines) -> None:
    expected = set()
    for line in raw_lines:
        t = line.split()
        if t and t[0] == "EDGE_SE2":
            i, j = int(t[1]), int(t[2])
            if j != i + 1 and i < N and j < N:
                expected.add((min(i, j), max(i, j)))
    got = {tuple(e) for e in log.loop_edges.tolist()}
    assert got == expected and len(got) > 0


def test_reference_cache_is_used_and_keyed(log, cache, tmp_path) -> None:
    files = list(cache.glob("killian-ref-*-gauss-newton.npy"))
    assert len(files) == 1
    full = np.load(files[0])
    assert full.shape == (3873, 3)
    assert np.allclose(full[:N, :2], log.reference.xy, atol=1e-12)
    # a cache entry is read back as is (here: a marked copy in another folder)
    other = tmp_path / "c"
    other.mkdir()
    marked = full.copy()
    marked[:, 0] += 1000.0
    np.save(other / files[0].name, marked)
    again = load_killian(scans=N, cache_dir=other, method="gauss-newton")
    assert np.allclose(again.reference.xy[:, 0], log.reference.xy[:, 0] + 1000.0)
    # a corrupt entry is recomputed and replaced
    (other / files[0].name).write_bytes(b"not numpy")
    again = load_killian(scans=N, cache_dir=other, method="gauss-newton")
    assert np.allclose(again.reference.xy, log.reference.xy)
    assert np.load(other / files[0].name).shape == (3873, 3)


def test_missing_package_says_what_to_install(monkeypatch) -> None:
    from importlib import resources

    def missing(name):
        raise ModuleNotFoundError(f"No module named {name!r}")

    monkeypatch.setattr(resources, "files", missing)
    with pytest.raises(DatasetError, match="pip install rtb-data"):
        killian_mod.killian_path()


def test_bad_files_and_arguments(tmp_path) -> None:
    bad = tmp_path / "bad.g2o"
    bad.write_text("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n")
    with pytest.raises(DatasetError, match="ROBOTLASER1"):
        load_killian(path=bad, cache_dir=False)
    with pytest.raises(DatasetError, match="cannot read"):
        load_killian(path=tmp_path / "missing.g2o", cache_dir=False)
    empty_zip = tmp_path / "e.zip"
    with zipfile.ZipFile(empty_zip, "w") as z:
        z.writestr("readme.txt", "nothing")
    with pytest.raises(DatasetError, match="no .g2o"):
        load_killian(path=empty_zip, cache_dir=False)
    with pytest.raises(DatasetError, match="scans must be between"):
        load_killian(scans=1, cache_dir=False)


def test_self_motions_chained_reproduce_the_odometry(log, raw_lines) -> None:
    motions = log.self_motions
    assert len(motions) == N and motions[0] is None and log.self_motion(0) is None
    pose = tuple(log.odometry.poses[0])
    chained = [pose]
    for m in motions[1:]:
        pose = m.apply(pose)
        chained.append(pose)
    chained = np.array(chained)
    odo = log.odometry.poses
    assert np.abs(chained[:, :2] - odo[:, :2]).max() < 1e-9
    assert np.abs(wrap_angle(chained[:, 2] - odo[:, 2])).max() < 1e-9
    # scan k's motion is the file's edge (k-1 -> k), in the frame of k - 1
    edges = {}
    for line in raw_lines:
        t = line.split()
        if t and t[0] == "EDGE_SE2" and int(t[2]) == int(t[1]) + 1:
            edges[int(t[2])] = [float(v) for v in t[3:6]]
    for k in (1, 2, 57, N - 1):
        m = log.self_motion(k)
        assert (m.forward, m.lateral, m.turn) == tuple(edges[k])
    assert log.self_motion(-1) == motions[-1]
    with pytest.raises(IndexError):
        log.self_motion(N)
    # every sequential edge of this log has the information diag(500, 500, 5000)
    m = motions[1]
    assert m.sigma_forward == pytest.approx(500**-0.5, rel=1e-12)
    assert m.sigma_lateral == pytest.approx(500**-0.5, rel=1e-12)
    assert m.sigma_turn == pytest.approx(5000**-0.5, rel=1e-12)


def test_self_motion_deviations_are_the_marginals_of_the_covariance(tmp_path, raw_lines) -> None:
    # the first three vertices and their scans, with edges of our own: (0 -> 1) one metre
    # forward then a quarter turn, (1 -> 2) one metre forward, information matrices correlated
    kept, vertex, x0, y0, h0 = [], -1, 0.0, 0.0, 0.0
    for line in raw_lines:
        t = line.split()
        if t and t[0] == "VERTEX_SE2":
            vertex = int(t[1])
            if vertex > 2:
                break
            kept.append(line)
            if vertex == 0:
                x0, y0, h0 = (float(v) for v in t[2:5])
        elif t and t[0] == "ROBOTLASER1" and 0 <= vertex <= 2:
            kept.append(line)
    kept.append(f"EDGE_SE2 0 1 1 0 {math.pi / 2} 2 1 0 2 0 4")  # I = [[2,1,0],[1,2,0],[0,0,4]]
    kept.append("EDGE_SE2 1 2 1 0 0 4 0 0 1 0 100")  # I = diag(4, 1, 100)
    path = tmp_path / "three.g2o"
    path.write_text("\n".join(kept) + "\n")
    small = load_killian(path=path, cache_dir=False)
    a, b = small.self_motion(1), small.self_motion(2)
    # inverse of [[2, 1], [1, 2]] is [[2, -1], [-1, 2]] / 3: marginal deviations sqrt(2 / 3)
    assert a.sigma_forward == pytest.approx(math.sqrt(2 / 3), rel=1e-12)
    assert a.sigma_lateral == pytest.approx(math.sqrt(2 / 3), rel=1e-12)
    assert a.sigma_turn == pytest.approx(0.5, rel=1e-12)
    assert (b.sigma_forward, b.sigma_lateral, b.sigma_turn) == pytest.approx((0.5, 1.0, 0.1))
    # from vertex 0 (x0, y0, h0): one metre along h0, a quarter turn left, one metre along
    # h0 + 90 deg
    c, s = math.cos(h0), math.sin(h0)
    expected = (x0 + c - s, y0 + s + c, h0 + math.pi / 2)
    pose = b.apply(a.apply((x0, y0, h0)))
    assert pose == pytest.approx(expected, abs=1e-12)
    assert np.allclose(small.odometry.poses[2, :2], expected[:2], atol=1e-12)
    assert wrap_angle(small.odometry.poses[2, 2] - expected[2]) == pytest.approx(0.0, abs=1e-12)
