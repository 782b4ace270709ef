"""Using the navigation graph (Sec. 4.8-4.10): controllers that turn the model's state into
motion commands, one per task: repeat (forward), homing (backward), shortcut finding, and going
to a place cell. They read only the Navigator's public state, never ground truth."""

from predinav.tasks.base import (
    Command,
    Controller,
    Experimenter,
    Outcome,
    TaskError,
    TaskParams,
    TaskRun,
    avoid,
    egocentric_positions,
    place_agent,
    reachable,
    route_sequence,
    run_task,
    set_context_update,
    set_recognition,
    steer,
    view_points,
)
from predinav.tasks.repeat import GoalController, HomingController, RepeatController
from predinav.tasks.shortcut import ShortcutController

__all__ = [
    "Command",
    "Controller",
    "Experimenter",
    "GoalController",
    "HomingController",
    "Outcome",
    "RepeatController",
    "ShortcutController",
    "TaskError",
    "TaskParams",
    "TaskRun",
    "avoid",
    "egocentric_positions",
    "place_agent",
    "reachable",
    "route_sequence",
    "run_task",
    "set_context_update",
    "set_recognition",
    "steer",
    "view_points",
]
