"""The exceptions predinav raises on bad input; the CLI turns them into one clear line."""

from __future__ import annotations


class PredinavError(Exception):
    """Base class of every error predinav reports to its user."""


class ScenarioError(PredinavError):
    """A scenario file (or a bundled scenario name) is malformed or unknown."""


class ContextError(PredinavError, ValueError):
    """A context is malformed: wrong shapes, non-finite positions, unknown cue types."""


class MapFileError(PredinavError):
    """A saved map file is corrupt, from a newer schema, or not a predinav map."""


class DatasetError(PredinavError):
    """A sensor log or dataset cannot be read or is not where it should be."""


class DependencyMissing(PredinavError, ImportError):
    """An optional dependency is needed; the message says which extra to install."""


class SweepError(PredinavError):
    """A sweep spec is malformed (an unknown parameter path, a value of the wrong type), or a
    results table does not belong to the sweep that is writing to it."""


class StepCapError(PredinavError):
    """A run took more steps than its route can need (see ``predinav.sim.route_step_cap``):
    the agent is stuck or circling, so the run is stopped instead of looping forever."""


class PredinavWarning(UserWarning):
    """Base class of the warnings predinav emits (filter them with this category)."""


class ContextTruncatedWarning(PredinavWarning):
    """A context longer than ``PlaceCellParams.max_cues`` was cut to that size when stored."""
