"""Repeat (forward, Sec. 4.8 and 5.4, Fig. 12) and homing (backward, Sec. 4.9 and 5.4, Fig. 13).

Both move along a sequence of place cells: the target is the next place cell of the sequence, at
the position given by Eq. 3 (the agent's estimate in the active place cell plus the graph's
relative positions, ``Navigator.egocentric_position``). The agent turns toward it, then moves
forward; when the target is within ``waypoint_radius``, the next one becomes the target. Only the
next place cell of the sequence is considered, never the other neighbours.

Homing is the same mechanism run backward from the last place cell to the first (Sec. 4.9): the
previous place cells designate the positions to reach, through visual odometry alone; the
Navigator creates a new sequence of place cells on the way when it cannot recognise the old
ones, and corrects the drift when it recognises one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from predinav.tasks.base import (
    Command,
    Controller,
    Outcome,
    TaskError,
    TaskParams,
    avoid,
    reachable,
    steer,
    wrap_angle,
)

if TYPE_CHECKING:
    from predinav.model.navigator import Estimate, Navigator


class RepeatController(Controller):
    """Follow ``sequence`` (place cell ids) from its first cell to its last (Sec. 4.8).

    ``start_index`` is the first target (1: the agent stands at the first place cell). The run is
    reached when the last place cell's estimate is within ``goal_radius``.
    """

    name = "repeat"

    def __init__(
        self, sequence: Sequence[int], params: TaskParams | None = None, start_index: int = 0
    ) -> None:
        seq = [int(c) for c in sequence]
        if not seq:
            raise TaskError(f"{self.name}: the sequence of place cells is empty")
        if not 0 <= start_index < len(seq):
            raise TaskError(f"{self.name}: start_index {start_index} outside the sequence")
        self.sequence = seq
        self.params = params or TaskParams()
        self.index = start_index
        self.outcome: Outcome | None = None
        self._view: np.ndarray | None = None
        self._detour: tuple[float, int] | None = None

    def see(self, points: np.ndarray) -> None:
        """The current polar view as egocentric points (``view_points``), for ``avoid``."""
        self._view = np.asarray(points, float).reshape(-1, 2)

    @property
    def target(self) -> int | None:
        return self.sequence[self.index] if self.index < len(self.sequence) else None

    def allowed_switches(self, active: int) -> set[int] | None:
        """Sec. 4.8: only the next place cell of the sequence may become the reference."""
        return {self.target} if self.target is not None else set()

    def command(self, nav: Navigator, estimate: Estimate) -> Command | None:
        if nav.active_id is None:
            return ("turn", 0.0)  # nothing seen yet: wait for a view
        p = self.params
        while True:
            target = self.sequence[self.index]
            last = self.index == len(self.sequence) - 1
            if target not in nav.graph:
                self.outcome = Outcome.STUCK
                return None
            ego = nav.egocentric_position(target)
            if ego is None:  # the graph no longer connects the target: no way on
                self.outcome = Outcome.STUCK
                return None
            dist = float(np.hypot(*ego))
            if dist <= (p.goal_radius if last else p.waypoint_radius):
                if last:
                    self.outcome = Outcome.REACHED
                    return None
                self.index += 1
                continue
            if not last and dist <= p.skip_radius and self._blocked(ego):
                # drift put this place cell's estimate inside or behind what the agent sees:
                # it cannot be reached, so the next one becomes the target
                self.index += 1
                continue
            return self._steer(nav, ego)

    def _blocked(self, ego: np.ndarray) -> bool:
        """Whether the view shows something within the agent's clearance on the way to ``ego``."""
        if self._view is None or len(self._view) == 0:
            return False
        p = self.params
        probe = replace(
            p, clearance=p.body_clearance, fov_deg=360.0, fov_margin_deg=0.0,
            max_target_distance=1e9,
        )  # fmt: skip
        return not bool(reachable(ego[None], self._view, probe)[0])

    def _steer(self, nav: Navigator, ego: np.ndarray) -> Command:
        """Toward ``ego``; around what blocks the way (``avoid``), keeping a detour's heading for
        ``detour_steps`` steps so that the agent does not hesitate between detour and target."""
        p = self.params
        if self._detour is not None:
            heading, left = self._detour
            if left > 0:
                bearing = float(wrap_angle(heading - nav.heading))
                if abs(bearing) > p.heading_tolerance:
                    return ("turn", float(np.clip(bearing, -p.turn_rate, p.turn_rate)))
                self._detour = (heading, left - 1)
                return ("forward", p.speed)
            self._detour = None
        obstacles = nav.context.xy if self._view is None else self._view
        aim = avoid(ego, obstacles, p)
        if aim is not ego and not np.array_equal(aim, ego):
            self._detour = (nav.heading + math.atan2(aim[1], aim[0]), p.detour_steps)
            return self._steer(nav, ego)
        return steer(aim, p)


