"""Scans of a known geometry, through the sensor adapter, into the model: the track holds."""

from __future__ import annotations

import numpy as np
import pytest
from sensors_scan_world import cast, rectangle

from predinav.evaluation.global_estimate import anchor
from predinav.experiments.killian import (
    building_params,
    observed_scan_params,
    stored_scan_params,
    track_scans,
)
from predinav.sensors import RangeSensorModel

ANGLES = np.radians(np.arange(-90.0, 90.0, 1.0))
# a 14 x 8 m room with four pillars: corners to see from everywhere
WALLS = np.concatenate([
    rectangle(0, 0, 14, 8), rectangle(4, 2, 5, 3), rectangle(9, 5, 10, 6),
    rectangle(11, 1, 11.5, 2.5), rectangle(7, 0, 7.5, 1.5),
])


def _route(step: float) -> np.ndarray:
    x = np.arange(2.0, 12.0, step)
    return np.column_stack([x, 4.0 + 0.5 * np.sin(x / 2), 0.25 * np.cos(x / 2)])


@pytest.mark.parametrize("step", [0.25, 0.5])
def test_model_tracks_a_walk_through_a_room_from_scans_alone(step: float) -> None:
    poses = _route(step)
    sensor = RangeSensorModel(range_sigma=0.01)
    rng = np.random.default_rng(0)
    scans = [sensor.measure(ANGLES, cast(WALLS, tuple(p), ANGLES), rng, timestamp=float(k))
             for k, p in enumerate(poses)]
    tracking = track_scans(scans, building_params(0.3), observed_scan_params(),
                           store_params=stored_scan_params())
    assert tracking.no_estimate == 0
    assert len(tracking.place_cells) >= 3  # 10 m of walk: several place cells, linked
    est = tracking.world(poses[0])
    assert np.isfinite(est).all()
    err = np.hypot(*(est[:, :2] - poses[:, :2]).T)
    assert err.max() < 0.15  # 0.054 m (0.25 m steps) and 0.052 m (0.5 m) measured
    dh = np.degrees(np.abs((est[:, 2] - poses[:, 2] + np.pi) % (2 * np.pi) - np.pi))
    assert dh.max() < 8.0
    # the online chain agrees with the final graph when nothing was recognised
    if not tracking.recognised:
        assert np.allclose(tracking.world(poses[0], online=True), est, atol=1e-9)
    # the anchoring is exact at the start
    assert np.allclose(est[0], anchor(poses[0], np.zeros(2), 0.0), atol=1e-9)
