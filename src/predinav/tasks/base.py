"""Shared parts of the navigation tasks (Sec. 4.8-4.10): parameters, outcomes, steering and
``run_task``.

A controller turns the model's state (the Navigator's estimate, active place cell, graph and last
context) into one motion command per step, in the simulator's format: ``("turn", radians)`` or
``("forward", BU)``. It never reads ground truth. ``run_task`` drives the model through the one
run loop (``predinav.session``), with the controller as the driver, the controller's restriction
of tracking switches in force, and a stop when the controller is stuck or out of steps. Every run
ends with an ``Outcome``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import TYPE_CHECKING, Literal

import numpy as np

from predinav.errors import PredinavError
from predinav.session import Driver, Session
from predinav.session import route_sequence as route_sequence
from predinav.session import true_origin as true_origin

if TYPE_CHECKING:
    from predinav.model.navigator import Estimate, Navigator

Command = tuple[Literal["turn", "forward"], float]
"""The simulator's motion command: ("turn", radians, CCW positive) or ("forward", BU)."""


class TaskError(PredinavError, ValueError):
    """A task is set up wrongly (unknown place cell, empty sequence, bad parameter)."""


class Outcome(StrEnum):
    """How a task run ended."""

    REACHED = "reached"
    """The model's estimate of the goal place cell came within ``TaskParams.goal_radius``."""
    STUCK = "stuck"
    """The model's estimate did not move by ``stuck_distance`` over ``stuck_window`` steps, or the
    controller had no way on (goal not connected, nothing reachable after a full turn)."""
    BUDGET = "budget"
    """``TaskParams.max_steps`` steps were taken before the goal was reached."""


