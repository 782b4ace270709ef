"""Kidnapping: explore the route, then put the agent down somewhere else, one time after another.

Run k (seed ``seed + k``) explores the scenario's route once, as the drift experiment does; then,
``kidnaps`` times, the agent is carried to a random free pose (seeded; by default within 1 BU of
the route, ``KidnapConfig.route_distance``) and drives on along the route from there for
``steps_after`` steps: to the end of the route's leg nearest to where it was put down, and on
along the route in its own direction (``KidnapConfig.rejoin``). What is
measured for each kidnap: how many steps until the model declares itself lost
(``Event.LOST``), how many until it relocalises (``Event.RELOCALISED``), and whether it
relocalised at the right place (the recognised place cell's frame, taken where the truth put it
at its creation, puts the agent within 1 BU of where it truly is).

The model's lost-and-found is switched on for this experiment whatever the parameters say
(``RelocalisationParams.enabled``, and ``with_self_motion`` with an odometry): the experiment is
there to measure it.

With ``KidnapConfig.odometry`` the model is also given the simulated odometry's measurement with
each view (``Navigator.step(context, motion=...)``). The odometry feels nothing of a kidnapping
(``Simulation.teleport``): it goes on reporting the movement the wheels made, so the model has to
find out from the view alone that the prediction has become wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Literal

import numpy as np

from predinav.experiments.common import ExperimentConfig, resolve_scenario, vision_params
from predinav.model.params import ParameterError
from predinav.session import RouteDriver, Session
from predinav.sim.odometry import OdometryParams


@dataclass(frozen=True)
class KidnapConfig(ExperimentConfig):
    """The kidnap experiment: ``runs`` explorations, each followed by ``kidnaps`` kidnaps."""

    kidnaps: int = 10
    steps_after: int = 300
    """Steps driven along the route after each kidnap (then the next kidnap)."""
    clearance: float = 0.1
    """BU beyond the agent's radius kept free around a kidnap's pose."""
    route_distance: float | None = 1.0
    """Kidnap poses lie within this distance (BU) of the route (None: anywhere free). The agent
    drives on by the route follower, in straight legs toward the route's waypoints: from deep
    inside a part of the world the route never saw it would press against walls, and nothing
    of the map could be recognised there."""
    odometry: OdometryParams | None = None
    """Simulated odometry given to the model with each view (None: vision alone)."""
    rejoin: Literal["ahead", "nearest"] = "ahead"
    """Where a kidnapped agent joins the route: ``"ahead"``, the end of the leg nearest to it,
    so that it drives on the way the route goes; ``"nearest"``, the waypoint nearest to it,
    which may lie behind it along the route (driven back to it facing the other way, it sees
    the route from the side it was never explored from)."""

    min_runs: ClassVar[int] = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("kidnaps", "steps_after"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ParameterError(f"KidnapConfig.{name} must be an int >= 1, got {v!r}")
        d = self.route_distance
        if d is not None and not (isinstance(d, int | float) and math.isfinite(d) and d > 0):
            raise ParameterError(f"KidnapConfig.route_distance must be > 0 or None, got {d!r}")
        if self.rejoin not in ("ahead", "nearest"):
            raise ParameterError(
                f"KidnapConfig.rejoin must be 'ahead' or 'nearest', got {self.rejoin!r}"
            )


@dataclass(frozen=True)
class Kidnap:
    """One kidnap and what the model made of it."""

    run_seed: int
    index: int
    pose: tuple[float, float, float]
    """Where the agent was put down (x, y BU, heading rad)."""
    steps_to_lost: int | None
    steps_to_relocalised: int | None
    right_place: bool | None
    """None when it did not relocalise."""
    relocalised_error_bu: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "run_seed": self.run_seed,
            "kidnap": self.index,
            "pose": [round(v, 4) for v in self.pose],
            "steps_to_lost": self.steps_to_lost,
            "steps_to_relocalised": self.steps_to_relocalised,
            "right_place": self.right_place,
            "relocalised_error_bu": self.relocalised_error_bu,
        }


@dataclass
class KidnapResult:
    config: KidnapConfig
    kidnaps: list[Kidnap]
    explore_lost: list[int] = field(default_factory=list)
    """Per run, how many times the model declared itself lost during the exploration."""
    traces: list[dict[str, np.ndarray]] = field(default_factory=list)
    """Per run, the truth and global estimate after the exploration (for the figure)."""

    def summary(self) -> dict[str, Any]:
        n = len(self.kidnaps)
        lost = [k for k in self.kidnaps if k.steps_to_lost is not None]
        found = [k for k in self.kidnaps if k.steps_to_relocalised is not None]
        within = [k for k in found if k.steps_to_relocalised <= 200]
        return {
            "kidnaps": n,
            "lost": len(lost),
            "relocalised": len(found),
            "relocalised_within_200_steps": len(within),
            "relocalised_within_200_pct": round(100.0 * len(within) / n, 1) if n else None,
            "right_place": sum(bool(k.right_place) for k in found),
            "wrong_relocalisations": sum(k.right_place is False for k in found),
            "median_steps_to_lost": _median([k.steps_to_lost for k in lost]),
            "median_steps_to_relocalised": _median([k.steps_to_relocalised for k in found]),
            "lost_during_exploration": int(sum(self.explore_lost)),
        }

    def to_dict(self) -> dict[str, Any]:
        c = self.config
        return {
            "experiment": "kidnap",
            "scenario": c.scenario,
            "runs": c.runs,
            "seed": c.seed,
            "kidnaps_per_run": c.kidnaps,
            "steps_after": c.steps_after,
            "odometry": None if c.odometry is None else c.odometry.to_dict(),
            "rejoin": c.rejoin,
            "summary": self.summary(),
            "kidnaps": [k.to_dict() for k in self.kidnaps],
        }


def _median(values: list[int]) -> float | None:
    return float(np.median(values)) if values else None


def _leg_distances(route: np.ndarray, x: float, y: float) -> np.ndarray:
    """Distance from (x, y) to each leg of the polyline ``route`` (P, 2): (P - 1,)."""
    a, b = route[:-1], route[1:]
    ab = b - a
    t = np.clip(np.sum((np.array([x, y]) - a) * ab, axis=1) / np.maximum(np.sum(ab**2, 1), 1e-12),
                0.0, 1.0)  # fmt: skip
    near = a + t[:, None] * ab
    return np.hypot(near[:, 0] - x, near[:, 1] - y)


def _route_distance(route: np.ndarray, x: float, y: float) -> float:
    """Distance from (x, y) to the polyline ``route`` (P, 2)."""
    return float(np.min(_leg_distances(route, x, y)))


def _rejoin_waypoint(route: np.ndarray, x: float, y: float, rejoin: str) -> int:
    """The waypoint a kidnapped agent at (x, y) drives to first (an index into the waypoints,
    ``route[1:]``): the end of the nearest leg (``"ahead"``), or the nearest one."""
    wp = route[1:]
    if rejoin == "nearest":
        return int(np.argmin(np.hypot(wp[:, 0] - x, wp[:, 1] - y)))
    return int(np.argmin(_leg_distances(route, x, y)))


def _free_pose(
    scenario, rng: np.random.Generator, clearance: float, route: np.ndarray,
    route_distance: float | None,
) -> tuple[float, float, float]:  # fmt: skip
    """A uniformly drawn pose whose disc (radius plus clearance) is free, within
    ``route_distance`` of the route if given."""
    w = scenario.world
    for _ in range(100_000):
        x, y = float(rng.uniform(0, w.width)), float(rng.uniform(0, w.height))
        if not w.is_free(x, y, scenario.radius + clearance):
            continue
        if route_distance is None or _route_distance(route, x, y) <= route_distance:
            return x, y, float(rng.uniform(-math.pi, math.pi))
    raise ParameterError(f"{scenario.label}: found no free pose for a kidnap")


def run_kidnap(config: KidnapConfig | None = None, progress=None) -> KidnapResult:
    """Every run of the experiment; ``progress(seed, kidnap)`` after each kidnap."""
    from predinav.sim import Pose, Simulation

    config = config or KidnapConfig()
    scenario = resolve_scenario(config.scenario)
    params = replace(
        config.params,
        relocalisation=replace(
            config.params.relocalisation, enabled=True, with_self_motion=True
        ),
    )
    kidnaps: list[Kidnap] = []
    explore_lost: list[int] = []
    traces: list[dict[str, np.ndarray]] = []
    wp = np.asarray(scenario.waypoints, float)
    route = np.vstack([np.asarray(scenario.start.xy, float).reshape(1, 2), wp])
    for seed in config.seeds:
        sim = Simulation(
            scenario,
            vision_params(config.angle_noise_deg, config.depth_noise),
            seed,
            odometry=config.odometry,
        )
        session = Session(sim, params=params)
        session.run(RouteDriver(sim))
        explore_lost.append(len(session.log.lost_steps))
        explored = session.steps
        rng = np.random.default_rng([seed, 0x6B1D])  # kidnap poses: their own stream
        starts: list[int] = []
        for k in range(config.kidnaps):
            x, y, h = _free_pose(scenario, rng, config.clearance, route, config.route_distance)
            sim.teleport(Pose(x, y, h))
            j = _rejoin_waypoint(route, x, y, config.rejoin)
            n0 = session.steps
            starts.append(n0 - explored)
            lost0, reloc0 = len(session.log.lost_steps), len(session.log.relocalisations)
            session.run(RouteDriver(sim, np.vstack([wp[j:], wp[:j]])),
                        max_steps=n0 + config.steps_after)  # fmt: skip
            lost = session.log.lost_steps[lost0:]
            found = session.log.relocalisations[reloc0:]
            first = found[0] if found else None
            kidnaps.append(
                Kidnap(
                    run_seed=seed,
                    index=k,
                    pose=(x, y, h),
                    steps_to_lost=(lost[0] - n0) if lost else None,
                    steps_to_relocalised=(first.step - n0) if first else None,
                    right_place=None if first is None or not first.judged else first.correct,
                    relocalised_error_bu=(
                        round(first.error_bu, 4) if first is not None and first.judged else None
                    ),
                )
            )
            if progress is not None:
                progress(seed, k)
        log = session.log
        # the drives after the kidnaps, broken (NaN) where the agent was carried
        breaks = np.asarray(starts[1:], int)
        traces.append(
            {
                "truth": np.insert(log.ground_truth[explored:, :2], breaks, np.nan, axis=0),
                "estimate": np.insert(log.global_estimate[explored:, :2], breaks, np.nan, axis=0),
                "explored_truth": log.ground_truth[:explored, :2],
            }
        )
    return KidnapResult(config, kidnaps, explore_lost, traces)
