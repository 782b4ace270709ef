"""Track the model under animal motion: ``track_motion(scenario, motion, steps, seed)``.

The agent follows a rat's path (RatInABox's random foraging, or the real Sargolini rat) with the
arrow-key commands of ``PathFollower``; the Navigator sees only the rendered contexts; the global
estimate (chained edges from the first place cell, anchored at the true start) is compared with
the true poses (``evaluation.global_estimate``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from predinav.motion.paths import FollowerParams, FreeSpace, MotionError, PathFollower, free_path
from predinav.motion.sources import (
    SARGOLINI_CITATION,
    ForagingParams,
    foraging_path,
    sargolini_path,
)
from predinav.session import Driver

if TYPE_CHECKING:
    from predinav.session import Session
    from predinav.sim.agent import Command, MoveResult

MotionKind = Literal["ratinabox", "sargolini"]
MOTIONS: tuple[str, ...] = ("ratinabox", "sargolini")


@dataclass(frozen=True)
class TrackConfig:
    """What a tracking run uses besides the scenario, the motion and the seed."""

    angle_noise_deg: float = 0.5
    """Perception noise on bearings (``docs/interpretation.md``, "The visual system")."""
    depth_noise: float = 0.01
    """Multiplicative perception noise on depths (the same default)."""
    follower: FollowerParams = field(default_factory=FollowerParams)
    foraging: ForagingParams = field(default_factory=ForagingParams)
    start_s: float = 0.0
    """Where to start in the Sargolini recording (s); a slice can begin anywhere in its 600 s."""
    inset_bu: float = 0.0
    """The rat's box is the arena's free square shrunk by the agent's radius and by this much
    (BU): 0 makes the rat's walls the arena's walls (rats follow walls: thigmotaxis)."""
    odometry: Any = None
    """A simulated self-motion sensor (``predinav.sim.OdometryParams``) whose measurements the
    model gets with each view (None: vision alone)."""
    blind: Any = None
    """Views that reach the model empty (``predinav.sim.BlindSpan``; None: none)."""

    def __post_init__(self) -> None:
        for name in ("angle_noise_deg", "depth_noise", "start_s", "inset_bu"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise MotionError(f"TrackConfig.{name} must be a finite number >= 0, got {v!r}")


@dataclass
class TrackResult:
    """A tracking run: the exploration record plus how the motion was played."""

    motion: str
    record: Any
    """The ExplorationRecord (experiments.common) of the run: truth, estimates, graph."""
    path_bu: np.ndarray
    """The free, resampled path the agent was asked to follow (P, 2)."""
    path_length_bu: float
    """Length actually travelled by the agent (BU)."""
    rat_seconds: float
    """Seconds of rat motion covered by the steps run (pauses included)."""
    detours: int
    skipped: int
    blocked: int
    """Forward commands stopped by a block."""
    source: str

    @property
    def steps(self) -> int:
        return self.record.steps

    def local_errors(self) -> np.ndarray:
        """Per step (T,), the error of the estimate in the active place cell's own frame: that
        frame is put in the world where the truth put it when the place cell was created
        (``cell_true_origin`` and the heading error then), so this is the drift accumulated
        since that place cell was created, whether or not the graph still links it to the
        first one (NaN for steps without a place cell)."""
        rec = self.record
        out = np.full(rec.steps, np.nan)
        rot: dict[int, float] = {}
        for k in range(rec.steps):
            cell = int(rec.place_cell[k])
            if cell < 0 or cell not in rec.cell_true_origin:
                continue
            if cell not in rot:  # the first step with this cell is the one that created it
                rot[cell] = float(rec.ground_truth[k, 2] - rec.local[k, 2])
            c, s = np.cos(rot[cell]), np.sin(rot[cell])
            x, y = rec.local[k, 0], rec.local[k, 1]
            world = rec.cell_true_origin[cell] + np.array([c * x - s * y, s * x + c * y])
            out[k] = float(np.hypot(*(world - rec.ground_truth[k, :2])))
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures of the run."""
        err = self.record.errors
        pos = err.position_bu
        local = self.local_errors()
        covered = np.isfinite(pos)
        return {
            "motion": self.motion,
            "scenario": self.record.scenario,
            "seed": self.record.seed,
            "steps": self.steps,
            "rat_seconds": round(self.rat_seconds, 3),
            "path_length_bu": round(self.path_length_bu, 3),
            "place_cells": len(self.record.graph),
            "edges": len(self.record.graph.edges()),
            "recognitions": len(self.record.recognitions),
            "wrong_recognitions": sum(
                r.judged and not r.correct for r in self.record.recognitions
            ),
            "mean_error_bu": _r(err.mean_position),
            "rmse_bu": _r(float(np.sqrt(np.nanmean(pos**2))) if pos.size else math.nan),
            "max_error_bu": _r(err.max_position),
            "final_error_bu": _r(float(pos[-1]) if pos.size else math.nan),
            "last_global_error_bu": _r(float(pos[covered][-1]) if np.any(covered) else math.nan),
            "mean_heading_error_deg": _r(err.mean_heading),
            "error_per_bu_travelled_pct": _r(
                100.0 * float(pos[-1]) / self.path_length_bu if self.path_length_bu else math.nan
            ),
            "first_step_over_1bu": _first_over(pos, 1.0),
            "local_first_step_over_1bu": _first_over(local, 1.0),
            "global_estimate_steps": int(np.count_nonzero(covered)),
            "global_estimate_pct": _r(err.estimated_pct),
            "local_mean_error_bu": _r(
                float(np.nanmean(local)) if np.any(np.isfinite(local)) else math.nan
            ),
            "local_max_error_bu": _r(
                float(np.nanmax(local)) if np.any(np.isfinite(local)) else math.nan
            ),
            "links_removed": sum("link_removed" in ev for ev in self.record.events),
            "detours": self.detours,
            "skipped_points": self.skipped,
            "blocked_moves": self.blocked,
            "elapsed_s": round(self.record.elapsed_s, 3),
            "source": self.source,
            **self._odometry_summary(),
        }

    def _odometry_summary(self) -> dict[str, Any]:
        """With odometry: the odometry's own dead reckoning, scored like the estimate."""
        dr = self.record.dead_reckoning
        if dr is None:
            return {}
        gt = self.record.ground_truth
        err = np.hypot(dr[:, 0] - gt[:, 0], dr[:, 1] - gt[:, 1])
        return {
            "odometry_mean_error_bu": _r(float(np.mean(err))),
            "odometry_max_error_bu": _r(float(np.max(err))),
            "odometry_final_error_bu": _r(float(err[-1])),
            "dead_reckoned_steps": sum("dead_reckoned" in ev for ev in self.record.events),
        }


