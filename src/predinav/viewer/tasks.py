"""The viewer's seams to the task controllers (``predinav.tasks``) and the map file
(``predinav.store``): both are optional at run time, and their absence is one clear message."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from predinav.errors import PredinavError

if TYPE_CHECKING:
    from predinav.model.navigator import Navigator
    from predinav.sim.agent import Command
    from predinav.viewer.state import Mode, ViewerState


class TaskUnavailable(PredinavError):
    """A task key was pressed but its controller cannot run here (missing or not applicable)."""


class TaskDriver(Protocol):
    """What the viewer needs from a task: the next command (None: the task has ended)."""

    def next_command(self) -> Command | None: ...

    def outcome(self) -> str: ...


def _module(name: str):
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and name.startswith(exc.name):
            return None
        raise


def make_task(mode: Mode, state: ViewerState) -> TaskDriver:
    """The controller of ``mode`` (repeat, homing, shortcut) driving ``state``'s agent."""
    tasks = _module("predinav.tasks")
    if tasks is None:
        raise TaskUnavailable(f"{mode}: the task controllers (predinav.tasks) are not available")
    raise TaskUnavailable(f"{mode}: predinav.tasks has no controller the viewer knows")


def save_map(navigator: Navigator, path: Path) -> Path:
    """Write the navigator's graph to ``path`` with the map store (issue 6)."""
    store = _module("predinav.store")
    if store is None or not hasattr(store, "save_map"):
        raise PredinavError(
            f"cannot save the map to {path}: the map store (predinav.store) is not available"
        )
    store.save_map(navigator, path)
    return path
