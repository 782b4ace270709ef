"""The compiled loops of ``geometric_cues`` give the cues of its plain reference, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from sensors_scan_world import cast, rectangle

from predinav.context import CueType
from predinav.experiments.killian import observed_scan_params, stored_scan_params
from predinav.sensors.adapter import geometric_cues, geometric_cues_reference
from predinav.sensors.killian import load_killian
from predinav.sensors.scan import RangeScan, ScanContextParams

PARAMS = {
    "observed": observed_scan_params(),
    "stored": stored_scan_params(),
    "beam_hits": ScanContextParams(detector="segments", hit_spacing=0.25, interpolate_hits=False),
    "no_hits": ScanContextParams(detector="segments", hit_spacing=0.0),
    "no_segments": ScanContextParams(
        detector="segments", hit_spacing=0.25, interpolate_hits=True, min_segment_points=10**6
    ),
}


def _same(scan: RangeScan, params: ScanContextParams):
    fast, ref = geometric_cues(scan, params), geometric_cues_reference(scan, params)
    assert fast.types.dtype == ref.types.dtype and fast.xy.dtype == ref.xy.dtype
    np.testing.assert_array_equal(fast.types, ref.types)
    np.testing.assert_array_equal(fast.xy, ref.xy)
    return ref


def _room_scan(rng: np.random.Generator, n_beams: int = 361, ccw: bool = True) -> RangeScan:
    """A scan of a room with pillars (occluding edges, corners) and dropped beams (breaks)."""
    walls = [rectangle(-6, -4, 8, 5)]
    for _ in range(int(rng.integers(0, 5))):
        x, y = rng.uniform(-4, 6), rng.uniform(-3, 4)
        side = rng.uniform(0.2, 1.0)
        walls.append(rectangle(x, y, x + side, y + side))
    angles = np.linspace(-np.pi / 2, np.pi / 2, n_beams)
    if not ccw:
        angles = angles[::-1]
    pose = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi))
    ranges = cast(np.concatenate(walls), pose, angles) + rng.normal(0, 0.01, n_beams)
    ranges[rng.random(n_beams) < rng.uniform(0, 0.2)] = 50.0  # no return
    return RangeScan(angles, np.where(np.isfinite(ranges), ranges, 50.0), 50.0)


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_random_rooms_give_the_reference_cues(name) -> None:
    rng = np.random.default_rng(11)
    seen = {CueType.INNER_CORNER: 0, CueType.OUTER_CORNER: 0, CueType.HIT: 0}
    for k in range(60):
        ref = _same(_room_scan(rng, ccw=k % 3 != 0), PARAMS[name])
        for t in seen:
            seen[t] += int(np.sum(ref.types == t))
    if name not in ("no_segments", "no_hits"):
        assert all(v > 0 for v in seen.values())  # not a comparison of empty contexts


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_random_ranges_give_the_reference_cues(name) -> None:
    # clutter: every kind of break, jumps of every size, surfaces of one or two points
    rng = np.random.default_rng(5)
    for _ in range(80):
        n = int(rng.integers(2, 200))
        angles = np.sort(rng.uniform(-np.pi, np.pi, n))
        angles = angles[np.concatenate([[True], np.diff(angles) > 0])]
        ranges = rng.choice([rng.uniform(0.5, 40, angles.size),
                             np.repeat(rng.uniform(1, 10, 1 + angles.size // 8), 8)[: angles.size]
                             + rng.normal(0, 0.05, angles.size)])
        ranges[rng.random(angles.size) < 0.1] = 0.0  # no return
        _same(RangeScan(angles, ranges, 50.0), PARAMS[name])


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_edge_cases_give_the_reference_cues(name) -> None:
    p = PARAMS[name]
    angles = np.linspace(-np.pi / 2, np.pi / 2, 181)
    wall = 3.0 / np.maximum(np.cos(angles), 0.3)  # a flat wall, all beams hit
    empty = _same(RangeScan(angles, np.full(181, 50.0), 50.0), p)  # nothing seen
    assert len(empty) == 0
    one = np.full(181, 50.0)
    one[90] = 2.0
    _same(RangeScan(angles, one, 50.0), p)  # one hit
    _same(RangeScan(angles[:1], np.array([2.0]), 50.0), p)  # one beam
    _same(RangeScan(angles[:2], np.array([2.0, 2.01]), 50.0), p)  # two beams
    _same(RangeScan(angles, wall, 50.0), p)  # all hits
    _same(RangeScan(angles[::-1], wall[::-1], 50.0), p)  # clockwise
    gaps = wall.copy()
    gaps[::7] = 50.0
    _same(RangeScan(angles, gaps, 50.0), p)  # breaks every few beams
    step = wall.copy()
    step[60:120] *= 0.5  # two depth jumps: occluding edges
    _same(RangeScan(angles, step, 50.0), p)
    far = wall.copy()
    far[:] = 1e3  # beyond max_cue_range, below max_range
    _same(RangeScan(angles, far, 2e3), p)


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return load_killian(scans=300, cache_dir=tmp_path_factory.mktemp("cache"),
                        method="gauss-newton")


@pytest.mark.parametrize("name", ["observed", "stored"])
def test_killian_scans_give_the_reference_cues(log, name) -> None:
    occluding = 0
    for k in range(len(log)):
        ref = _same(log.scan(k), PARAMS[name])
        occluding += int(np.sum(ref.types == CueType.OUTER_CORNER))
    assert occluding > 0
