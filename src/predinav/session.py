"""One run loop for every way the model is driven: observe, step, hooks, record.

A ``Session`` pairs a simulated run (``predinav.sim.Simulation``) with a Navigator. Each
``perceive()`` renders the view, steps the model on it, records the truth beside the estimate and
calls the step hooks; ``run(driver)`` repeats "ask the driver for a command, apply it, perceive"
until the driver has finished or a step limit is reached. Exploration along a scripted route,
the navigation tasks (Sec. 4.8-4.10), animal-motion tracking, the viewer and the Gymnasium
environment all drive the model through it, so the per-step bookkeeping is written once:

- the true pose and the model's local estimate of every step (with a self-motion sensor in the
  simulation, its measurement is given to the model with the view);
- the global estimate: the local estimate chained through the graph from the first place cell
  and anchored at the true start (``evaluation.global_estimate``);
- the true origin of every place cell the run creates (from the true pose at its creation), and
  every recognition (loop closure, Sec. 4.6) with its true error.

Ground truth is recorded for the evaluation only: the Navigator is given the contexts and
nothing else. The session sits above both the model and the simulator; neither imports it, and
it imports the simulator's types only for annotations (controllers above it stay free of it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Literal

import numpy as np

from predinav.errors import PredinavError
from predinav.evaluation.global_estimate import GlobalEstimator, pose_errors
from predinav.model.navigator import Estimate, Event, Navigator
from predinav.model.params import NavigatorParams

if TYPE_CHECKING:  # the session drives any simulation of this shape; it needs no import of it
    from predinav.sim.agent import Command, MoveResult, Pose
    from predinav.sim.simulation import Simulation
    from predinav.sim.vision import Observation

StepHook = Callable[["Session", Estimate], None]
"""Called after every step with the session and the step's estimate (e.g. a map writer)."""

StopReason = Literal["done", "max_steps"]
"""Why ``Session.run`` returned: the driver had no more commands, or the step limit was hit."""


class SessionError(PredinavError, ValueError):
    """A session is set up or driven wrongly (both a navigator and its params, a bad limit)."""


@dataclass(frozen=True)
class Recognition:
    """One recognition (Sec. 4.6) and whether it was right, judged with ground truth."""

    step: int
    from_cell: int
    to_cell: int
    error_bu: float
    """Distance between the true position and where the recognised cell's frame puts the agent
    (the cell's origin taken at its creation's true pose): small when the closure is right. NaN
    when the recognised place cell was not created by this run (e.g. it was loaded from a map
    file), so that its true origin is unknown."""

    @property
    def judged(self) -> bool:
        """Whether the truth can tell if this recognition was right (the origin is known)."""
        return math.isfinite(self.error_bu)

    @property
    def correct(self) -> bool:
        """Within 1 BU: the agent was where the recognised place cell says (a wrong closure is
        one block or more away). False when it cannot be judged."""
        return self.error_bu <= 1.0


