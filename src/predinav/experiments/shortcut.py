"""Sec. 5.6 (Fig. 15): build the graph in ``loop``, disconnect its first and last place cells,
start from the third place cell in ``loop:shortcut`` (a gap opened in a wall) and reach the last
place cell. The graph's own route is the whole loop; the shortcut cuts through the opening.
"""

from __future__ import annotations

import numpy as np

from predinav.experiments.homing import homing_sequence
from predinav.experiments.repeat import (
    Built,
    TaskConfig,
    TaskExperimentResult,
    TaskRunResult,
    build_graph,
    run_seeds,
    sequence_cell,
    task_simulation,
)
from predinav.tasks import ShortcutController, run_task


def shortcut_config(**kw) -> TaskConfig:
    """The experiment's defaults: loop, the shortcut variant, from the third place cell."""
    kw.setdefault("variant", "shortcut")
    kw.setdefault("start_cell", 2)
    return TaskConfig(**kw)


def disconnect_ends(graph, sequence: list[int], unlink=None) -> list[tuple[int, int]]:
    """Remove every edge between the first and the last place cells of the route (the loop
    closure, Sec. 5.6: "first and last place cell of the main loop were disconnected"): edges
    joining cells whose indices along the sequence differ by more than one. Returns them.
    ``unlink(a, b)`` removes one (default ``graph.unlink``; ``Navigator.unlink`` also takes it
    out of the relaxed map)."""
    index = {c: i for i, c in enumerate(sequence)}
    remove = graph.unlink if unlink is None else unlink
    removed = []
    for a, b, _ in graph.edges():
        if a in index and b in index and abs(index[a] - index[b]) > 1:
            remove(a, b)
            removed.append((a, b))
    return removed


def shortcut_run(config: TaskConfig, seed: int, built: Built | None = None) -> TaskRunResult:
    built = build_graph(config, seed) if built is None else built.copy()
    nav = built.nav
    seq = homing_sequence(built.sequence)
    removed = disconnect_ends(nav.graph, seq, nav.unlink)
    start, goal = sequence_cell(seq, config.start_cell), seq[-1]
    graph_route = nav.graph.reach_from(start).get(goal)
    sim = task_simulation(config, built, seed, start)
    built.place_at(nav, start)
    tp = config.task.for_scenario(sim.scenario)
    ctrl = ShortcutController(goal, tp)
    run = run_task(sim, nav, ctrl, tp)
    new = set(range(run.cells_before, len(nav.graph)))
    # the new sequence is linked when the Navigator recognised a known place cell from it
    linked = any(to < run.cells_before for _, _, to in run.recognitions)
    figures = {
        "seed": seed,
        "reached": run.reached,
        "path_length_bu": run.path_length,
        "graph_route_length_bu": None if graph_route is None else float(graph_route.length),
        "linked": bool(linked),
        "steps": run.steps,
        "new_place_cells": len(new),
        "recognitions": len(run.recognitions),
    }
    goal_true = built.exploration.ground_truth[built.creation_step[goal], :2]
    figures["final_error_bu"] = float(np.hypot(*(run.ground_truth[-1, :2] - goal_true)))
    return TaskRunResult(
        seed, figures, built.exploration, run, seq,
        extra={"removed": removed, "start": start, "goal": goal, "shortcuts": ctrl.shortcuts},
    )  # fmt: skip


def run_shortcut(config: TaskConfig | None = None, jobs: int = 1) -> TaskExperimentResult:
    """Sec. 5.6 over every seed."""
    return run_seeds(shortcut_run, "shortcut", config or shortcut_config(), jobs)
