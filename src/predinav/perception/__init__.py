"""Cue detection from per-ray ranges (and colours): shared by the simulator and real sensors.

``detect_cues`` turns one view's ray data into a Context of typed cues (faces, corners, colour
changes, hits); ``perceive`` passes exact cues through the tanh depth model and seeded noise.
"""

from predinav.perception.cues import (
    CueParams,
    detect_cues,
    detect_face_cues,
    detect_geometric_cues,
)
from predinav.perception.depth import decode_depth, encode_depth, perceive

__all__ = [
    "CueParams",
    "decode_depth",
    "detect_cues",
    "detect_face_cues",
    "detect_geometric_cues",
    "encode_depth",
    "perceive",
]
