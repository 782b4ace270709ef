"""Animal motion as a source of the agent's commands, through RatInABox (optional).

- ``track_motion(scenario, motion, steps, seed) -> TrackResult``: the Navigator tracked while the
  agent follows RatInABox's random foraging (``"ratinabox"``) or the real rat of Sargolini et al.
  (2006) that RatInABox ships (``"sargolini"``), scaled to the world.
- ``PathFollower``, ``FreeSpace``, ``free_path``: a dense path played with arrow-key commands in
  free space. ``load_sargolini``, ``foraging_path``, ``sargolini_path``: the sources.
"""

from predinav.motion.paths import FollowerParams, FreeSpace, MotionError, PathFollower, free_path
from predinav.motion.sources import (
    ForagingParams,
    RatTrajectory,
    box_mapping,
    foraging_path,
    load_sargolini,
    sargolini_path,
)
from predinav.motion.track import MOTIONS, TrackConfig, TrackResult, motion_path, track_motion

__all__ = [
    "MOTIONS",
    "FollowerParams",
    "ForagingParams",
    "FreeSpace",
    "MotionError",
    "PathFollower",
    "RatTrajectory",
    "TrackConfig",
    "TrackResult",
    "box_mapping",
    "foraging_path",
    "free_path",
    "load_sargolini",
    "motion_path",
    "sargolini_path",
    "track_motion",
]