def true_origin(gt: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Where a place cell's origin lies in the world, given the true pose and the local estimate
    at one step: the agent stands at ``local[:2]`` in the cell's frame, whose axes are turned by
    the true heading minus the estimated one (evaluation only)."""
    rot = gt[2] - local[2]
    c, s = np.cos(rot), np.sin(rot)
    px, py = local[0], local[1]
    return np.array([gt[0] - (c * px - s * py), gt[1] - (s * px + c * py)])


def route_sequence(place_cells: Iterable[int]) -> list[int]:
    """The sequence of place cells a run went through: the active place cell per step, without
    repeats, with back-and-forth switches (A, B, A) collapsed (what repeat and homing follow)."""
    seq: list[int] = []
    cells = place_cells if isinstance(place_cells, np.ndarray) else list(place_cells)
    for c in np.asarray(cells, dtype=int).reshape(-1):
        if c < 0 or (seq and seq[-1] == c):
            continue
        if len(seq) >= 2 and seq[-2] == c:
            seq.pop()
            continue
        seq.append(int(c))
    return seq


class TruthLog:
    """Per-step records of one run, preallocated and doubled when full (not appended): the true
    pose, the local and global estimates, the active place cell, the match quality, the events;
    and the true origins of place cells and the recognitions."""

    def __init__(self, capacity: int = 1024) -> None:
        cap = max(int(capacity), 1)
        self._poses = np.full((cap, 9), np.nan)  # truth (3), local (3), global (3)
        self._cells = np.full(cap, -1, dtype=int)
        self._quality = np.zeros(cap)
        self._time = np.zeros(cap)
        self.n = 0
        self.events: list[tuple[str, ...]] = []
        self.cell_true_origin: dict[int, np.ndarray] = {}
        """World origin of each place cell created during the run (evaluation only)."""
        self.recognitions: list[Recognition] = []
        self.relocalisations: list[Recognition] = []
        """Every relocalisation after being lost, judged like a recognition."""
        self.lost_steps: list[int] = []
        """The steps at which the model declared itself lost."""

    def _grow(self) -> None:
        self._poses = np.concatenate([self._poses, np.full_like(self._poses, np.nan)])
        self._cells = np.concatenate([self._cells, np.full_like(self._cells, -1)])
        self._quality = np.concatenate([self._quality, np.zeros_like(self._quality)])
        self._time = np.concatenate([self._time, np.zeros_like(self._time)])

    def add(
        self, truth: np.ndarray, est: Estimate, global_pose: np.ndarray, time_s: float = 0.0
    ) -> None:
        """Record one step (``time_s``: when it ended, for rates); a new place cell gets its true
        origin, a recognition its error."""
        if self.n == self._cells.shape[0]:
            self._grow()
        k = self.n
        local = np.array([est.position[0], est.position[1], est.heading])
        self._poses[k, 0:3] = truth
        self._poses[k, 3:6] = local
        self._poses[k, 6:9] = global_pose
        self._cells[k] = -1 if est.place_cell is None else est.place_cell
        self._quality[k] = est.quality
        self._time[k] = time_s
        self.events.append(tuple(str(e) for e in est.events))
        if Event.CREATED in est.events and est.place_cell is not None:
            self.cell_true_origin[est.place_cell] = true_origin(truth, local)
        if est.linked is not None and Event.RECOGNISED in est.events:
            self.recognitions.append(self._judge(k, truth, local, est))
        if est.linked is not None and Event.RELOCALISED in est.events:
            self.relocalisations.append(self._judge(k, truth, local, est))
        if Event.LOST in est.events:
            self.lost_steps.append(k)
        self.n += 1

    def _judge(self, k: int, truth: np.ndarray, local: np.ndarray, est: Estimate) -> Recognition:
        """Step ``k``'s link to a known place cell, with the truth's verdict on it (NaN when that
        place cell's true origin is unknown)."""
        origin = self.cell_true_origin.get(est.linked)
        error = math.nan
        if origin is not None:
            error = float(np.hypot(*(true_origin(truth, local) - origin)))
        prev = -1 if est.previous_place_cell is None else int(est.previous_place_cell)
        return Recognition(k, prev, int(est.linked), error)

    @property
    def ground_truth(self) -> np.ndarray:
        """True poses (T, 3): x, y (BU), heading (rad), world frame."""
        return self._poses[: self.n, 0:3].copy()

    @property
    def local(self) -> np.ndarray:
        """The model's estimates (T, 3) in the active place cell's frame."""
        return self._poses[: self.n, 3:6].copy()

    @property
    def global_estimate(self) -> np.ndarray:
        """World poses (T, 3) chained from the first place cell (NaN: not connected)."""
        return self._poses[: self.n, 6:9].copy()

    @property
    def place_cell(self) -> np.ndarray:
        """Active place cell per step (T,), -1 when none."""
        return self._cells[: self.n].copy()

    @property
    def quality(self) -> np.ndarray:
        """Grid match quality per step (T,)."""
        return self._quality[: self.n].copy()

    @property
    def times(self) -> np.ndarray:
        """When each step ended (T,), in seconds of ``time.perf_counter`` (for rates)."""
        return self._time[: self.n].copy()


class Drive(StrEnum):
    """The four arrow keys."""

    FORWARD = "forward"
    BACKWARD = "backward"
    LEFT = "left"
    RIGHT = "right"


DRIVES: tuple[Drive, ...] = (Drive.FORWARD, Drive.BACKWARD, Drive.LEFT, Drive.RIGHT)
"""The arrow keys in the order of the Gymnasium environment's actions 0..3 (up, down, left,
right)."""


def drive_commands(held: set[Drive] | frozenset[Drive], speed: float, turn_rate: float) -> list:
    """The motion commands of one step for the held arrow keys: a turn (left CCW) then a move.

    Opposite keys cancel; nothing held gives no command (the agent, and the model, wait).
    """
    turn = (Drive.LEFT in held) - (Drive.RIGHT in held)
    move = (Drive.FORWARD in held) - (Drive.BACKWARD in held)
    commands: list[Command] = []
    if turn:
        commands.append(("turn", turn * turn_rate))
    if move:
        commands.append(("forward", move * speed))
    return commands


class Driver:
    """Who moves the agent: a command per step from the session's state, None when finished.

    Subclasses implement ``command``; ``moved`` is told what each applied command did (a forward
    move stopped by a block, say), for drivers that react to it.
    """

    def command(self, session: Session) -> Command | Sequence[Command] | None:
        raise NotImplementedError

    def moved(self, result: MoveResult) -> None:
        """What the last applied command did (default: nothing to do with it)."""


class RouteDriver(Driver):
    """The paper's "manual control" (Sec. 5.1): the scenario's scripted route, steered by the
    TRUE pose as a person watching the screen would. The one place where ground truth drives the
    agent, and only to explore; the model never sees it."""

    def __init__(self, sim: Simulation, waypoints: np.ndarray | None = None) -> None:
        self.follower = sim.route_follower(waypoints)

    def command(self, session: Session) -> Command | None:
        return self.follower.next_command(session.true_pose)


class Session:
    """A simulation and a Navigator stepped together, with the truth recorded beside the model.

    The Navigator is a fresh ``Navigator(params)`` unless ``navigator`` is given (e.g. one loaded
    from a saved map). ``hooks`` are called after every step (``add_hook`` adds more). Nothing is
    perceived at construction: the first ``perceive`` (or ``run``) processes the first view.
    """

    def __init__(
        self,
        sim: Simulation,
        navigator: Navigator | None = None,
        *,
        params: NavigatorParams | None = None,
        hooks: Iterable[StepHook] = (),
        capacity: int = 1024,
    ) -> None:
        if navigator is not None and params is not None:
            raise SessionError("give a Session either a navigator or its params, not both")
        self.sim = sim
        self.navigator = navigator if navigator is not None else Navigator(params)
        start = sim.true_pose
        self.start_pose = np.array([start.x, start.y, start.heading])
        self.global_estimator = GlobalEstimator(self.start_pose)
        self.log = TruthLog(capacity)
        self.hooks: list[StepHook] = list(hooks)
        self.observation: Observation | None = None
        self.estimate: Estimate | None = None
        self.global_pose = np.full(3, np.nan)
        self.last_move: MoveResult | None = None
        self.elapsed_s = 0.0
        """Seconds spent in ``perceive`` and ``apply`` (simulation and model), for rates."""

    # what is known ---
    @property
    def true_pose(self) -> Pose:
        return self.sim.true_pose

    @property
    def steps(self) -> int:
        """Steps perceived so far (the first view is step 0, so this is its index plus one)."""
        return self.log.n

    @property
    def started(self) -> bool:
        return self.estimate is not None

    def errors(self) -> tuple[float, float]:
        """Position (BU) and heading (deg) error of the current global estimate (NaN: none)."""
        p = self.true_pose
        err = pose_errors(np.array([[p.x, p.y, p.heading]]), self.global_pose[None])
        return float(err.position_bu[0]), float(err.heading_deg[0])

    def add_hook(self, hook: StepHook) -> None:
        self.hooks.append(hook)

    # the loop ---
    def perceive(self) -> Estimate:
        """Observe, step the model, record the truth beside the estimate, call the hooks."""
        t0 = time.perf_counter()
        obs = self.sim.observe()
        if obs.motion is None:
            est = self.navigator.step(obs.context)
        else:  # self-motion from odometry or a gyro: the model's prediction, corrected by sight
            est = self.navigator.step(obs.context, motion=obs.motion)
        self.observation, self.estimate = obs, est
        self.global_pose = self.global_estimator(
            self.navigator.graph, est.place_cell, est.position, est.heading
        )
        pose = self.sim.true_pose
        t1 = time.perf_counter()
        self.log.add(np.array([pose.x, pose.y, pose.heading]), est, self.global_pose, t1)
        self.elapsed_s += t1 - t0
        for hook in self.hooks:
            hook(self, est)
        return est

    def apply(self, command: Command) -> MoveResult:
        """Move the agent by one command (the model is not stepped: ``perceive`` does that)."""
        t0 = time.perf_counter()
        self.last_move = self.sim.apply(command)
        self.elapsed_s += time.perf_counter() - t0
        return self.last_move

    def run(self, driver: Driver, *, max_steps: int | None = None) -> StopReason:
        """Perceive the first view if not done yet, then "command, apply, perceive" until the
        driver returns None ("done") or ``max_steps`` views have been perceived in all
        ("max_steps")."""
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(
                max_steps, int) or max_steps < 1):  # fmt: skip
            raise SessionError(f"max_steps must be an int >= 1 or None, got {max_steps!r}")
        if not self.started:
            self.perceive()
        while True:
            if max_steps is not None and self.steps >= max_steps:
                return "max_steps"
            command = driver.command(self)
            if command is None or len(command) == 0:
                return "done"
            commands = [command] if isinstance(command[0], str) else list(command)
            for c in commands:
                driver.moved(self.apply(c))
            self.perceive()
