"""The depth model and perception noise of the visual system (Sec. 5.1;
``docs/interpretation.md``, "The visual system").

Depth is perceived as d' = tanh(d / depth_scale), quantised to ``depth_levels`` equal steps of
[0, 1) (a value is read back at the centre of its step), then turned back into a distance:
far cues are less precise, as with stereo or optic flow. The paper writes tanh(d) in its own
image units; we keep a scale in BU. Before quantisation the depth gets multiplicative Gaussian
noise (``depth_noise``, a fraction) and the bearing additive Gaussian noise (``angle_noise``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from predinav.context import Context


def encode_depth(distance: np.ndarray, depth_scale: float, depth_levels: int) -> np.ndarray:
    """Quantised tanh depth d' in [0, 1) of distances (BU); inf gives 1.0 (nothing seen)."""
    v = np.tanh(np.asarray(distance, dtype=np.float64) / depth_scale)
    k = np.minimum(np.floor(v * depth_levels), depth_levels - 1)
    q = (k + 0.5) / depth_levels
    return np.where(np.isfinite(distance), q, 1.0)


def decode_depth(depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """Distances (BU) of quantised tanh depths (inverse of ``encode_depth``; 1.0 gives inf)."""
    d = np.asarray(depth, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return depth_scale * np.arctanh(np.minimum(d, 1.0))


@numba.njit(cache=True, nogil=True)
def _perceive_kernel(xy, noise, depth_scale, depth_levels, angle_noise, depth_noise, out):
    n = xy.shape[0]
    for i in range(n):
        bearing = math.atan2(xy[i, 1], xy[i, 0]) + angle_noise * noise[0, i]
        d = math.hypot(xy[i, 0], xy[i, 1]) * (1.0 + depth_noise * noise[1, i])
        d = max(d, 0.0)
        v = math.tanh(d / depth_scale)
        k = min(math.floor(v * depth_levels), depth_levels - 1)
        d = depth_scale * math.atanh((k + 0.5) / depth_levels)
        out[i, 0] = d * math.cos(bearing)
        out[i, 1] = d * math.sin(bearing)


def perceive(
    context: Context,
    rng: np.random.Generator,
    depth_scale: float,
    depth_levels: int,
    angle_noise: float,
    depth_noise: float,
) -> Context:
    """Pass exact cues through noise and the tanh depth model: a new (perceived) Context.

    ``angle_noise`` is the standard deviation of the bearing noise (rad), ``depth_noise`` that of
    the multiplicative depth noise (fraction). Draws 2 N normals from ``rng`` (always, even when
    a noise level is 0, so that runs stay aligned across noise settings).
    """
    n = len(context)
    if n == 0:
        return context
    noise = rng.standard_normal((2, n))
    out = np.empty((n, 2))
    _perceive_kernel(
        context.xy, noise, float(depth_scale), int(depth_levels), float(angle_noise),
        float(depth_noise), out,
    )  # fmt: skip
    return Context(context.types, out)
