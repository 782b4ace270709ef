"""The block-world simulator of Sec. 5.1: scenarios, world, agent motion, ray casting, vision.

It never imports the model. The public names:

- ``load_scenario(spec)``, ``list_scenarios()``, ``Scenario``: scenario files (docs/scenarios.md).
- ``World``: the block grid. ``Pose``, ``Agent``, ``MoveResult``, ``RouteFollower``: motion;
  ``route_steps`` / ``route_step_cap``: the steps a route needs and the cap of a run along it.
- ``cast_rays`` / ``cast_rays_reference``, ``RayScan``: exact ray casting.
- ``VisionParams``, ``Eye``, ``Observation``: the visual system (polar image and context).
- ``OdometryParams``, ``Odometry``: a simulated self-motion sensor (wheels or a gyro).
- ``Simulation``: one seeded run tying them together; ``BlindSpan``: views without sight.
"""

from predinav.sim.agent import (
    Agent,
    Command,
    MoveResult,
    Pose,
    RouteFollower,
    route_step_cap,
    route_steps,
    wrap_angle,
)
from predinav.sim.odometry import Odometry, OdometryError, OdometryParams
from predinav.sim.raycast import RayScan, cast_rays, cast_rays_reference
from predinav.sim.scenario import Scenario, list_scenarios, load_scenario, load_scenario_file
from predinav.sim.simulation import BlindSpan, BlindSpanError, Simulation
from predinav.sim.vision import Eye, Observation, VisionParams
from predinav.sim.world import World

__all__ = [
    "Agent",
    "BlindSpan",
    "BlindSpanError",
    "Command",
    "Eye",
    "MoveResult",
    "Observation",
    "Odometry",
    "OdometryError",
    "OdometryParams",
    "Pose",
    "RayScan",
    "RouteFollower",
    "Scenario",
    "Simulation",
    "VisionParams",
    "World",
    "cast_rays",
    "cast_rays_reference",
    "list_scenarios",
    "load_scenario",
    "load_scenario_file",
    "route_step_cap",
    "route_steps",
    "wrap_angle",
]
