"""A tiny synthetic world for the model's tests: typed point cues seen through a 180 degree eye.

Independent of the simulator on purpose: the expectations (true offsets, headings) are exact.
"""

from __future__ import annotations

import numpy as np

from predinav.context import Context


def scattered_cues(rng: np.random.Generator, n: int = 150, size: float = 8.0, n_types: int = 3):
    """Cues (types (n,), xy (n, 2)) scattered uniformly over [-size, size]^2."""
    return rng.integers(0, n_types, n), rng.uniform(-size, size, (n, 2))


def ring_world(rng: np.random.Generator, radius: float = 4.0, n: int = 220):
    """Cues on two concentric walls around a ring corridor of the given radius (types by sector,
    so places along the ring differ), plus a few markers: a loop to go round."""
    ang = rng.uniform(0, 2 * np.pi, n)
    inner = rng.random(n) < 0.45
    r = np.where(inner, radius - 1.2, radius + 1.2) + rng.normal(0, 0.1, n)
    types = (np.floor(ang / (2 * np.pi) * 7).astype(int) + inner) % 3
    return types, np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)


def observe(
    types: np.ndarray,
    xy: np.ndarray,
    pose: tuple[float, float, float],
    rng: np.random.Generator | None = None,
    angle_noise_deg: float = 0.0,
    depth_noise: float = 0.0,
    max_range: float = 6.0,
) -> Context:
    """The egocentric context seen from ``pose`` (x, y, heading): cues within 90 degrees of the
    heading and ``max_range``, with optional Gaussian bearing and multiplicative depth noise."""
    x, y, h = pose
    d = np.asarray(xy, float) - [x, y]
    c, s = np.cos(-h), np.sin(-h)
    ego = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], axis=1)
    dist = np.hypot(ego[:, 0], ego[:, 1])
    bearing = np.arctan2(ego[:, 1], ego[:, 0])
    keep = (np.abs(bearing) <= np.pi / 2) & (dist < max_range)
    dist, bearing = dist[keep], bearing[keep]
    if rng is not None:
        bearing = bearing + rng.normal(0.0, np.deg2rad(angle_noise_deg), bearing.shape)
        dist = dist * (1.0 + rng.normal(0.0, depth_noise, dist.shape))
    return Context.from_polar(np.asarray(types)[keep], bearing, dist)
