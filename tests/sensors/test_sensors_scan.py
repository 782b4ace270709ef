"""RangeScan, the real sensor's depth model, and scans of known geometry into contexts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensors_scan_world import cast, rectangle, to_ego

from predinav.context import CueType
from predinav.sensors import (
    RangeScan,
    RangeSensorModel,
    ScanContextParams,
    ScanError,
    scan_to_context,
)

ANGLES = np.radians(np.arange(-90.0, 90.0, 1.0))  # the Killian scanner: 180 beams at 1 degree


def test_range_scan_hits_and_points() -> None:
    scan = RangeScan([-0.5, 0.0, 0.5, 1.0], [2.0, 50.0, np.inf, np.nan], 50.0, timestamp=3.0)
    assert scan.hit.tolist() == [True, False, False, False]
    assert np.allclose(scan.points(), [[2 * math.cos(-0.5), 2 * math.sin(-0.5)]])
    assert RangeScan([0.0, 1.0], [0.05, 1.0], 10.0, min_range=0.1).hit.tolist() == [False, True]
    assert not scan.ranges.flags.writeable


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"angles": [0.0, 1.0], "ranges": [1.0]}, "must match"),
        ({"angles": [0.0, 0.0], "ranges": [1.0, 1.0]}, "strictly"),
        ({"angles": [0.0, np.nan], "ranges": [1.0, 1.0]}, "finite"),
        ({"max_range": 0.0}, "max_range"),
        ({"ranges": [-1.0, 1.0]}, "negative"),
        ({"intensities": [1.0, 2.0, 3.0]}, "intensities"),
        ({"min_range": 60.0}, "min_range"),
    ],
)
def test_range_scan_validation(kwargs: dict, message: str) -> None:
    args = {"angles": [0.0, 1.0], "ranges": [1.0, 2.0], "max_range": 50.0} | kwargs
    with pytest.raises(ScanError, match=message):
        RangeScan(**args)


def test_sensor_model_noise_and_max_range() -> None:
    model = RangeSensorModel(max_range=10.0, range_sigma=0.02)
    true = np.full(20000, 4.0)
    true[:100] = 15.0  # beyond max range
    true[100:200] = np.inf  # nothing there
    scan = model.measure(np.linspace(-1.5, 1.5, true.size), true, np.random.default_rng(0))
    assert not scan.hit[:200].any()
    assert np.all(scan.ranges[:200] == 10.0)
    noise = scan.ranges[200:] - 4.0
    assert abs(noise.mean()) < 0.001
    assert noise.std() == pytest.approx(0.02, rel=0.03)
    # same seed, same scan
    again = model.measure(scan.angles, true, np.random.default_rng(0))
    assert np.array_equal(again.ranges, scan.ranges)
    rel = RangeSensorModel(range_sigma=0.0, range_sigma_rel=0.01)
    assert rel.sigma(np.array([10.0]))[0] == pytest.approx(0.1)
    with pytest.raises(ScanError, match="range_sigma"):
        RangeSensorModel(range_sigma=-1.0)


DETECTORS = ["perception", "segments"]


def _room_scan(pose, walls, sigma=0.0, seed=0):
    model = RangeSensorModel(max_range=50.0, range_sigma=sigma)
    return model.measure(ANGLES, cast(walls, pose, ANGLES), np.random.default_rng(seed))


def _match(found: np.ndarray, expected: np.ndarray, tol: float) -> None:
    """Every expected point has a found point within tol, and vice versa."""
    assert found.shape[0] == expected.shape[0], (found, expected)
    d = np.linalg.norm(found[:, None] - expected[None], axis=2)
    assert d.min(axis=0).max() < tol, (found, expected)
    assert d.min(axis=1).max() < tol, (found, expected)


@pytest.mark.parametrize("detector", DETECTORS)
@pytest.mark.parametrize("pose", [(3.0, 2.5, 0.3), (5.0, 1.0, 1.2), (8.0, 4.0, -2.6)])
def test_rectangular_room_corners_where_they_should_be(pose, detector) -> None:
    room = rectangle(0.0, 0.0, 10.0, 6.0)
    ctx = scan_to_context(_room_scan(pose, room), ScanContextParams(detector=detector))
    corners = np.array([[0, 0], [10, 0], [10, 6], [0, 6]], dtype=float)
    ego = to_ego(corners, pose)
    bearing = np.arctan2(ego[:, 1], ego[:, 0])
    # a corner is in the scan when it lies strictly inside the field of view
    visible = ego[(bearing > ANGLES[0] + 0.05) & (bearing < ANGLES[-1] - 0.05)]
    _match(ctx.of_type(CueType.INNER_CORNER), visible, tol=0.15)
    assert ctx.of_type(CueType.OUTER_CORNER).shape[0] == 0
    # hits lie on the walls, about one per hit_spacing of wall
    hits = ctx.of_type(CueType.HIT)
    world = hits @ np.array([[math.cos(pose[2]), math.sin(pose[2])],
                             [-math.sin(pose[2]), math.cos(pose[2])]]) + pose[:2]
    on_wall = np.minimum.reduce([np.abs(world[:, 0]), np.abs(world[:, 0] - 10),
                                 np.abs(world[:, 1]), np.abs(world[:, 1] - 6)])
    assert on_wall.max() < 0.01  # interpolated along the polyline of the beams
    assert hits.shape[0] >= 8


@pytest.mark.parametrize("detector", DETECTORS)
def test_pillar_gives_outer_corners_and_noise_keeps_them(detector) -> None:
    walls = np.concatenate([rectangle(0.0, 0.0, 12.0, 8.0), rectangle(6.0, 2.0, 7.0, 3.0)])
    pose = (2.0, 5.0, -0.3)
    ego = to_ego(np.array([[6.0, 3.0], [7.0, 3.0], [6.0, 2.0]]), pose)  # visible pillar corners
    for sigma, seed in ((0.0, 0), (0.01, 1), (0.01, 2)):
        ctx = scan_to_context(_room_scan(pose, walls, sigma, seed),
                              ScanContextParams(detector=detector))
        outer = ctx.of_type(CueType.OUTER_CORNER)
        _match(outer, ego, tol=0.2)


@pytest.mark.parametrize("detector", DETECTORS)
def test_far_and_empty_scans(detector) -> None:
    # nothing within max_cue_range: an empty context, not an error
    far = RangeScan(ANGLES, np.full(ANGLES.size, 30.0), 50.0)
    params = ScanContextParams(max_cue_range=20.0, detector=detector)
    assert scan_to_context(far, params).is_empty
    nothing = RangeScan(ANGLES, np.full(ANGLES.size, 50.0), 50.0)
    assert scan_to_context(nothing, params).is_empty


def test_decreasing_beam_order_gives_the_same_cues() -> None:
    room = rectangle(0.0, 0.0, 10.0, 6.0)
    pose = (3.0, 2.5, 0.3)
    scan = _room_scan(pose, room)
    flipped = RangeScan(scan.angles[::-1], scan.ranges[::-1], scan.max_range)
    for detector in DETECTORS:
        params = ScanContextParams(detector=detector)
        a, b = scan_to_context(scan, params), scan_to_context(flipped, params)
        for t in (CueType.INNER_CORNER, CueType.OUTER_CORNER):
            assert np.allclose(np.sort(a.of_type(t), axis=0), np.sort(b.of_type(t), axis=0))


def test_scan_context_params_validation() -> None:
    with pytest.raises(ScanError, match="corner_angle_deg"):
        ScanContextParams(corner_angle_deg=0.0)
    with pytest.raises(ScanError, match="max_cue_range"):
        ScanContextParams(max_cue_range=-1.0)
    with pytest.raises(ScanError, match="detector"):
        ScanContextParams(detector="magic")  # type: ignore[arg-type]
    with pytest.raises(ScanError, match="bridge_gap"):
        ScanContextParams(bridge_gap=-1.0)
    with pytest.raises(ScanError, match="bridge_angle_deg"):
        ScanContextParams(bridge_angle_deg=0.0)
    p = ScanContextParams(max_cue_range=12.0, corner_angle_deg=50.0)
    assert p.cue_params.max_range == 12.0 and p.cue_params.corner_min_angle_deg == 50.0
