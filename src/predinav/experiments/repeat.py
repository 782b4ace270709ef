"""Sec. 5.4 (Fig. 12): build the graph along the route, then repeat the route forward.

This module also holds what the four task experiments share (repeat, homing, robustness,
shortcut): their configuration, the exploration that builds the graph, the placement of the agent
at a place cell, the trajectory deviation and the summary. Ground truth only evaluates; the
controllers see the Navigator's state alone.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np

from predinav.experiments.common import ExperimentConfig, resolve_scenario, vision_params
from predinav.model.params import ParameterError
from predinav.parallel import ProcessExecutor
from predinav.sim.odometry import OdometryParams
from predinav.tasks import (
    Experimenter,
    RepeatController,
    TaskParams,
    TaskRun,
    place_agent,
    route_sequence,
    run_task,
)


@dataclass(frozen=True)
class TaskConfig(ExperimentConfig):
    """What a task experiment runs. Run k uses seed ``seed + k`` (perception noise); the graph is
    built on ``scenario`` (its route is explored once, Sec. 5.3)."""

    task: TaskParams = field(default_factory=TaskParams)
    """The controllers' parameters (speed and turn rate are taken from the scenario)."""
    variant: str | None = None
    """The world the task runs in: a variant of ``scenario`` (robustness: "modified", shortcut:
    "shortcut"); None: the same world."""
    start_cell: int = 0
    """Index in the route's sequence of the place cell the task starts from (shortcut: 2, the
    third place cell, Sec. 5.6)."""
    context_update: bool = True
    """The place cells' context update during the task (Sec. 5.5 turns it off)."""
    recognition: bool = True
    """The Navigator's recognition of known place cells (Sec. 4.6) during the task."""
    odometry: OdometryParams | None = None
    """Simulated odometry given to the model with each view, while exploring and during the task
    (None: vision alone, the paper's experiments)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.start_cell, int) or self.start_cell < 0:
            raise ParameterError(
                f"TaskConfig.start_cell must be an int >= 0, got {self.start_cell!r}"
            )

    @property
    def task_scenario(self) -> str:
        """The spec of the world the task runs in."""
        base = self.scenario.split(":")[0] if self.variant else self.scenario
        return f"{base}:{self.variant}" if self.variant else self.scenario

    def to_dict(self) -> dict:
        return {
            "scenario": self.scenario,
            "task_scenario": self.task_scenario,
            "runs": self.runs,
            "seed": self.seed,
            "angle_noise_deg": self.angle_noise_deg,
            "depth_noise": self.depth_noise,
            "start_cell": self.start_cell,
            "context_update": self.context_update,
            "recognition": self.recognition,
            "task": asdict(self.task),
            "odometry": None if self.odometry is None else self.odometry.to_dict(),
            "model": self.params.to_dict(),
        }


@dataclass
class Built:
    """A graph built by exploring the route: the navigator (kept in this process), the
    exploration run, and the route's sequence of place cells."""

    sim: object
    nav: object
    exploration: TaskRun
    sequence: list[int]
    creation_step: dict[int, int]
    """The step of the exploration at which each place cell was created."""

    def copy(self) -> Built:
        """An independent copy (navigator, graph and simulation), to run several tasks from one
        exploration."""
        return copy.deepcopy(self)

    def start_pose(self, cell: int):
        """The true pose at which ``cell`` was created (where the experimenter puts the agent)."""
        from predinav.sim import Pose

        t = self.creation_step[cell]
        return Pose(*self.exploration.ground_truth[t])

    def place_at(self, nav, cell: int) -> None:
        """Tell ``nav`` it stands where ``cell`` was created, with the estimate it had then."""
        t = self.creation_step[cell]
        est = self.exploration.estimate[t]
        place_agent(nav, cell, est[:2], float(est[2]))


def sequence_cell(sequence: list[int], index: int, what: str = "start_cell") -> int:
    """The place cell at ``index`` of the route's sequence; a PredinavError naming ``what`` and
    the sequence's length if there is none (the length is known only after the exploration)."""
    from predinav.errors import PredinavError

    if not -len(sequence) <= index < len(sequence):
        n = len(sequence)
        raise PredinavError(
            f"{what} {index} is beyond the route's sequence of {n} place cells (0..{n - 1})"
        )
    return sequence[index]


