"""Shortcut finding (Sec. 4.8 end, 4.10, 5.6, Eq. 3, Fig. 15).

Every step, Eq. 3 gives the position of every place cell connected to the active one in the
egocentric frame (``egocentric_positions``). A place cell is reachable when it is in the field of
view and nothing seen lies near the straight segment to it (``reachable``): no cue of the current
context, no point of the polar view (Sec. 4.8: "no observable elements between the agent and
p_Pi"), and no point of a short memory of the near view (the 180 degree field of view does not
show the wall the agent walks along, which a turn toward a target would hit). Of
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
    egocentric_positions,
    reachable,
    steer,
)

if TYPE_CHECKING:
    from predinav.model.navigator import Estimate, Navigator


class ShortcutController(Controller):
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
        self._view = np.zeros((0, 2))
        self._memory: list[np.ndarray] = []
        self._anchor: int | None = None
        self._tabu: dict[int, int] = {}

    def see(self, points: np.ndarray) -> None:
        """The current polar view as egocentric points (``view_points``), from the run loop."""
        self._view = np.asarray(points, float).reshape(-1, 2)

    def _obstacles(self, nav: Navigator) -> np.ndarray:
        """The cues and polar view of now, plus a short memory of the near view of the last
        ``memory_steps`` steps, moved by the model's own pose estimates: the 180 degree field of
        view does not show the wall the agent is walking along, which a turn would hit."""
        p = self.params
        now = np.vstack([nav.context.xy, self._view])
        if self._anchor is None or nav.graph.relative_position(nav.active_id, self._anchor) is None:
            self._anchor, self._memory = nav.active_id, []
        rel = nav.graph.relative_position(nav.active_id, self._anchor)
        here = nav.position - rel  # the agent in the anchor's frame
        c, s = np.cos(nav.heading), np.sin(nav.heading)
        near = now[np.hypot(now[:, 0], now[:, 1]) <= p.memory_radius]
        if self._t % p.memory_every == 0 and len(near):
            self._memory.append(near @ np.array([[c, s], [-s, c]]) + here)
            self._memory = self._memory[-(p.memory_steps // p.memory_every) :]
        if not self._memory:
            return now
        old = np.vstack(self._memory) - here
        return np.vstack([now, old @ np.array([[c, -s], [s, c]])])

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
        obstacles = self._obstacles(nav)
        keep = replace(p, clearance=p.keep_clearance, fov_margin_deg=0.0, max_target_distance=1e9)
        now = np.vstack([nav.context.xy, self._view])
        if self.target is not None and not reachable(ego[self.target][None], now, keep)[0]:
            # the way to the target turned out blocked (a turn showed a wall): drop it for a while
            self._tabu[self.target] = self._t + p.tabu_steps
            self.target = None
        current = self.best if self.target is None else to_goal.get(self.target, np.inf)
        ids = [
            k for k in ego
            if k in to_goal and to_goal[k] < current - p.improvement
            and self._tabu.get(k, -1) < self._t
        ]  # fmt: skip
        if self.goal in ego and self.goal not in ids and current > 0:
            ids.append(self.goal)
        if ids:
            pts = np.array([ego[k] for k in ids])
            ok = reachable(pts, obstacles, p)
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
            nxt = next((k for k in path if float(np.hypot(*ego[k])) > p.waypoint_radius), self.goal)
            return steer(avoid(ego[nxt], now, p), p)
        return steer(avoid(ego[self.target], now, p), p)
