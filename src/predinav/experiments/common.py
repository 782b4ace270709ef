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
from typing import ClassVar

import numpy as np

from predinav.evaluation.global_estimate import GlobalEstimator, PoseErrors, pose_errors
from predinav.model.graph import NavigationGraph
from predinav.model.navigator import Estimate, Event, Navigator
from predinav.model.params import NavigatorParams, ParameterError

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

    @property
    def seeds(self) -> list[int]:
        return [self.seed + k for k in range(self.runs)]


@dataclass(frozen=True)
class Recognition:
    """One recognition (Sec. 4.6) and whether it was right, judged with ground truth."""

    step: int
    from_cell: int
    to_cell: int
    error_bu: float
    """Distance between the true position and where the recognised cell's frame puts the agent
    (the cell's origin taken at its creation's true pose): small when the closure is right."""

    @property
    def correct(self) -> bool:
        """Within 1 BU: the agent was where the recognised place cell says (a wrong closure is
        one block or more away)."""
        return self.error_bu <= 1.0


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

    @property
    def steps(self) -> int:
        return int(self.ground_truth.shape[0])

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


def _true_origin(gt: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Where a place cell's origin lies in the world, given the true pose and the local estimate
    at one step: the agent stands at ``local[:2]`` in the cell's frame, whose axes are turned by
    the true heading minus the estimated one."""
    rot = gt[2] - local[2]
    c, s = np.cos(rot), np.sin(rot)
    px, py = local[0], local[1]
    return np.array([gt[0] - (c * px - s * py), gt[1] - (s * px + c * py)])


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
) -> ExplorationRecord:
    """Follow the scenario's route once, recording truth and estimates.

    ``scenario`` is a Scenario or a spec string; ``seed`` seeds the perception noise. The
    Navigator is a fresh one of ``params`` unless ``navigator`` is given (e.g. one loaded from a
    saved map, placed at the route's start); ``on_step(navigator, estimate)`` is called after
    every step (e.g. a map writer's ``after_step``).
    """
    from predinav.sim import Simulation

    if isinstance(scenario, str | Path):
        scenario = resolve_scenario(str(scenario))
    sim = Simulation(scenario, vision if vision is not None else vision_params(), seed)
    follower = sim.route_follower()
    if navigator is not None and params is not None:
        raise ValueError("explore takes params or a navigator, not both")
    nav = Navigator(params) if navigator is None else navigator
    start = sim.true_pose
    start_pose = np.array([start.x, start.y, start.heading])
    glob = GlobalEstimator(start_pose)
    gts: list[np.ndarray] = []
    locs: list[np.ndarray] = []
    cells: list[int] = []
    globs: list[np.ndarray] = []
    quals: list[float] = []
    events: list[tuple[str, ...]] = []
    origins: dict[int, np.ndarray] = {}
    recognitions: list[Recognition] = []
    t0 = time.perf_counter()
    step = 0
    while True:
        obs = sim.observe()
        est = nav.step(obs.context)
        if on_step is not None:
            on_step(nav, est)
        pose = sim.true_pose
        gt = np.array([pose.x, pose.y, pose.heading])
        loc = np.array([est.position[0], est.position[1], est.heading])
        if Event.CREATED in est.events and est.place_cell is not None:
            origins[est.place_cell] = _true_origin(gt, loc)
        if Event.RECOGNISED in est.events and est.linked is not None:
            origin = origins[est.linked]
            where = _true_origin(gt, loc)
            recognitions.append(
                Recognition(
                    step,
                    int(est.previous_place_cell) if est.previous_place_cell is not None else -1,
                    int(est.linked),
                    float(np.hypot(*(where - origin))),
                )
            )
        gts.append(gt)
        locs.append(loc)
        cells.append(-1 if est.place_cell is None else est.place_cell)
        globs.append(glob(nav.graph, est.place_cell, est.position, est.heading))
        quals.append(est.quality)
        events.append(tuple(str(e) for e in est.events))
        step += 1
        if progress is not None:
            progress(step)
        if max_steps is not None and step >= max_steps:
            break
        command = follower.next_command(pose)
        if command is None:
            break
        sim.apply(command)
    return ExplorationRecord(
        scenario=scenario.label,
        seed=int(seed),
        start_pose=start_pose,
        ground_truth=np.array(gts),
        local=np.array(locs),
        place_cell=np.array(cells, dtype=int),
        global_estimate=np.array(globs),
        quality=np.array(quals),
        events=events,
        graph=nav.graph,
        cell_true_origin=origins,
        recognitions=recognitions,
        elapsed_s=time.perf_counter() - t0,
    )


def stderr_progress(label: str, total: int | None = None, every: int = 200) -> ProgressFn:
    """A progress callback printing ``label: step N[/total]`` on stderr every ``every`` steps."""

    def report(step: int) -> None:
        if step % every == 0:
            tail = f"/{total}" if total else ""
            print(f"{label}: step {step}{tail}", file=sys.stderr, flush=True)

    return report