@dataclass(frozen=True)
class TaskParams:
    """Parameters of the controllers and of a task run (lengths in BU, angles in degrees).

    The paper gives none of these numbers; the defaults are ours and are documented here.
    """

    goal_radius: float = 0.3
    """The goal is reached when the model's estimate of the goal place cell (Eq. 3) is within
    this distance: one grid spacing (0.3 BU, Sec. 5.2), the model's own resolution."""
    waypoint_radius: float = 0.3
    """A place cell of a sequence is passed, and the next one becomes the target, when its
    estimated position is within this distance (Sec. 4.8: "when the agent is close to P_k+1")."""
    heading_tolerance_deg: float = 4.0
    """The agent turns in place until the target's bearing is within this, then moves forward
    (Sec. 5.1: "aligns itself towards the next place cell, then moves forward")."""
    speed: float = 0.05
    """Forward step (BU per step), at most the scenario's (``for_scenario``)."""
    turn_rate_deg: float = 5.0
    """Largest turn per step (degrees), at most the scenario's (``for_scenario``)."""
    fov_deg: float = 180.0
    """The eye's field of view (Sec. 5.1): a place cell is visible only within it (shortcuts)."""
    fov_margin_deg: float = 5.0
    """A place cell counts as visible only this far inside the field of view."""
    clearance: float = 0.5
    """Shortcut reachability (Sec. 4.8, 4.10): the straight segment to a place cell must pass no
    observed cue and no point of the polar view nearer than this (the agent's radius, 0.2 BU,
    plus a margin for the depth and drift errors)."""
    keep_clearance: float = 0.3
    """Shortcut: the current target is dropped when the current view shows an obstacle nearer
    than this to the way (the agent's radius, 0.2 BU, plus a margin); smaller than
    ``clearance`` so that a chosen target does not flicker."""
    improvement: float = 1.0
    """Shortcut: a reachable place cell replaces the current target only when its graph distance
    to the goal is shorter by at least this much (BU), so that the target does not flicker."""
    max_target_distance: float = 25.0
    """Shortcut: place cells estimated farther than this are not considered (far cues are seen
    with the least depth precision, Sec. 5.1)."""
    memory_steps: int = 60
    """Shortcut: the near view of this many past steps is kept (moved by the model's estimates)
    so that walls beside or behind the agent, outside the field of view, still block a way."""
    memory_every: int = 3
    """Shortcut: one view in this many enters the short memory."""
    memory_radius: float = 3.0
    """Shortcut: only view points within this distance enter the short memory."""
    tabu_steps: int = 40
    """Shortcut: a target found blocked on the way is not chosen again for this many steps."""
    skip_radius: float = 1.0
    """Repeat and homing: a place cell of the sequence (not the last) estimated within this
    distance but behind something the agent sees is passed over (drift put it in a wall)."""
    body_clearance: float = 0.3
    """Local avoidance: the agent's radius (0.2 BU) plus a margin; see ``avoid``."""
    lookahead: float = 0.5
    """Local avoidance: how far ahead (BU) the way must be clear."""
    avoid_step_deg: float = 10.0
    """Local avoidance: the detour directions tried, every this many degrees."""
    detour_steps: int = 10
    """Local avoidance: a detour's heading is kept for this many forward steps (0.5 BU)."""
    max_steps: int = 8000
    """The step budget of a run."""
    stuck_window: int = 200
    """Steps over which the estimate must move ``stuck_distance`` (covers a full turn, 72 steps
    at 5 degrees per step, with room to spare)."""
    stuck_distance: float = 0.1

    def __post_init__(self) -> None:
        for name in (
            "goal_radius", "waypoint_radius", "heading_tolerance_deg", "speed", "turn_rate_deg",
            "fov_deg", "clearance", "keep_clearance", "max_target_distance", "stuck_distance",
            "body_clearance", "lookahead", "avoid_step_deg", "skip_radius",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise TaskError(f"TaskParams.{name} must be a positive finite number, got {v!r}")
        for name in ("fov_margin_deg", "improvement"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise TaskError(f"TaskParams.{name} must be a finite number >= 0, got {v!r}")
        for name in (
            "max_steps", "stuck_window", "memory_steps", "memory_every", "tabu_steps",
            "detour_steps",
        ):  # fmt: skip
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise TaskError(f"TaskParams.{name} must be an int >= 1, got {v!r}")

    @property
    def turn_rate(self) -> float:
        return math.radians(self.turn_rate_deg)

    @property
    def heading_tolerance(self) -> float:
        return math.radians(self.heading_tolerance_deg)

    def for_scenario(self, scenario) -> TaskParams:
        """The same parameters with the scenario's speed and turn rate (``Scenario``) where
        they are lower than these (the agent cannot go faster than the scenario allows)."""
        return replace(
            self,
            speed=min(self.speed, float(scenario.speed)),
            turn_rate_deg=min(self.turn_rate_deg, math.degrees(scenario.turn_rate)),
        )


class Controller:
    """What ``run_task`` drives: one command per step from the model's state, or None when the
    controller has finished (then ``outcome`` says how).

    Subclasses implement ``command``; ``allowed_switches`` (which neighbours tracking may switch
    to, Sec. 4.8) and ``see`` (the polar view of each step, for controllers that avoid what they
    see) have defaults that restrict nothing and ignore the view.
    """

    name: str = "controller"
    outcome: Outcome | None = None
    target: int | None = None
    """The place cell the controller heads for now (None: none)."""

    def command(self, nav: Navigator, estimate: Estimate) -> Command | None:
        raise NotImplementedError

    def allowed_switches(self, active: int) -> set[int] | None:
        """The neighbours of ``active`` that tracking may switch to (None: all of them)."""
        return None

    def see(self, points: np.ndarray) -> None:
        """The polar view of the step as egocentric points (N, 2) (default: not used)."""


# the model's state, read through its public API ---------------------------------------------------
def egocentric_positions(nav: Navigator) -> dict[int, np.ndarray]:
    """Eq. 3 for every place cell connected to the active one: its position in the agent's
    egocentric frame (x forward, y left), through the graph's shortest sequences (Sec. 4.10), or
    from the relaxed poses when the map corrects itself."""
    if nav.active_id is None:
        return {}
    mp = nav.map_relaxation
    if mp is not None and mp.in_map(nav.active_id):
        # the relaxed poses, seen from the active place cell's frame (Navigator's Eq. 3)
        from predinav.model.posegraph import se2_relative

        keys, poses = mp.map_arrays()
        ids = keys.tolist()
        rel = se2_relative(mp.pose(nav.active_id)[None], poses)[:, :2] - nav.position
    else:
        reach = nav.graph.reach_from(nav.active_id)
        ids = list(reach)
        rel = np.array([reach[i].position for i in ids]) - nav.position  # (K, 2) allocentric
    c, s = math.cos(-nav.heading), math.sin(-nav.heading)
    ego = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]], axis=1)
    return dict(zip(ids, ego, strict=True))


