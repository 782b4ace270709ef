"""Sec. 5.5 (Fig. 14): build the graph in ``loop``, repeat it in ``loop:modified`` with the
context update off, and compare with the same repeat in the unmodified world.

Both repeats start from copies of the same navigator (same graph), at the first place cell, with
the place cells' context update off (Sec. 5.5: "to force the agent to use previously recorded
contexts"). The deviation is the distance from the modified-world trajectory to the reference
one. Fig. 14 also shows the grid and head direction cells' activities at one point of both runs.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from predinav.experiments.repeat import (
    Built,
    TaskConfig,
    TaskExperimentResult,
    TaskRunResult,
    build_graph,
    copy_navigator,
    run_seeds,
    sequence_cell,
    task_simulation,
    trajectory_deviation,
)
from predinav.tasks import RepeatController, run_task, set_context_update

PROBE_POINT = (24.0, 3.0)
"""Where Fig. 14 (b, c) looks at the cells (world BU): the south corridor, beside the wall that
the modified world moves by one block."""


def robustness_config(**kw) -> TaskConfig:
    """The experiment's defaults: loop, the modified variant, context update off."""
    kw.setdefault("variant", "modified")
    kw.setdefault("context_update", False)
    return TaskConfig(**kw)


def activity_probe(point: tuple[float, float], radius: float = 0.3):
    """A run_task probe capturing the grid and head direction activities the first time the agent
    passes within ``radius`` of ``point`` (the point is chosen with ground truth: it is for the
    figure only)."""

    def probe(nav, gt: np.ndarray, t: int):
        if np.hypot(gt[0] - point[0], gt[1] - point[1]) > radius or nav.active_id is None:
            return None
        return {
            "step": t,
            "true_pose": gt.tolist(),
            "grid": nav.grid_activity,
            "head_direction": nav.head_direction_activity,
            "spacing": nav.primary.params.spacing,
        }

    return probe


def robustness_run(config: TaskConfig, seed: int, built: Built | None = None) -> TaskRunResult:
    built = build_graph(config, seed) if built is None else built.copy()
    seq = built.sequence
    start = sequence_cell(seq, config.start_cell)
    results = {}
    for world in ("reference", "modified"):
        nav = copy_navigator(built.nav)
        cfg = config if world == "modified" else replace(config, variant=None)
        sim = task_simulation(cfg, built, seed, start)
        built.place_at(nav, start)
        set_context_update(nav, config.context_update)
        tp = config.task.for_scenario(sim.scenario)
        ctrl = RepeatController(seq, tp, start_index=min(config.start_cell + 1, len(seq) - 1))
        results[world] = run_task(sim, nav, ctrl, tp, probe=activity_probe(PROBE_POINT))
    ref, mod = results["reference"], results["modified"]
    dev = trajectory_deviation(mod.ground_truth, ref.ground_truth)
    figures = {
        "seed": seed,
        "reached": mod.reached,
        "mean_deviation_bu": float(np.mean(dev)),
        "max_deviation_bu": float(np.max(dev)),
        "reference_reached": ref.reached,
        "steps": mod.steps,
    }
    return TaskRunResult(seed, figures, built.exploration, mod, seq, reference=ref)


def run_robustness(config: TaskConfig | None = None, jobs: int = 1) -> TaskExperimentResult:
    """Sec. 5.5 over every seed."""
    return run_seeds(robustness_run, "robustness", config or robustness_config(), jobs)
