"""One simulated run: a scenario's world, its agent, an eye and a seeded generator; optionally a
self-motion sensor and a stretch of the route without sight."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from predinav.context import Context
from predinav.errors import PredinavError
from predinav.sim.agent import Agent, Command, MoveResult, Pose, RouteFollower, route_step_cap
from predinav.sim.odometry import Odometry, OdometryParams, odometry_seed
from predinav.sim.scenario import Scenario
from predinav.sim.vision import Eye, Observation, VisionParams


class BlindSpanError(PredinavError, ValueError):
    """A stretch without sight that cannot be: a negative or empty span."""


@dataclass(frozen=True)
class BlindSpan:
    """A stretch of the route without sight (the lights go out): the views ``start`` ..
    ``start + steps - 1`` (view 0 is the first) reach the model empty. ``start`` >= 1, because
    the first view founds the map."""

    start: int
    steps: int

    def __post_init__(self) -> None:
        for name in ("start", "steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise BlindSpanError(f"BlindSpan.{name} must be an int >= 1, got {v!r}")

    @property
    def end(self) -> int:
        """The first view after the span: sight has returned."""
        return self.start + self.steps

    def __contains__(self, view: object) -> bool:
        return isinstance(view, int) and self.start <= view < self.end

    def to_dict(self) -> dict:
        return {"start": self.start, "steps": self.steps}


class Simulation:
    """The simulator of Sec. 5.1 for one run. Same scenario, vision and seed: same run, bit for bit.

    ``seed`` is an int, a SeedSequence or a Generator (used as is). Ground truth (``true_pose``)
    is for the experimenter and the evaluation, never for the model.

    ``odometry``: a self-motion sensor (``predinav.sim.odometry``) whose measurement since the
    previous view comes with each observation; it draws from a stream of its own (derived from
    ``seed``), so the views are the same with it and without. ``blind``: the views that reach
    the model empty; each is still rendered first, so the vision noise after the span is what it
    would have been.
    """

    def __init__(
        self,
        scenario: Scenario,
        vision: VisionParams | None = None,
        seed: int | np.random.SeedSequence | np.random.Generator | None = 0,
        start: Pose | None = None,
        odometry: OdometryParams | None = None,
        blind: BlindSpan | None = None,
    ) -> None:
        if odometry is not None and not isinstance(odometry, OdometryParams):
            raise PredinavError(f"Simulation odometry must be OdometryParams, got {odometry!r}")
        if blind is not None and not isinstance(blind, BlindSpan):
            raise PredinavError(f"Simulation blind must be a BlindSpan, got {blind!r}")
        self.scenario = scenario
        self.world = scenario.world
        self.vision = vision or VisionParams()
        self.eye = Eye(self.vision)
        self.rng = np.random.default_rng(seed)
        self.agent = Agent(
            scenario.world,
            start if start is not None else scenario.start,
            scenario.speed,
            scenario.turn_rate,
            scenario.radius,
        )
        self.steps = 0
        self.views = 0
        """Views observed so far (the index of the next one)."""
        self.odometry = None if odometry is None else Odometry(odometry, odometry_seed(seed))
        self.blind = blind
        self._odometry_from: Pose | None = None

    @property
    def true_pose(self) -> Pose:
        """The agent's true pose (ground truth)."""
        return self.agent.pose

    def observe(self) -> Observation:
        """What the agent sees now (draws its noise from the run's generator), with the
        odometry's measurement since the previous view; empty during the blind span."""
        pose = self.agent.pose
        obs = self.eye.observe(self.world, pose, self.rng)
        view = self.views
        self.views += 1
        motion = None
        if self.odometry is not None:
            if self._odometry_from is not None:
                motion = self.odometry.measure(self._odometry_from, pose)
            self._odometry_from = pose
        if self.blind is not None and view in self.blind:
            return replace(
                obs,
                context=Context.empty(),
                polar_depth=np.ones_like(obs.polar_depth),
                motion=motion,
            )
        return obs if motion is None else replace(obs, motion=motion)

    def apply(self, command: Command) -> MoveResult:
        """Execute one motion command: ("turn", radians) or ("forward", BU)."""
        self.steps += 1
        return self.agent.apply(command)

    def teleport(self, pose: Pose) -> None:
        """Carry the agent to ``pose`` (a kidnapping: nothing tells the model). The disc must
        be free there."""
        if not self.world.is_free(pose.x, pose.y, self.agent.radius):
            raise PredinavError(
                f"teleport: the agent's disc at ({pose.x:g}, {pose.y:g}) overlaps a block"
            )
        self.agent.pose = pose
        if self._odometry_from is not None:  # the sensor feels nothing of a kidnapping
            self._odometry_from = pose

    def route_follower(self, waypoints: np.ndarray | None = None) -> RouteFollower:
        """A new follower of the scenario's route (or of ``waypoints``) at its speed and rate, from
        where the agent stands; it raises StepCapError beyond ``step_cap(waypoints)`` commands."""
        wp = self.scenario.waypoints if waypoints is None else waypoints
        sc = self.scenario
        return RouteFollower(wp, sc.speed, sc.turn_rate, max_steps=self.step_cap(wp))

    def step_cap(self, waypoints: np.ndarray | None = None) -> int:
        """The most steps a run along the scenario's route (or ``waypoints``) from the agent's
        pose now should take (``predinav.sim.route_step_cap``): a run loop stops beyond it."""
        wp = self.scenario.waypoints if waypoints is None else waypoints
        return route_step_cap(self.agent.pose, wp, self.scenario.speed, self.scenario.turn_rate)
