"""The viewer's seam to the task controllers (``predinav.tasks``): R repeat, H homing, S shortcut.

The controllers live above the model (it knows no tasks) and read its public state; the viewer asks
each for its next command and wraps the model's step in the controller's inhibition of tracking
switches (Sec. 4.8: only the next place cell of the sequence may become the reference).

Which sequence R and H use: the place cells the agent went through while it was driven by the
arrow keys or the scenario's route (``route_sequence``), i.e. the route the user showed it.
- H (homing, Sec. 4.9) goes back along that sequence from the place cell of it nearest to the
  agent (by Eq. 3) to its first place cell;
- R (repeat, Sec. 4.8) goes forward along it from the place cell of it nearest to the agent to
  its last one: press H to come home, then R to replay the route;
- S (shortcut, Sec. 4.10) heads for the selected place cell by the straight lines the view allows.
"""

from __future__ import annotations

import contextlib
import importlib
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from predinav.errors import PredinavError

if TYPE_CHECKING:
    from predinav.sim.agent import Command
    from predinav.viewer.state import Mode, ViewerState


class TaskUnavailable(PredinavError):
    """A task key was pressed but its controller cannot run here (missing or not applicable)."""


def _tasks():
    try:
        return importlib.import_module("predinav.tasks")
    except ModuleNotFoundError as exc:
        if exc.name in ("predinav.tasks", "predinav"):
            return None
        raise


class TaskDriver:
    """One running controller: ``next_command()`` (None: ended), ``outcome()``, ``stepping()``."""

    def __init__(self, controller, state: ViewerState, max_steps: int) -> None:
        self.controller = controller
        self.state = state
        self.max_steps = int(max_steps)
        self.steps = 0
        self._budget_spent = False

    def next_command(self) -> Command | None:
        """The controller's command for the model's last estimate, or None when it has ended
        (reached, stuck) or has used its step budget."""
        if self.steps >= self.max_steps:
            self._budget_spent = True
            return None
        st = self.state
        command = self.controller.command(st.navigator, st.estimate)
        if command is not None:
            self.steps += 1
        return command

    def outcome(self) -> str:
        """How the task ended: "reached", "stuck" or "budget" (and after how many steps)."""
        if self._budget_spent:
            what = "budget"
        else:
            out = self.controller.outcome
            what = "ended" if out is None else str(out)
        return f"{what} after {self.steps} steps"

    @contextlib.contextmanager
    def stepping(self) -> Iterator[None]:
        """Around the model's step: the controller's inhibition of tracking switches, if any."""
        base = importlib.import_module("predinav.tasks.base")
        allowed = getattr(self.controller, "allowed_switches", None)
        with base.inhibit_switching(self.state.navigator, allowed):
            yield


def _nearest_in_sequence(state: ViewerState, sequence: list[int]) -> int:
    """Index of the sequence's place cell nearest to the agent (Eq. 3), the active one if in it."""
    nav = state.navigator
    if nav.active_id in sequence:
        return sequence.index(nav.active_id)
    best, best_d = len(sequence) - 1, np.inf
    for k, cid in enumerate(sequence):
        ego = nav.egocentric_position(cid)
        if ego is not None and float(np.hypot(*ego)) < best_d:
            best, best_d = k, float(np.hypot(*ego))
    return best


def make_task(mode: Mode, state: ViewerState) -> TaskDriver:
    """The controller of ``mode`` (repeat, homing, shortcut) driving ``state``'s agent."""
    from predinav.viewer.state import Mode

    tasks = _tasks()
    if tasks is None:
        raise TaskUnavailable(f"{mode}: the task controllers (predinav.tasks) are not available")
    params = tasks.TaskParams().for_scenario(state.scenario)
    sequence = state.route_sequence()
    if mode is Mode.SHORTCUT:
        goal = state.selected_cell
        if goal is None or goal not in state.navigator.graph:
            raise TaskUnavailable("shortcut: click a place cell first (the goal)")
        if goal == state.navigator.active_id:
            raise TaskUnavailable(f"shortcut: place cell {goal} is where the agent is")
        controller = tasks.ShortcutController(goal, params)
    elif len(sequence) < 2:
        raise TaskUnavailable(f"{mode}: drive a route first (it has {len(sequence)} place cell)")
    elif mode is Mode.HOMING:
        k = _nearest_in_sequence(state, sequence)
        if k == 0:
            raise TaskUnavailable("homing: the agent is already at the route's first place cell")
        controller = tasks.HomingController(sequence[: k + 1], params)
    elif mode is Mode.REPEAT:
        k = _nearest_in_sequence(state, sequence)
        if k == len(sequence) - 1:
            raise TaskUnavailable(
                "repeat: the agent is at the route's last place cell (press H to go home first)"
            )
        controller = tasks.RepeatController(sequence, params, start_index=k)
    else:
        raise TaskUnavailable(f"{mode} is not a task")
    return TaskDriver(controller, state, params.max_steps)