def reachable(targets: np.ndarray, obstacles: np.ndarray, params: TaskParams) -> np.ndarray:
    """Which egocentric points (K, 2) can be reached in a straight line (Sec. 4.8, 4.10): inside
    the field of view, not too far, and no obstacle point (M, 2), egocentric (the context's cues
    and the polar view's hits), within ``clearance`` of the segment from the agent to the point.
    Returns a boolean array (K,)."""
    pts = np.asarray(targets, float).reshape(-1, 2)
    bearing = np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))
    visible = np.abs(bearing) <= params.fov_deg / 2 - params.fov_margin_deg
    visible &= np.hypot(pts[:, 0], pts[:, 1]) <= params.max_target_distance
    obs = np.asarray(obstacles, float).reshape(-1, 2)
    if len(obs) == 0 or not np.any(visible):
        return visible
    seg = pts[:, None, :]  # (K, 1, 2)
    denom = np.maximum(np.sum(pts**2, axis=1), 1e-12)[:, None]  # (K, 1)
    t = np.clip(np.sum(seg * obs[None, :, :], axis=-1) / denom, 0.0, 1.0)  # (K, M)
    d = np.hypot(t * pts[:, None, 0] - obs[None, :, 0], t * pts[:, None, 1] - obs[None, :, 1])
    return visible & ~np.any(d < params.clearance, axis=1)


def view_points(polar_depth: np.ndarray, angles: np.ndarray, depth_scale: float) -> np.ndarray:
    """The polar view (Sec. 5.1, Fig. 8b) as egocentric points (N, 2): each ray's perceived
    depth d' = tanh(d / depth_scale) turned back into a distance; rays that saw nothing (d' = 1)
    are left out. This is perception (noisy, quantised), not ground truth."""
    dp = np.asarray(polar_depth, float)
    seen = dp < 1.0 - 1e-9
    d = depth_scale * np.arctanh(np.clip(dp[seen], 0.0, 1.0 - 1e-9))
    a = np.asarray(angles, float)[seen]
    return np.stack([d * np.cos(a), d * np.sin(a)], axis=1)


