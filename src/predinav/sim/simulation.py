"""One simulated run: a scenario's world, its agent, an eye and a seeded generator."""

from __future__ import annotations

import numpy as np

from predinav.errors import PredinavError
from predinav.sim.agent import Agent, Command, MoveResult, Pose, RouteFollower, route_step_cap
from predinav.sim.scenario import Scenario
from predinav.sim.vision import Eye, Observation, VisionParams


class Simulation:
    """The simulator of Sec. 5.1 for one run. Same scenario, vision and seed: same run, bit for bit.

    ``seed`` is an int, a SeedSequence or a Generator (used as is). Ground truth (``true_pose``)
    is for the experimenter and the evaluation, never for the model.
    """

    def __init__(
        self,
        scenario: Scenario,
        vision: VisionParams | None = None,
        seed: int | np.random.SeedSequence | np.random.Generator | None = 0,
        start: Pose | None = None,
    ) -> None:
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

    @property
    def true_pose(self) -> Pose:
        """The agent's true pose (ground truth)."""
        return self.agent.pose

    def observe(self) -> Observation:
        """What the agent sees now (draws its noise from the run's generator)."""
        return self.eye.observe(self.world, self.agent.pose, self.rng)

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
