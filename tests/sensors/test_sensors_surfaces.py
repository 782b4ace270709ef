"""The adapter's surface sampling for Killian's stored contexts (issue 7): HITs evenly along
each surface, and walls seen at grazing incidence joined into one surface."""

from __future__ import annotations

import numpy as np
import pytest
from sensors_scan_world import cast, rectangle

from predinav.context import CueType
from predinav.sensors import RangeScan, RangeSensorModel, ScanContextParams, scan_to_context

ANGLES = np.radians(np.arange(-90.0, 90.0, 1.0))


def _scan(walls: np.ndarray, pose: tuple[float, float, float]) -> RangeScan:
    model = RangeSensorModel(max_range=50.0, range_sigma=0.0)
    return model.measure(ANGLES, cast(walls, pose, ANGLES), np.random.default_rng(0))


def test_interpolated_hits_cover_a_wall_evenly_between_its_beams() -> None:
    # one straight wall 3 m ahead, seen from 3 m: its beams are 5 cm to 1 m apart
    wall = np.array([[[3.0, -8.0], [3.0, 8.0]]])
    params = ScanContextParams(detector="segments", hit_spacing=0.1, interpolate_hits=True,
                               max_cue_range=10.0)
    hits = scan_to_context(_scan(wall, (0.0, 0.0, 0.0)), params).of_type(CueType.HIT)
    assert np.allclose(hits[:, 0], 3.0, atol=1e-9)  # on the wall
    gaps = np.diff(np.sort(hits[:, 1]))
    assert np.allclose(gaps, 0.1, atol=1e-6)  # evenly, whatever the beams' spacing
    # sampling the beams instead leaves gaps where the beams are far apart
    beams = scan_to_context(_scan(wall, (0.0, 0.0, 0.0)), ScanContextParams(
        detector="segments", hit_spacing=0.1, max_cue_range=10.0)).of_type(CueType.HIT)
    assert np.max(np.diff(np.sort(beams[:, 1]))) > 0.3


def test_a_grazing_wall_is_one_surface_when_collinear_gaps_are_bridged() -> None:
    # a corridor 2 m wide, 60 m long: far along it the beams hit the walls metres apart
    corridor = np.concatenate([rectangle(-1.0, -1.0, 60.0, 1.0)])
    scan = _scan(corridor, (0.0, 0.0, 0.0))
    base = dict(detector="segments", hit_spacing=0.1, interpolate_hits=True, max_cue_range=40.0,
                min_segment_points=1, break_distance=1.5)
    loose = scan_to_context(scan, ScanContextParams(**base)).of_type(CueType.HIT)
    bridged = scan_to_context(scan, ScanContextParams(**base, bridge_gap=10.0)).of_type(
        CueType.HIT)
    for hits in (loose, bridged):
        assert np.allclose(np.abs(hits[:, 1]), 1.0, atol=1e-6)  # on the two walls
    # bridged: each wall is sampled continuously far beyond where its beams stay dense
    # (up to the last beam but one: a gap is bridged only when the wall goes on past it)
    for side in (-1.0, 1.0):
        far = np.sort(bridged[np.sign(bridged[:, 1]) == side, 0])
        dense = far[far <= 19.2]  # the beam at 3 degrees meets the wall at 19.1 m
        assert dense.max() > 18.9
        assert np.max(np.diff(dense)) == pytest.approx(0.1, abs=1e-6)
    near = np.sort(loose[loose[:, 1] > 0, 0])
    assert np.max(np.diff(near)) > 1.0  # without bridging the far wall is broken up


def test_bridging_does_not_join_surfaces_that_turn() -> None:
    # a room: the corners are not bridged (the walls meet at 90 degrees)
    room = rectangle(0.0, 0.0, 10.0, 6.0)
    scan = _scan(room, (3.0, 2.5, 0.3))
    params = ScanContextParams(detector="segments", bridge_gap=10.0)
    plain = scan_to_context(scan, ScanContextParams(detector="segments"))
    joined = scan_to_context(scan, params)
    assert np.array_equal(joined.of_type(CueType.INNER_CORNER),
                          plain.of_type(CueType.INNER_CORNER))