def wrap_angle(angle: float) -> float:
    """An angle wrapped into (-pi, pi]."""
    a = math.fmod(angle + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def steer(target: np.ndarray, params: TaskParams) -> Command:
    """Sec. 5.1's repeat mode: turn in place toward the egocentric ``target`` until it is within
    the heading tolerance, then move forward (never past it)."""
    bearing = math.atan2(float(target[1]), float(target[0]))
    if abs(bearing) > params.heading_tolerance:
        return ("turn", float(np.clip(bearing, -params.turn_rate, params.turn_rate)))
    return ("forward", float(min(math.hypot(float(target[0]), float(target[1])), params.speed)))


def avoid(target: np.ndarray, obstacles: np.ndarray | None, params: TaskParams) -> np.ndarray:
    """Local obstacle avoidance (ours; the paper's agent moves in straight lines): when something
    seen lies within ``body_clearance`` of the next ``lookahead`` BU toward the egocentric
    ``target``, the direction turned by the smallest angle (``avoid_step_deg`` steps, up to 90
    degrees either way) whose next ``lookahead`` BU are clear, as an egocentric point; otherwise
    the target itself. Drift can put a place cell's estimate behind a corner: without this the
    agent would press against the corner until it is stuck."""
    tgt = np.asarray(target, float).reshape(2)
    if obstacles is None or len(obstacles) == 0:
        return tgt
    dist = float(np.hypot(*tgt))
    if dist < 1e-9:
        return tgt
    reach = min(dist, params.lookahead)
    base = math.atan2(float(tgt[1]), float(tgt[0]))
    steps = np.arange(0.0, 90.0 + 1e-9, params.avoid_step_deg)
    angles = np.radians(np.concatenate([[0.0], np.ravel(np.column_stack([steps[1:], -steps[1:]]))]))
    dirs = base + angles  # (D,)
    u = np.stack([np.cos(dirs), np.sin(dirs)], axis=1)  # (D, 2)
    obs = np.asarray(obstacles, float).reshape(-1, 2)
    along = u @ obs.T  # (D, M)
    lateral = np.abs(u[:, :1] * obs[None, :, 1] - u[:, 1:] * obs[None, :, 0])  # (D, M)
    # the nearest the agent comes to each point over the next ``reach`` BU; a point blocks a
    # direction when the agent would come within ``body_clearance`` of it AND nearer than it is
    # now (so that a wall the agent already touches does not block the way away from it)
    now = np.hypot(obs[:, 0], obs[:, 1])[None, :]  # (1, M)
    t = np.clip(along, 0.0, reach)
    nearest = np.hypot(along - t, lateral)  # (D, M)
    blocked = (nearest < params.body_clearance) & (nearest < now - 0.02)
    free = ~np.any(blocked, axis=1)  # (D,)
    pts = reach * u
    if free[0] or not np.any(free):
        return tgt
    k = int(np.argmax(free))
    return pts[k] * (dist / reach)


def set_context_update(nav: Navigator, enabled: bool) -> None:
    """Switch the place cells' context update (Sec. 4.4) on or off; Sec. 5.5 turns it off.
    The Navigator's runtime switch ``context_update``; its parameters are not touched."""
    nav.context_update = bool(enabled)


def set_recognition(nav: Navigator, enabled: bool) -> None:
    """Switch the recognition of known place cells at border cells (Sec. 4.6) on or off: the
    Navigator's runtime switch ``recognition``."""
    nav.recognition = bool(enabled)


def place_agent(nav: Navigator, cell_id: int, position: np.ndarray, heading: float) -> None:
    """Tell the model where the experimenter has put the agent: in place cell ``cell_id``'s frame
    at ``position`` with ``heading`` (the model's own estimate recorded when it stood there).
    Used only to start a run, never during one (``Navigator.set_pose``)."""
    if cell_id not in nav.graph:
        raise TaskError(f"place_agent: the graph has no place cell {cell_id!r}")
    nav.set_pose(cell_id, np.asarray(position, float), float(heading))


def inhibit_switching(
    nav: Navigator, allowed: Callable[[int], set[int] | None] | None
) -> AbstractContextManager[None]:
    """While active, the Navigator's tracking (Sec. 4.7) may switch only to the neighbours that
    ``allowed(active place cell)`` returns (None: all of them): ``Navigator.inhibit_switching``.
    Sec. 4.8: in repeat mode "the system will only consider the next place cell of the
    sequence, inhibiting other neighbors"; Sec. 4.9: homing tracks on its new, parallel sequence.
    """
    return nav.inhibit_switching(allowed)


# the run loop ------------------------------------------------------------------------------
@dataclass
class TaskRun:
    """What one task run did, per step (T steps). Ground truth is for the evaluation only."""

    task: str
    outcome: Outcome
    ground_truth: np.ndarray
    """True poses (T, 3) in the world frame: x, y (BU), heading (rad)."""
    estimate: np.ndarray
    """The model's estimate (T, 3) in the active place cell's frame."""
    place_cell: np.ndarray
    """Active place cell per step (T,), -1 when none."""
    target: np.ndarray
    """The controller's target place cell per step (T,), -1 when none."""
    events: list[tuple[str, ...]]
    cells_before: int
    """Number of place cells when the run started: ids from here on were created by the run."""
    recognitions: list[tuple[int, int, int]] = field(default_factory=list)
    """(step, from place cell, recognised place cell) of every recognition during the run."""
    cell_true_origin: dict[int, np.ndarray] = field(default_factory=dict)
    """World origin of the place cells created by the run (evaluation and figures only)."""
    probe: dict | None = None
    """What the probe callback captured (e.g. Fig. 14's activities), if any."""

    @property
    def steps(self) -> int:
        return int(self.ground_truth.shape[0])

    @property
    def reached(self) -> bool:
        return self.outcome is Outcome.REACHED

    @property
    def path_length(self) -> float:
        """Length of the true trajectory (BU)."""
        d = np.diff(self.ground_truth[:, :2], axis=0)
        return float(np.sum(np.hypot(d[:, 0], d[:, 1])))


ProbeFn = Callable[["Navigator", np.ndarray, int], dict | None]
"""Called each step with (navigator, true pose (3,), step); the first non-None result is kept."""


class _TaskDriver(Driver):
    """A controller as the run loop's driver, with the task's stops: the controller finished,
    the step budget is spent, or the model's estimate has not moved (stuck)."""

    def __init__(
        self, controller: Controller, params: TaskParams, probe: ProbeFn | None, nav: Navigator
    ) -> None:
        self.controller = controller
        self.params = params
        self.probe = probe
        n = params.max_steps + 1
        self.targets = np.full(n, -1, dtype=int)
        self.travel = np.zeros((n, 2))  # the estimate relative to an anchor place cell
        self.anchor = nav.active_id
        self.probed: dict | None = None
        self.outcome = Outcome.BUDGET
        self.t = 0

    def after_step(self, session: Session, est: Estimate) -> None:
        """The step hook: the view for controllers that look, the probe, the stuck window."""
        nav, t = session.navigator, self.t
        obs = session.observation
        self.controller.see(
            view_points(obs.polar_depth, obs.scan.angles, session.sim.vision.depth_scale)
        )
        if self.probe is not None and self.probed is None:
            pose = session.true_pose
            self.probed = self.probe(nav, np.array([pose.x, pose.y, pose.heading]), t)
        # stuck detection on the model's own estimate, relative to a fixed place cell
        rel = None if self.anchor is None else nav.place_cell_position(self.anchor)
        if rel is None:
            self.anchor = nav.active_id
            rel = np.zeros(2) if self.anchor is None else nav.place_cell_position(self.anchor)
            self.travel[: t + 1] = np.nan  # the anchor changed: restart the window
        self.travel[t] = -rel

    def command(self, session: Session) -> Command | None:
        p = self.params
        command = self.controller.command(session.navigator, session.estimate)
        target = self.controller.target
        self.targets[self.t] = -1 if target is None else target
        self.t += 1
        t = self.t
        if command is None:
            self.outcome = self.controller.outcome or Outcome.REACHED
            return None
        if t > p.max_steps:
            self.outcome = Outcome.BUDGET
            return None
        if t > p.stuck_window:
            window = self.travel[t - p.stuck_window : t]
            ok = window[np.all(np.isfinite(window), axis=1)]
            if len(ok) == p.stuck_window:
                span = float(np.max(np.hypot(*(ok - ok[-1]).T)))
                if span < p.stuck_distance:
                    self.outcome = Outcome.STUCK
                    return None
        return command


def run_task(
    sim,
    nav: Navigator,
    controller: Controller,
    params: TaskParams | None = None,
    probe: ProbeFn | None = None,
    on_step: Callable[[Navigator, Estimate], None] | None = None,
) -> TaskRun:
    """Drive ``sim`` (a Simulation) with ``controller`` until it finishes, gets stuck or runs out
    of steps. The Navigator sees only the views; the true poses are recorded for evaluation.
    ``on_step(nav, estimate)`` is called after every step (e.g. a map writer's ``after_step``)."""
    params = params or TaskParams()
    if not isinstance(controller, Controller):
        raise TaskError(
            f"run_task needs a tasks.Controller, got {type(controller).__name__}"
        )
    session = Session(sim, nav, capacity=params.max_steps + 1)
    if on_step is not None:
        session.add_hook(lambda s, est: on_step(s.navigator, est))
    driver = _TaskDriver(controller, params, probe, nav)
    session.add_hook(driver.after_step)
    cells_before = len(nav.graph)
    with nav.inhibit_switching(controller.allowed_switches):
        session.run(driver)
    log = session.log
    t = log.n
    return TaskRun(
        task=controller.name,
        outcome=driver.outcome,
        ground_truth=log.ground_truth,
        estimate=log.local,
        place_cell=log.place_cell,
        target=driver.targets[:t].copy(),
        events=list(log.events),
        cells_before=cells_before,
        recognitions=[(r.step, r.from_cell, r.to_cell) for r in log.recognitions],
        cell_true_origin=dict(log.cell_true_origin),
        probe=driver.probed,
    )


class Experimenter(Controller):
    """The paper's "manual control" (Sec. 5.1) for exploration: the simulator's RouteFollower
    steering by the TRUE pose, as a person watching the screen would. Not a task controller: it
    is the one place where ground truth drives the agent, and only to build the graph."""

    name = "explore"

    def __init__(self, sim, waypoints: np.ndarray | None = None) -> None:
        self._sim = sim
        self._follower = sim.route_follower(waypoints)
        self.outcome: Outcome | None = None
        self.target: int | None = None

    def command(self, nav: Navigator, estimate: Estimate) -> Command | None:
        cmd = self._follower.next_command(self._sim.true_pose)
        if cmd is None:
            self.outcome = Outcome.REACHED
        return cmd
