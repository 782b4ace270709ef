"""Shared run helpers: explore a scenario's route with a Navigator and record what happened.

The route follower plays the paper's experimenter ("manual control", Sec. 5.3): it steers by the
true pose, as a person watching the screen would. The Navigator only sees the contexts.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from predinav.evaluation.global_estimate import PoseErrors, pose_errors
from predinav.model.graph import NavigationGraph
from predinav.model.navigator import Estimate, Navigator
from predinav.model.params import NavigatorParams, ParameterError
from predinav.session import Recognition, true_origin
from predinav.sim.odometry import OdometryParams

if TYPE_CHECKING:
    from predinav.session import Session

__all__ = [
    "DeadReckoning",
    "ExperimentConfig",
    "ExplorationRecord",
    "Recognition",
    "explore",
    "exploration_record",
    "resolve_scenario",
    "stderr_progress",
    "true_origin",
    "vision_params",
]

ProgressFn = Callable[[int], None]


def resolve_scenario(spec: str):
    """A bundled scenario name (``loop``, ``loop:modified``) or a path to a .toml file."""
    from predinav.sim import load_scenario

    return load_scenario(spec)


def vision_params(angle_noise_deg: float = 0.5, depth_noise: float = 0.01):
    """The simulator's VisionParams with the given perception noise (defaults in
    ``docs/interpretation.md``, "The visual system")."""
    from predinav.sim import VisionParams

    return VisionParams(angle_noise_deg=angle_noise_deg, depth_noise=depth_noise)


@dataclass(frozen=True)
class ExperimentConfig:
    """What every experiment of Sec. 5 shares: where, how many runs, the seeds, the perception
    noise (defaults of the simulator's VisionParams, ``docs/interpretation.md``) and the model's
    parameters. Run k uses seed ``seed + k``."""

    scenario: str = "loop"
    runs: int = 5
    seed: int = 0
    angle_noise_deg: float = 0.5
    depth_noise: float = 0.01
    params: NavigatorParams = field(default_factory=NavigatorParams)

    min_runs: ClassVar[int] = 1
    odometry_required: ClassVar[bool] = False
    """Whether a subclass's ``odometry`` (its simulated self-motion sensor) may be None."""

    def __post_init__(self) -> None:
        name = type(self).__name__
        if not isinstance(self.runs, int) or self.runs < self.min_runs:
            raise ParameterError(
                f"{name}.runs must be an int >= {self.min_runs}, got {self.runs!r}"
            )
        for field_name in ("angle_noise_deg", "depth_noise"):
            v = getattr(self, field_name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"{name}.{field_name} must be a finite number >= 0, got {v!r}")
        # the experiments that give the model a simulated odometry hold it in ``odometry``
        if hasattr(self, "odometry"):
            odometry = self.odometry
            allowed = "OdometryParams" if self.odometry_required else "OdometryParams or None"
            if not (
                isinstance(odometry, OdometryParams)
                or (odometry is None and not self.odometry_required)
            ):
                raise ParameterError(f"{name}.odometry must be {allowed}, got {odometry!r}")

    @property
    def seeds(self) -> list[int]:
        return [self.seed + k for k in range(self.runs)]


@dataclass
class ExplorationRecord:
    """Everything one exploration run produced, per step (T steps). Picklable."""

    scenario: str
    seed: int
    start_pose: np.ndarray
    ground_truth: np.ndarray
    """True poses (T, 3): x, y (BU), heading (rad), world frame."""
    local: np.ndarray
    """The model's estimates (T, 3) in the active place cell's frame."""
    place_cell: np.ndarray
    """Active place cell id per step (T,), -1 before the first one."""
    global_estimate: np.ndarray
    """World poses (T, 3) chained from the first place cell, anchored at the true start."""
    quality: np.ndarray
    """Grid match quality per step (T,)."""
    events: list[tuple[str, ...]]
    graph: NavigationGraph
    cell_true_origin: dict[int, np.ndarray]
    """Each place cell's origin in the world, from the true pose at its creation (evaluation)."""
    recognitions: list[Recognition] = field(default_factory=list)
    elapsed_s: float = 0.0
    step_times: np.ndarray | None = None
    """When each step ended (T,), seconds of ``time.perf_counter`` (rates over the run)."""
    dead_reckoning: np.ndarray | None = None
    """World poses (T, 3) of the odometry alone: its measurements chained from the true start
    (None: the run had no odometry)."""
    measured_noise: tuple[np.ndarray, np.ndarray] | None = None
    """With an odometry, the view's and the odometry's variance over their declared ones as the
    self-motion filter measured them by the end (``Navigator.measured_noise``)."""

    @property
    def steps(self) -> int:
        return int(self.ground_truth.shape[0])

    def rates_by_tenth(self) -> list[float | None]:
        """Steps per second in each tenth of the run's steps (the first tenth is timed from its
        first step's end): flat when the cost of a step does not grow with the map."""
        t = self.step_times
        if t is None or t.size < 20:
            return []
        edges = np.linspace(0, t.size - 1, 11).round().astype(int)
        out: list[float | None] = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            dt = float(t[b] - t[a])
            out.append(round((b - a) / dt, 1) if dt > 0 else None)
        return out

    @property
    def errors(self) -> PoseErrors:
        return pose_errors(self.ground_truth, self.global_estimate)

    def event_steps(self, event: str) -> np.ndarray:
        """Indices of the steps at which ``event`` happened."""
        return np.array([i for i, ev in enumerate(self.events) if event in ev], dtype=int)

    def loop_closure(self, radius: float = 3.0) -> Recognition | None:
        """The first recognition of a place cell created within ``radius`` BU of the true start
        (the route goes round and comes back: Sec. 5.3), or None."""
        x0, y0 = self.start_pose[:2]
        for rec in self.recognitions:
            origin = self.cell_true_origin.get(rec.to_cell)
            if origin is not None and np.hypot(origin[0] - x0, origin[1] - y0) <= radius:
                return rec
        return None


class DeadReckoning:
    """A session hook chaining the odometry's measurements from the true start pose: where the
    odometry alone, without vision, puts the agent (``poses``, (T, 3), world frame)."""

    def __init__(self, start_pose: np.ndarray, capacity: int = 1024) -> None:
        self._poses = np.full((max(int(capacity), 1), 3), np.nan)
        self._pose = tuple(float(v) for v in np.asarray(start_pose, float).reshape(3))
        self.n = 0

    def __call__(self, session: Session, estimate: Estimate | None) -> None:
        motion = session.observation.motion
        if motion is not None:
            self._pose = motion.apply(self._pose)
        if self.n == self._poses.shape[0]:
            self._poses = np.concatenate([self._poses, np.full_like(self._poses, np.nan)])
        self._poses[self.n] = self._pose
        self.n += 1

    @property
    def poses(self) -> np.ndarray:
        return self._poses[: self.n].copy()

    @classmethod
    def attach(
        cls, session: Session, odometry: object | None, capacity: int = 1024
    ) -> DeadReckoning | None:
        """A dead reckoning hooked to ``session`` when it has an ``odometry`` (None otherwise)."""
        if odometry is None:
            return None
        hook = cls(session.start_pose, capacity)
        session.add_hook(hook)
        return hook


def explore(
    scenario,
    *,
    seed: int = 0,
    vision=None,
    params: NavigatorParams | None = None,
    max_steps: int | None = None,
    progress: ProgressFn | None = None,
    navigator: Navigator | None = None,
    on_step: Callable[[Navigator, Estimate], None] | None = None,
    odometry=None,
    blind=None,
) -> ExplorationRecord:
    """Follow the scenario's route once, recording truth and estimates.

    ``scenario`` is a Scenario or a spec string; ``seed`` seeds the perception noise (and the
    odometry's own stream). The Navigator is a fresh one of ``params`` unless ``navigator`` is
    given (e.g. one loaded from a saved map, placed at the route's start); ``on_step(navigator,
    estimate)`` is called after every step (e.g. a map writer's ``after_step``). ``odometry``
    (``predinav.sim.OdometryParams``): a self-motion sensor whose measurements the model gets
    with the views, and whose dead reckoning the record keeps; ``blind``
    (``predinav.sim.BlindSpan``): the views the model gets empty.
    """
    from predinav.session import RouteDriver, Session
    from predinav.sim import Simulation

    if isinstance(scenario, str | Path):
        scenario = resolve_scenario(str(scenario))
    sim = Simulation(
        scenario,
        vision if vision is not None else vision_params(),
        seed,
        odometry=odometry,
        blind=blind,
    )
    if navigator is not None and params is not None:
        raise ValueError("explore takes params or a navigator, not both")
    session = Session(sim, navigator, params=params)
    dead_reckoning = DeadReckoning.attach(session, odometry)
    if on_step is not None:
        session.add_hook(lambda s, est: on_step(s.navigator, est))
    if progress is not None:
        session.add_hook(lambda s, est: progress(s.steps))
    t0 = time.perf_counter()
    session.run(RouteDriver(sim), max_steps=max_steps)
    record = exploration_record(session, scenario.label, seed, time.perf_counter() - t0)
    if dead_reckoning is not None:
        record.dead_reckoning = dead_reckoning.poses
        record.measured_noise = session.navigator.measured_noise
    return record


def exploration_record(session, label: str, seed: int, elapsed_s: float) -> ExplorationRecord:
    """The ExplorationRecord of a finished session (its truth log and graph)."""
    log = session.log
    return ExplorationRecord(
        scenario=label,
        seed=int(seed),
        start_pose=session.start_pose.copy(),
        ground_truth=log.ground_truth,
        local=log.local,
        place_cell=log.place_cell,
        global_estimate=log.global_estimate,
        quality=log.quality,
        events=list(log.events),
        graph=session.navigator.graph,
        cell_true_origin=dict(log.cell_true_origin),
        recognitions=list(log.recognitions),
        elapsed_s=elapsed_s,
        step_times=log.times,
    )


def stderr_progress(label: str, total: int | None = None, every: int = 200) -> ProgressFn:
    """A progress callback printing ``label: step N[/total]`` on stderr every ``every`` steps."""

    def report(step: int) -> None:
        if step % every == 0:
            tail = f"/{total}" if total else ""
            print(f"{label}: step {step}{tail}", file=sys.stderr, flush=True)

    return report