class HomingController(RepeatController):
    """Backward navigation (Sec. 4.9): from the last place cell of ``sequence`` back to its first,
    by visual odometry through the grid cells' relative positions."""

    name = "homing"

    def __init__(self, sequence: Sequence[int], params: TaskParams | None = None) -> None:
        back = [int(c) for c in sequence][::-1]
        super().__init__(back, params, start_index=1 if len(back) > 1 else 0)
        self._first_new: int | None = None

    def allowed_switches(self, active: int) -> _NewCells:
        """Sec. 4.9: the agent tracks on the new sequence it creates on the way back (place cells
        created during homing); the old place cells, recorded facing the other way, come back
        only through recognition (Sec. 4.6), which checks that their context matches."""
        return _NewCells(self._first_new if self._first_new is not None else 1 << 62)

    def command(self, nav: Navigator, estimate: Estimate) -> Command | None:
        if self._first_new is None:
            self._first_new = len(nav.graph)
        return super().command(nav, estimate)


class _NewCells:
    """The set of place cell ids >= ``first`` (the cells created since a task started)."""

    def __init__(self, first: int) -> None:
        self.first = first

    def __contains__(self, cell: object) -> bool:
        return isinstance(cell, int) and cell >= self.first


class GoalController(Controller):
    """Go to a place cell: the graph's shortest sequence from the active place cell, then repeat
    along it (Sec. 4.8). The sequence is planned at the first step and again whenever the graph
    no longer connects the current sequence."""

    name = "goal"

    def __init__(self, goal: int, params: TaskParams | None = None) -> None:
        self.goal = int(goal)
        self.params = params or TaskParams()
        self.outcome: Outcome | None = None
        self._repeat: RepeatController | None = None
        self._view: np.ndarray | None = None
        self.path: list[int] | None = None

    @property
    def target(self) -> int | None:
        return None if self._repeat is None else self._repeat.target

    def see(self, points: np.ndarray) -> None:
        self._view = np.asarray(points, float).reshape(-1, 2)
        if self._repeat is not None:
            self._repeat.see(self._view)

    def allowed_switches(self, active: int) -> set[int] | None:
        return None if self._repeat is None else self._repeat.allowed_switches(active)

    def _plan(self, nav: Navigator) -> bool:
        if self.goal not in nav.graph:
            raise TaskError(f"goal: the graph has no place cell {self.goal}")
        path = nav.graph.shortest_path(nav.active_id, self.goal)
        if path is None:
            return False
        self.path = path
        self._repeat = RepeatController(path, self.params, start_index=0)
        if self._view is not None:
            self._repeat.see(self._view)
        return True

    def command(self, nav: Navigator, estimate: Estimate) -> Command | None:
        if nav.active_id is None:
            return ("turn", 0.0)
        if self._repeat is None and not self._plan(nav):
            self.outcome = Outcome.STUCK
            return None
        cmd = self._repeat.command(nav, estimate)
        if cmd is None and self._repeat.outcome is Outcome.STUCK:
            # a link of the planned sequence disappeared (Sec. 4.7): plan again once
            if self._plan(nav):
                cmd = self._repeat.command(nav, estimate)
        if cmd is None:
            self.outcome = self._repeat.outcome
        return cmd