def build_graph(config: TaskConfig, seed: int, navigator=None, on_step=None) -> Built:
    """Explore the scenario's route once (the experimenter's manual control, Sec. 5.3) and
    return what the tasks start from. The Navigator is a fresh one unless ``navigator`` is given
    (one loaded from a saved map); ``on_step`` is passed to ``run_task``."""
    from predinav.model.navigator import Navigator
    from predinav.sim import Simulation

    scenario = resolve_scenario(config.scenario)
    sim = Simulation(
        scenario,
        vision_params(config.angle_noise_deg, config.depth_noise),
        seed,
        odometry=config.odometry,
    )
    nav = Navigator(config.params) if navigator is None else navigator
    tp = config.task.for_scenario(scenario)
    budget = max(tp.max_steps, 20 * _route_steps(scenario))
    from dataclasses import replace

    run = run_task(sim, nav, Experimenter(sim), replace(tp, max_steps=budget), on_step=on_step)
    created = {}
    for t, ev in enumerate(run.events):
        if "created" in ev:
            created[int(run.place_cell[t])] = t
    return Built(sim, nav, run, route_sequence(run.place_cell), created)


def _route_steps(scenario) -> int:
    wp = np.vstack([[scenario.start.x, scenario.start.y], scenario.waypoints])
    length = float(np.sum(np.hypot(*np.diff(wp, axis=0).T)))
    return int(length / scenario.speed) + 1


def task_simulation(config: TaskConfig, built: Built, seed: int, cell: int):
    """A simulation of the task's world with the agent where ``cell`` was created."""
    from predinav.sim import Simulation

    scenario = resolve_scenario(config.task_scenario)
    vision = vision_params(config.angle_noise_deg, config.depth_noise)
    # the task's perception noise is a child stream of the run's seed
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    return Simulation(
        scenario, vision, rng, start=built.start_pose(cell), odometry=config.odometry
    )


