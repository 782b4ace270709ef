"""A peer measured in the same run as the model: RatInABox's ``Agent.update()`` rate.

Absolute step rates differ three- to eightfold between the machines this project runs on, so a
figure alone says little about a change. RatInABox (George et al., eLife 2024) is a widely used
Python simulator of animal motion: the rate of its motion update (no cells, no perception), timed
beside the model on the same machine with the same clock, anchors the model's step rate as a
ratio that travels between machines better than the rate itself.
"""

from __future__ import annotations

import importlib
import math
import time
from importlib import metadata

RATINABOX_MISSING = (
    'RatInABox is not installed (pip install "predinav[ratinabox]"): no peer figures'
)

_clock = time.thread_time
"""The bench's clock: CPU time of the calling thread (RatInABox runs in it)."""


def _ratinabox():
    """RatInABox, or None when it cannot be imported."""
    try:
        return importlib.import_module("ratinabox")
    except ImportError:
        return None


def ratinabox_rate(updates: int, seed: int, warmup: int = 50) -> dict:
    """RatInABox's random foraging in its default 1 m square box, ``updates`` calls of
    ``Agent.update()`` after ``warmup`` untimed ones, with the motion parameters ``predinav
    track --motion ratinabox`` uses.

    Returns ``ratinabox_steps_per_s`` (None, with a ``note``, when RatInABox is missing).
    RatInABox draws from NumPy's global generator: it is seeded from ``seed`` and restored.
    """
    from predinav.motion.sources import ForagingParams, foraging_agent, seeded_global_numpy

    rib = _ratinabox()
    if rib is None:
        return {"ratinabox_steps_per_s": None, "ratinabox_updates": 0, "note": RATINABOX_MISSING}
    params = ForagingParams()
    with seeded_global_numpy(seed):
        env = rib.Environment(params={"scale": 1.0, "aspect": 1.0, "dimensionality": "2D"})
        agent = foraging_agent(rib, env, params)
        for _ in range(warmup):
            agent.update(dt=params.dt)
        t0 = _clock()
        for _ in range(updates):
            agent.update(dt=params.dt)
        elapsed = _clock() - t0
    return {
        "ratinabox_steps_per_s": updates / elapsed if elapsed > 0 else math.inf,
        "ratinabox_updates": updates,
        "ratinabox_version": metadata.version("ratinabox"),
        "note": "Agent.update() only (random foraging, 1 m box, no holes, no cells), "
        "timed in the same process and clock as the step section",
    }


def ratio_to_peer(steps_per_s: float, peer_steps_per_s: float | None) -> float | None:
    """The model's full step rate over the peer's update rate (None without a peer)."""
    if peer_steps_per_s is None or not peer_steps_per_s > 0:
        return None
    return steps_per_s / peer_steps_per_s
