"""Synthetic scans of known geometry for the sensor tests: exact ray casting against segments."""

from __future__ import annotations

import numpy as np


def rectangle(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """The 4 walls (4, 2, 2) of an axis-aligned rectangle."""
    c = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
    return np.stack([c, np.roll(c, -1, axis=0)], axis=1)


def cast(walls: np.ndarray, pose: tuple[float, float, float], angles: np.ndarray) -> np.ndarray:
    """True ranges (N,) from ``pose`` (x, y, yaw) along egocentric ``angles``; inf: no wall."""
    x, y, yaw = pose
    d = np.stack([np.cos(angles + yaw), np.sin(angles + yaw)], axis=1)  # (N, 2)
    a, b = walls[:, 0], walls[:, 1]  # (W, 2)
    e = b - a
    # solve o + t d = a + u e  for t >= 0, u in [0, 1]
    denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # (N, W)
    ao = a[None] - np.array([x, y])[None, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[..., 0] * e[None, :, 1] - ao[..., 1] * e[None, :, 0]) / denom
        u = (ao[..., 0] * d[:, None, 1] - ao[..., 1] * d[:, None, 0]) / denom
    ok = (np.abs(denom) > 1e-12) & (t > 1e-9) & (u >= 0) & (u <= 1)
    return np.where(ok, t, np.inf).min(axis=1)


def to_ego(points: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    """World points (M, 2) in the egocentric frame of ``pose``."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    rel = np.asarray(points, dtype=np.float64) - [x, y]
    return np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