def _first_over(err: np.ndarray, limit: float) -> int | None:
    """The first step whose error exceeds ``limit`` (None if none does)."""
    over = np.flatnonzero(np.nan_to_num(err, nan=0.0) > limit)
    return int(over[0]) if over.size else None


def _r(v: float) -> float | None:
    return None if not math.isfinite(v) else round(float(v), 4)


def motion_path(
    scenario: Any,
    motion: MotionKind,
    steps: int | None,
    seed: int,
    config: TrackConfig,
    space: FreeSpace | None = None,
) -> tuple[np.ndarray, float, str]:
    """The free path (P, 2) BU for ``motion``, the seconds of rat motion it covers (its points
    are equally spaced in arc length, so point i is reached at about i / P of them), and the
    source's citation."""
    world, radius, speed = scenario.world, scenario.radius, scenario.speed
    fp = config.follower
    if space is None:
        space = FreeSpace(world, radius, fp.margin, fp.grid_resolution)
    if motion == "sargolini":
        raw, traj = sargolini_path(world, radius, config.inset_bu)
        i0 = int(np.searchsorted(traj.t, config.start_s))
        if i0 >= len(traj.t) - 1:
            raise MotionError(f"start_s {config.start_s} is past the recording's {traj.t[-1]} s")
        raw = raw[i0:]
        seconds = float(traj.t[-1] - traj.t[i0])
        source = SARGOLINI_CITATION
    elif motion == "ratinabox":
        # enough rat time for the steps asked (about 1.8 BU/s at RatInABox's default speed)
        per_s = config.foraging.speed_mean * max(world.width, world.height)
        duration = 600.0 if steps is None else max(2.0, 1.5 * steps * speed / per_s)
        raw, traj = foraging_path(world, radius, duration, seed, config.foraging, config.inset_bu)
        seconds = float(traj.t[-1])
        source = "RatInABox random foraging (George et al., eLife 2024), default Agent parameters"
    else:
        raise MotionError(f"unknown motion {motion!r}: expected one of {', '.join(MOTIONS)}")
    if fp.smoothing_s > 0:
        from scipy.ndimage import gaussian_filter1d

        dt = float(np.median(np.diff(traj.t))) if len(traj.t) > 1 else 1.0
        raw = gaussian_filter1d(raw, fp.smoothing_s / dt, axis=0, mode="nearest")
    path = free_path(space, raw, speed)
    return path, seconds, source


