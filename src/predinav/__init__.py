"""predinav: predictive bio-inspired visual navigation.

An implementation of Gay, Le Run, Pissaloux, Romeo and Lecomte, "Towards a Predictive Bio-Inspired
Navigation Model", Information 12(3):100, 2021 (CC BY 4.0), and of the 2D block-world simulator of
its Section 5.1. Importing the package has no side effects; heavy modules load when used.
"""

from predinav.context import Context, CueType
from predinav.errors import (
    ContextError,
    DatasetError,
    DependencyMissing,
    MapFileError,
    PredinavError,
    ScenarioError,
)
from predinav.self_motion import SelfMotion, SelfMotionError

__version__ = "0.1.0"

__all__ = [
    "Context",
    "ContextError",
    "CueType",
    "DatasetError",
    "DependencyMissing",
    "MapFileError",
    "PredinavError",
    "ScenarioError",
    "SelfMotion",
    "SelfMotionError",
    "__version__",
]
