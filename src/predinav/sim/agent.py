"""Agent motion in the block world: a disc that turns in place and moves forward (Sec. 5.1).

The commands are those of a person pressing arrow keys ("manual control" in the paper):
``("turn", a)`` turns by ``a`` radians (counter-clockwise positive), ``("forward", d)`` moves
``d`` BU along the heading (negative: backwards). Both are clipped to the agent's turn rate and
speed per step. A move stops at contact with a block and reports that it was blocked.
Ground truth (the pose) is known to the simulator only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from predinav.errors import PredinavError, StepCapError
from predinav.sim.world import World

TWO_PI = 2.0 * math.pi

Command = tuple[Literal["turn", "forward"], float]
"""A motion command: ("turn", radians) or ("forward", BU)."""


def wrap_angle(angle: float) -> float:
    """An angle wrapped into (-pi, pi]."""
    a = math.fmod(angle + math.pi, TWO_PI)
    if a <= 0.0:
        a += TWO_PI
    return a - math.pi


@dataclass(frozen=True)
class Pose:
    """A pose in the world frame: x, y in BU, heading in radians counter-clockwise from east.

    The heading is stored wrapped into [0, 2 pi).
    """

    x: float
    y: float
    heading: float

    def __post_init__(self) -> None:
        for name in ("x", "y", "heading"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise PredinavError(f"pose {name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        h = math.fmod(self.heading, TWO_PI)
        if h < 0.0:
            h += TWO_PI
        if h >= TWO_PI:
            h = 0.0
        object.__setattr__(self, "heading", h)

    @property
    def xy(self) -> np.ndarray:
        """The position as an array (2,)."""
        return np.array([self.x, self.y])

    @property
    def heading_deg(self) -> float:
        """The heading in degrees, in [0, 360)."""
        return math.degrees(self.heading)

    def as_array(self) -> np.ndarray:
        """(x, y, heading) as an array (3,)."""
        return np.array([self.x, self.y, self.heading])

    def to_ego(self, xy: np.ndarray) -> np.ndarray:
        """World points (N, 2) into this pose's egocentric frame (x forward, y left)."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        d = np.asarray(xy, dtype=np.float64) - (self.x, self.y)
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)

    def to_world(self, xy: np.ndarray) -> np.ndarray:
        """Egocentric points (N, 2) into the world frame."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        p = np.asarray(xy, dtype=np.float64)
        return np.stack(
            [self.x + c * p[..., 0] - s * p[..., 1], self.y + s * p[..., 0] + c * p[..., 1]],
            axis=-1,
        )


@dataclass(frozen=True)
class MoveResult:
    """What one step did: the distance travelled (signed BU), the angle turned (rad), whether a
    block stopped the move, and the pose after it."""

    distance: float
    turned: float
    blocked: bool
    pose: Pose


class Agent:
    """A disc of ``radius`` in ``world``: per step, at most ``speed`` BU or ``turn_rate`` rad."""

    def __init__(
        self, world: World, pose: Pose, speed: float, turn_rate: float, radius: float
    ) -> None:
        if not speed > 0 or not turn_rate > 0 or not radius >= 0:
            raise PredinavError(
                f"agent speed and turn_rate must be > 0 and radius >= 0, got speed={speed}, "
                f"turn_rate={turn_rate}, radius={radius}"
            )
        if not world.is_free(pose.x, pose.y, radius):
            raise PredinavError(
                f"the agent's pose ({pose.x:g}, {pose.y:g}) overlaps a block (radius {radius:g})"
            )
        self.world = world
        self.pose = pose
        self.speed = float(speed)
        self.turn_rate = float(turn_rate)
        self.radius = float(radius)

    def turn(self, angle: float) -> MoveResult:
        """Turn in place by ``angle`` radians (CCW positive), clipped to the turn rate."""
        a = _clamp(float(angle), self.turn_rate)
        self.pose = Pose(self.pose.x, self.pose.y, self.pose.heading + a)
        return MoveResult(0.0, a, False, self.pose)

    def forward(self, distance: float) -> MoveResult:
        """Move ``distance`` BU along the heading (clipped to the speed); stop at contact."""
        d = _clamp(float(distance), self.speed)
        p = self.pose
        ux, uy = math.cos(p.heading), math.sin(p.heading)

        def free(t: float) -> bool:
            return self._path_free(p.x, p.y, ux, uy, t)

        if d == 0.0 or free(d):
            travelled, blocked = d, False
        else:
            lo, hi = 0.0, d  # free at lo, blocked at hi: bisect to the contact
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if free(mid):
                    lo = mid
                else:
                    hi = mid
            travelled, blocked = lo, True
        self.pose = Pose(p.x + travelled * ux, p.y + travelled * uy, p.heading)
        return MoveResult(travelled, 0.0, blocked, self.pose)

    def apply(self, command: Command) -> MoveResult:
        """Execute a command tuple ("turn", a) or ("forward", d)."""
        kind, value = command
        if kind == "turn":
            return self.turn(value)
        if kind == "forward":
            return self.forward(value)
        raise PredinavError(f"unknown command {kind!r}: expected 'turn' or 'forward'")

    def _path_free(self, x: float, y: float, ux: float, uy: float, t: float) -> bool:
        # sub-steps no longer than the radius (or 0.05 BU) so that no block is tunnelled through
        n = max(1, int(math.ceil(abs(t) / max(min(self.radius, 0.05), 1e-3))))
        return all(
            self.world.is_free(x + t * k / n * ux, y + t * k / n * uy, self.radius)
            for k in range(1, n + 1)
        )


def _clamp(value: float, bound: float) -> float:
    """``value`` clipped to [-bound, bound] (NaN stays NaN), as np.clip does, without its cost
    per scalar: every step moves the agent once."""
    return min(max(value, -bound), bound)


STEP_CAP_FACTOR: float = 2.0
"""How many times the steps a route needs a run along it may take (``route_step_cap``)."""

STEP_CAP_MARGIN: int = 1000
"""Steps a run along a route may take beyond ``STEP_CAP_FACTOR`` times what it needs."""


def route_steps(start: Pose, waypoints: np.ndarray, speed: float, turn_rate: float) -> float:
    """The steps a ``RouteFollower`` needs for ``waypoints`` from ``start``: per leg, the turns
    in place toward the next waypoint (``ceil(|turn| / turn_rate)``) and the moves along it
    (``ceil(length / speed)``). A float (``inf`` for an absurd speed), so that a tiny speed or
    turn rate can be compared with a limit before anything runs."""
    wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
    pts = np.vstack([[start.x, start.y], wp])
    d = np.diff(pts, axis=0)  # (L, 2)
    lengths = np.hypot(d[:, 0], d[:, 1])
    moving = lengths > 1e-6  # the follower's tolerance: a waypoint that near is reached
    if not np.any(moving):
        return 0.0
    bearings = np.arctan2(d[moving, 1], d[moving, 0])
    previous = np.concatenate([[start.heading], bearings[:-1]])
    turns = np.abs(np.angle(np.exp(1j * (bearings - previous))))  # wrapped into [0, pi]
    with np.errstate(over="ignore", divide="ignore"):
        forward = np.sum(np.ceil(lengths[moving] / float(speed)))
        turning = np.sum(np.ceil(turns / float(turn_rate) - 1e-9))
    return float(forward + turning)


def route_step_cap(start: Pose, waypoints: np.ndarray, speed: float, turn_rate: float) -> int:
    """The most steps any run along this route should take: ``STEP_CAP_FACTOR`` times
    ``route_steps(...)`` plus ``STEP_CAP_MARGIN``.

    A run loop that drives the agent along a route (or a task that follows one) stops with
    StepCapError beyond this: the agent is stuck against a block or circling, and the run would
    otherwise never end. The factor leaves room for the follower's heading corrections and for a
    controller that is slower than the scripted follower; the margin for short routes.
    """
    need = route_steps(start, waypoints, speed, turn_rate)
    cap = STEP_CAP_FACTOR * need + STEP_CAP_MARGIN
    if not np.isfinite(cap) or cap > 2**62:
        raise StepCapError(
            f"the route needs {need:.3g} steps at speed {speed:g} BU and turn rate "
            f"{math.degrees(turn_rate):g} deg per step: too many to run"
        )
    return int(cap)


class RouteFollower:
    """The scripted "manual control" of the paper: a person with arrow keys following waypoints.

    Given the agent's TRUE pose, ``next_command(pose)`` turns in place toward the next waypoint
    (at most ``turn_rate`` per step) until it faces it, then moves toward it (at most ``speed``
    per step); a waypoint within ``tolerance`` BU is reached. None when the route is done.

    With ``max_steps`` (``Simulation.route_follower`` sets it to ``route_step_cap``), asking for
    more than that many commands raises StepCapError: an agent held by a block would otherwise
    be sent forward for ever.
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        speed: float,
        turn_rate: float,
        tolerance: float = 1e-6,
        heading_tolerance: float = 1e-9,
        max_steps: int | None = None,
    ) -> None:
        wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
        if not np.all(np.isfinite(wp)):
            raise PredinavError("route waypoints must be finite")
        self.waypoints = wp
        self.speed = float(speed)
        self.turn_rate = float(turn_rate)
        self.tolerance = float(tolerance)
        self.heading_tolerance = float(heading_tolerance)
        self.index = 0
        self.max_steps = None if max_steps is None else int(max_steps)
        self.commands = 0
        """How many commands this follower has given."""

    @property
    def done(self) -> bool:
        """Whether every waypoint has been reached."""
        return self.index >= len(self.waypoints)

    def next_command(self, pose: Pose) -> Command | None:
        """The next command toward the current waypoint, or None at the end of the route."""
        while self.index < len(self.waypoints):
            tx, ty = self.waypoints[self.index]
            dx, dy = tx - pose.x, ty - pose.y
            dist = math.hypot(dx, dy)
            if dist <= self.tolerance:
                self.index += 1
                continue
            self._count()
            err = wrap_angle(math.atan2(dy, dx) - pose.heading)
            if abs(err) > self.heading_tolerance and abs(err) * dist > 0.1 * self.tolerance:
                return ("turn", _clamp(float(err), self.turn_rate))
            return ("forward", min(dist, self.speed))
        return None

    def _count(self) -> None:
        self.commands += 1
        if self.max_steps is not None and self.commands > self.max_steps:
            raise StepCapError(
                f"the route follower was asked for more than {self.max_steps} commands, the cap "
                f"derived from its route (predinav.sim.route_step_cap), before reaching "
                f"waypoint {self.index + 1} of {len(self.waypoints)}: the agent is stuck or the "
                f"route cannot be followed"
            )

    __call__ = next_command
