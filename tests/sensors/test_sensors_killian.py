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
