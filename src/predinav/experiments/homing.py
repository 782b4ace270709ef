"""Sec. 5.4 (Fig. 13): build the graph along the route, then home backward to the start.

Homing starts where the exploration ended, in the last place cell of the route's sequence, and
goes back through the previous place cells by visual odometry (Sec. 4.9). The final error is the
true distance between where the agent stops and where the exploration started.
"""

from __future__ import annotations

import numpy as np

from predinav.experiments.repeat import (
    Built,
    TaskConfig,
    TaskExperimentResult,
    TaskRunResult,
    build_graph,
    open_sequence,
    run_seeds,
)
from predinav.tasks import HomingController, run_task, set_context_update, set_recognition


def homing_config(**kw) -> TaskConfig:
    """The experiment's defaults: recognition off during homing ("using only visual odometry",
    Sec. 5.4). Measured on loop, seeds 0-4, 0.5 degree / 1 %: with the Navigator's recognition on,
    homing links new place cells to old ones recorded facing the other way, and tracking on those
    afterwards is poor (3 of 5 runs within 2 BU, one stuck 31 BU away); with it off, 5 of 5.
    ``recognition=True`` keeps Sec. 4.9's drift correction for those who want it."""
    kw.setdefault("recognition", False)
    return TaskConfig(**kw)


def homing_sequence(sequence: list[int]) -> list[int]:
    """The sequence homing goes back along: the route's, without its closing repeat."""
    return open_sequence(sequence)


def homing_run(config: TaskConfig, seed: int, built: Built | None = None) -> TaskRunResult:
    built = build_graph(config, seed) if built is None else built.copy()
    nav, sim = built.nav, built.sim
    seq = homing_sequence(built.sequence)
    tp = config.task.for_scenario(sim.scenario)
    set_context_update(nav, config.context_update)
    set_recognition(nav, config.recognition)
    run = run_task(sim, nav, HomingController(seq, tp), tp)
    start = built.exploration.ground_truth[0, :2]
    final = run.ground_truth[-1, :2]
    figures = {
        "seed": seed,
        "reached": run.reached,
        "final_error_bu": float(np.hypot(*(final - start))),
        "steps": run.steps,
        "new_place_cells": len(nav.graph) - run.cells_before,
        "recognitions": len(run.recognitions),
    }
    return TaskRunResult(seed, figures, built.exploration, run, seq)


def run_homing(config: TaskConfig | None = None, jobs: int = 1) -> TaskExperimentResult:
    """Sec. 5.4's backward navigation over every seed."""
    return run_seeds(homing_run, "homing", config or homing_config(), jobs)