def trajectory_deviation(path: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Distance (T,) of each point of ``path`` (T, 2) to the polyline ``reference`` (R, 2)."""
    p = np.asarray(path, float)[:, :2]
    r = np.asarray(reference, float)[:, :2]
    if len(r) == 1:
        return np.hypot(*(p - r[0]).T)
    a, b = r[:-1], r[1:]  # (S, 2)
    ab = b - a
    den = np.maximum(np.sum(ab**2, axis=1), 1e-18)  # (S,)
    out = np.empty(len(p))
    for i in range(0, len(p), 256):
        q = p[i : i + 256, None, :]  # (B, 1, 2)
        t = np.clip(np.sum((q - a) * ab, axis=-1) / den, 0.0, 1.0)  # (B, S)
        c = a + t[..., None] * ab  # (B, S, 2)
        out[i : i + 256] = np.min(np.hypot(q[..., 0] - c[..., 0], q[..., 1] - c[..., 1]), axis=1)
    return out


# results -----------------------------------------------------------------------------------------
@dataclass
class TaskRunResult:
    """One run of a task experiment: its JSON figures, the exploration and the task run."""

    seed: int
    figures: dict
    """The JSON ``runs`` item (seed included)."""
    exploration: TaskRun
    task: TaskRun
    sequence: list[int]
    reference: TaskRun | None = None
    """Robustness: the same repeat in the unmodified world."""
    extra: dict = field(default_factory=dict)

    @property
    def reached(self) -> bool:
        return bool(self.figures["reached"])

    def to_json(self) -> dict:
        return dict(self.figures)


@dataclass
class TaskExperimentResult:
    experiment: str
    config: TaskConfig
    runs: list[TaskRunResult]

    @property
    def summary(self) -> dict:
        """The rate of runs that reached the goal and the mean of every numeric figure."""
        out: dict = {"reached_rate": float(np.mean([r.reached for r in self.runs]))}
        keys = [k for k in self.runs[0].figures if k not in ("seed", "reached")]
        for k in keys:
            vals = [r.figures[k] for r in self.runs if r.figures[k] is not None]
            if vals and all(isinstance(v, bool) for v in vals):
                out[f"{k}_rate"] = float(np.mean(vals))
            elif vals and all(isinstance(v, int | float) for v in vals):
                out[f"mean_{k}"] = float(np.mean(vals))
        out["outcomes"] = {
            o: sum(r.task.outcome == o for r in self.runs) for o in ("reached", "stuck", "budget")
        }
        return out

    def to_json(self) -> dict:
        return {
            "experiment": self.experiment,
            "parameters": self.config.to_dict(),
            "runs": [r.to_json() for r in self.runs],
            "summary": self.summary,
        }


def run_seeds(
    fn: Callable[[TaskConfig, int], TaskRunResult],
    name: str,
    config: TaskConfig,
    jobs: int = 1,
) -> TaskExperimentResult:
    """``fn(config, seed)`` for every seed, in ``jobs`` processes."""
    seeds = config.seeds
    if jobs <= 1 or len(seeds) == 1:
        runs = [fn(config, s) for s in seeds]
    else:
        with ProcessExecutor(min(jobs, len(seeds))) as pool:
            runs = pool.map(partial(fn, config), seeds)
    return TaskExperimentResult(name, config, runs)


# the repeat experiment ---------------------------------------------------------------------------
def repeat_run(config: TaskConfig, seed: int, built: Built | None = None) -> TaskRunResult:
    """Build the graph, put the agent back at the first place cell, repeat the sequence."""
    built = build_graph(config, seed) if built is None else built.copy()
    nav = built.nav
    seq = built.sequence
    start = sequence_cell(seq, config.start_cell)
    sim = task_simulation(config, built, seed, start)
    built.place_at(nav, start)
    if not config.context_update:
        from predinav.tasks import set_context_update

        set_context_update(nav, False)
    tp = config.task.for_scenario(sim.scenario)
    controller = RepeatController(seq, tp, start_index=min(config.start_cell + 1, len(seq) - 1))
    run = run_task(sim, nav, controller, tp)
    explored = built.exploration.ground_truth
    dev = trajectory_deviation(run.ground_truth, explored[built.creation_step[start] :])
    figures = {
        "seed": seed,
        "reached": run.reached,
        "mean_deviation_bu": float(np.mean(dev)),
        "max_deviation_bu": float(np.max(dev)),
        "steps": run.steps,
    }
    return TaskRunResult(seed, figures, built.exploration, run, seq)


def run_repeat(config: TaskConfig | None = None, jobs: int = 1) -> TaskExperimentResult:
    """Sec. 5.4's forward navigation over every seed."""
    return run_seeds(repeat_run, "repeat", config or TaskConfig(), jobs)


def copy_navigator(nav):
    """An independent copy of a Navigator (graph and state), to run two tasks from one graph."""
    return copy.deepcopy(nav)


def open_sequence(sequence: list[int]) -> list[int]:
    """The route's sequence without its closing repeat (a loop route ends where it started: the
    last place cell of the sequence is then the one before the recognised first one)."""
    seq = list(sequence)
    while len(seq) > 1 and seq[-1] in seq[:-1]:
        seq.pop()
    return seq


def goal_run(
    config: TaskConfig, seed: int, goal_index: int = -1, built: Built | None = None
) -> TaskRunResult:
    """Build the graph, start at the route's ``start_cell``, go to the place cell at
    ``goal_index`` of the route's sequence through the graph's shortest sequence (Sec. 4.8)."""
    from predinav.tasks import GoalController

    built = build_graph(config, seed) if built is None else built.copy()
    nav = built.nav
    seq = open_sequence(built.sequence)
    start = sequence_cell(seq, config.start_cell)
    goal = sequence_cell(seq, goal_index, "goal cell")
    sim = task_simulation(config, built, seed, start)
    built.place_at(nav, start)
    set_update = config.context_update
    if not set_update:
        from predinav.tasks import set_context_update

        set_context_update(nav, False)
    tp = config.task.for_scenario(sim.scenario)
    ctrl = GoalController(goal, tp)
    run = run_task(sim, nav, ctrl, tp)
    goal_true = built.exploration.ground_truth[built.creation_step.get(goal, 0), :2]
    figures = {
        "seed": seed,
        "reached": run.reached,
        "final_error_bu": float(np.hypot(*(run.ground_truth[-1, :2] - goal_true))),
        "path_length_bu": run.path_length,
        "steps": run.steps,
    }
    return TaskRunResult(seed, figures, built.exploration, run, seq, extra={"path": ctrl.path})
