"""Shortcut finding (Sec. 4.8 end, 4.10, 5.6, Eq. 3, Fig. 15).

Every step, Eq. 3 gives the position of every place cell connected to the active one in the
egocentric frame (``egocentric_positions``). A place cell is reachable when it is in the field of
view and the current context shows no cue near the straight segment to it (``reachable``). Of
the reachable place cells, the agent heads for the one closest to the goal, measured along the
graph (the remaining route: the paper's agent first heads for "the most distant place cell that it
can observe" along the sequence, Fig. 15). It keeps that target until it reaches it or sees a
place cell that is closer to the goal by ``improvement``. When no reachable place cell improves on
where it is, it follows the graph's shortest sequence toward the goal (the goal controller's way).

On the way the Navigator creates a new sequence of place cells, and links it to the graph when it
recognises a known place cell (Sec. 4.6); from then on the estimates of the targets come through
the new link.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from predinav.tasks.base import (
    Command,
    Outcome,
    TaskError,
    TaskParams,
    egocentric_positions,
    reachable,
    steer,
)

if TYPE_CHECKING:
    from predinav.model.navigator import Estimate, Navigator


class ShortcutController:
    """Reach place cell ``goal`` taking the straight lines the view allows (Sec. 4.10)."""

    name = "shortcut"

    def __init__(self, goal: int, params: TaskParams | None = None) -> None:
        self.goal = int(goal)
        self.params = params or TaskParams()
        self.outcome: Outcome | None = None
        self.target: int | None = None
        self.best: float | None = None
        """The graph distance to the goal of the last place cell reached (or of the start)."""
        self.shortcuts: list[tuple[int, int]] = []
        """(step, place cell) each time a reachable place cell became the target."""
        self._version = -1
        self._to_goal: dict[int, float] = {}
        self._t = -1

    def _distances(self, nav: Navigator) -> dict[int, float]:
        """Graph distance (sum of edge lengths, BU) of every place cell to the goal."""
        if nav.graph.version != self._version:
            if self.goal not in nav.graph:
                raise TaskError(f"shortcut: the graph has no place cell {self.goal}")
            self._to_goal = {k: r.length for k, r in nav.graph.reach_from(self.goal).items()}
            self._version = nav.graph.version
        return self._to_goal

    def command(self, nav: Navigator, estimate: Estimate) -> Command | None:
        self._t += 1
        if nav.active_id is None:
            return ("turn", 0.0)
        p = self.params
        to_goal = self._distances(nav)
        ego = egocentric_positions(nav)
        if self.goal not in ego:
            self.outcome = Outcome.STUCK
            return None
        goal_ego = ego[self.goal]
        if float(np.hypot(*goal_ego)) <= p.goal_radius:
            self.outcome = Outcome.REACHED
            return None
        if self.best is None:
            self.best = to_goal.get(nav.active_id, np.inf)
        # the current target reached: it becomes the reference
        if self.target is not None:
            if self.target not in ego:
                self.target = None
            elif float(np.hypot(*ego[self.target])) <= p.waypoint_radius:
                self.best = min(self.best, to_goal.get(self.target, np.inf))
                self.target = None
        current = self.best if self.target is None else to_goal.get(self.target, np.inf)
        ids = [k for k in ego if k in to_goal and to_goal[k] < current - p.improvement]
        if self.goal in ego and self.goal not in ids and current > 0:
            ids.append(self.goal)
        if ids:
            pts = np.array([ego[k] for k in ids])
            ok = reachable(pts, nav.context, p)
            if np.any(ok):
                cand = [k for k, good in zip(ids, ok, strict=True) if good]
                best = min(cand, key=lambda k: (to_goal[k], float(np.hypot(*ego[k]))))
                if best != self.target:
                    self.shortcuts.append((self._t, best))
                self.target = best
        if self.target is None:
            # nothing better in sight: the next place cell on the graph's way to the goal
            path = nav.graph.shortest_path(nav.active_id, self.goal)
            if path is None:
                self.outcome = Outcome.STUCK
                return None
            nxt = next(
                (k for k in path if float(np.hypot(*ego[k])) > p.waypoint_radius), self.goal
            )
            return steer(ego[nxt], p)
        return steer(ego[self.target], p)