def track_motion(
    scenario: Any,
    motion: MotionKind = "sargolini",
    steps: int | None = None,
    seed: int = 0,
    *,
    config: TrackConfig | None = None,
    params: Any = None,
    navigator: Any = None,
    on_step: Any = None,
) -> TrackResult:
    """Run the Navigator while the agent follows ``motion`` in ``scenario`` (name or Scenario).

    ``steps`` caps the number of simulation steps (None: the whole path). ``seed`` seeds the
    perception noise and RatInABox's foraging. ``navigator`` (e.g. from
    ``store.open_or_create_map``) replaces a fresh ``Navigator(params)``; ``on_step(nav, est)``
    is called after every step (e.g. ``writer.after_step``).
    """
    from predinav.experiments.common import DeadReckoning, exploration_record, resolve_scenario
    from predinav.session import Session
    from predinav.sim import Pose, Simulation, VisionParams

    config = config or TrackConfig()
    if steps is not None and (not isinstance(steps, int) or steps < 1):
        raise MotionError(f"steps must be a positive int or None, got {steps!r}")
    if isinstance(scenario, str | Path):
        scenario = resolve_scenario(str(scenario))
    fp = config.follower
    space = FreeSpace(scenario.world, scenario.radius, fp.margin, fp.grid_resolution)
    path, rat_total_s, source = motion_path(scenario, motion, steps, seed, config, space)
    if len(path) < 2:
        raise MotionError("the motion path is too short to follow")
    d = path[1] - path[0]
    start = Pose(float(path[0, 0]), float(path[0, 1]), math.atan2(d[1], d[0]))
    vision = VisionParams(angle_noise_deg=config.angle_noise_deg, depth_noise=config.depth_noise)
    sim = Simulation(
        scenario, vision, seed, start=start, odometry=config.odometry, blind=config.blind
    )
    follower = PathFollower(path[1:], space, scenario.speed, scenario.turn_rate, fp)
    cap = steps if steps is not None else 10 * len(path) + 100
    session = Session(sim, navigator, params=None if navigator is not None else params,
                      capacity=cap)  # fmt: skip
    dead_reckoning = DeadReckoning.attach(session, config.odometry, cap)
    if on_step is not None:
        session.add_hook(lambda s, est: on_step(s.navigator, est))
    driver = _PathDriver(follower)
    t0 = time.perf_counter()
    session.run(driver, max_steps=cap)
    record = exploration_record(
        session, f"{scenario.label} ({motion})", seed, time.perf_counter() - t0
    )
    if dead_reckoning is not None:
        record.dead_reckoning = dead_reckoning.poses
    return TrackResult(
        motion=motion,
        record=record,
        path_bu=path,
        path_length_bu=driver.travelled,
        rat_seconds=rat_total_s * min(follower.index, len(path) - 1) / max(len(path) - 1, 1),
        detours=follower.detours,
        skipped=follower.skipped,
        blocked=driver.blocked,
        source=source,
    )


class _PathDriver(Driver):
    """The rat's path as the run loop's driver: the follower's arrow-key commands, told when a
    forward move was stopped by a block (it then detours)."""

    def __init__(self, follower: PathFollower) -> None:
        self.follower = follower
        self.travelled = 0.0
        self.blocked = 0

    def command(self, session: Session) -> Command | None:
        return self.follower.next_command(session.true_pose)

    def moved(self, result: MoveResult) -> None:
        self.travelled += abs(result.distance)
        if result.blocked:
            self.blocked += 1
            self.follower.blocked()
