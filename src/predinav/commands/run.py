"""``predinav run SCENARIO --task explore|repeat|homing|shortcut|goal``: one run and its figure.

Every task first explores the scenario's route (the experimenter's manual control, Sec. 5.3) to
build the graph, then runs the task from the model's state alone. Writes run-TASK.json (the
run's figures) and run-TASK.png in ``--out``.
"""

from __future__ import annotations

import argparse

from predinav.commands import _args
from predinav.commands._args import add_noise_args

TASKS = ("explore", "repeat", "homing", "shortcut", "goal")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "run",
        help="one run of a task (explore, repeat, homing, shortcut, goal) with its figure",
        description="Explore SCENARIO's route to build the graph, then run one task on it.",
    )
    p.add_argument("scenario", help="bundled name, path to a .toml, or NAME:VARIANT")
    p.add_argument("--task", choices=TASKS, default="repeat", help="the task (default repeat)")
    _args.add_seed_arg(p, "perception noise seed")
    add_noise_args(p)
    p.add_argument(
        "--variant",
        default=None,
        help="run the task in this variant of the scenario (e.g. modified, shortcut)",
    )
    p.add_argument(
        "--start-cell",
        type=_args.index,
        default=None,
        metavar="K",
        help="index in the route's sequence of the start place cell "
        "(default: 2 for shortcut, else 0)",
    )
    p.add_argument(
        "--goal-cell",
        type=_args.index,
        default=None,
        metavar="K",
        help="index in the route's sequence of the goal of the goal task (default: a third of "
        "the way along the route, reached forward; place cells are recognised only in the "
        "direction they were recorded, so a goal behind the agent's back is hard to track)",
    )
    p.add_argument(
        "--no-context-update",
        action="store_true",
        help="turn the place cells' context update off during the task (Sec. 5.5)",
    )
    p.add_argument(
        "--recognition",
        choices=("on", "off"),
        default=None,
        help="recognition of known place cells during the task (default: off for homing, "
        "on otherwise)",
    )
    p.add_argument("--max-steps", type=_args.count, default=None, metavar="N", help="step budget")
    p.add_argument(
        "--map",
        default=None,
        metavar="FILE",
        help="with --task explore: load this saved map (SQLite) and keep adding to it, or "
        "create it; the run starts at the map's first place cell, so use the scenario that "
        "built it",
    )
    p.add_argument("--out", default="predinav-out", metavar="DIR")  # fmt: skip
    p.set_defaults(func=run_command)


def run_command(args: argparse.Namespace) -> int:
    import json
    from dataclasses import replace

    import matplotlib.pyplot as plt

    from predinav.commands._output import prepare_out_dir, write_or_keep
    from predinav.errors import PredinavError
    from predinav.experiments.common import resolve_scenario
    from predinav.experiments.repeat import TaskConfig
    from predinav.plotting import tasks as plots
    from predinav.tasks import TaskParams

    task = TaskParams()
    if args.max_steps is not None:
        task = replace(task, max_steps=args.max_steps)
    start = args.start_cell
    if start is None:
        start = 2 if args.task == "shortcut" else 0
    recognition = args.task != "homing" if args.recognition is None else args.recognition == "on"
    config = TaskConfig(
        scenario=args.scenario, runs=1, seed=args.seed, angle_noise_deg=args.angle_noise,
        depth_noise=args.depth_noise, task=task, variant=args.variant, start_cell=start,
        context_update=not args.no_context_update,
        recognition=recognition,
    )  # fmt: skip
    if args.map is not None and args.task != "explore":
        raise PredinavError("--map works with --task explore (the tasks start from a fresh map)")
    if args.goal_cell is not None and args.task != "goal":
        raise PredinavError(f"--goal-cell is for --task goal, not --task {args.task}")
    if args.goal_cell is not None and args.goal_cell <= start:
        raise PredinavError(
            f"--goal-cell {args.goal_cell} must come after --start-cell {start} on the route"
        )
    out = prepare_out_dir(args.out)
    world = resolve_scenario(config.task_scenario).world
    if args.task == "explore":
        from predinav.experiments.repeat import build_graph

        if args.map is None:
            built = build_graph(config, args.seed)
        else:
            from predinav.store import open_or_create_map

            nav, writer = open_or_create_map(args.map, config.params)
            try:
                built = build_graph(config, args.seed, navigator=nav, on_step=writer.after_step)
            finally:
                writer.close(nav)
        ex = built.exploration
        figures = {"seed": args.seed, "steps": ex.steps, "place_cells": len(built.nav.graph),
                   "recognitions": len(ex.recognitions), "sequence": built.sequence}  # fmt: skip
        fig, _ = plots.plot_task_map(world, ex, [], f"exploration of {args.scenario}")
    else:
        if args.task == "repeat":
            from predinav.experiments.repeat import repeat_run

            run = repeat_run(config, args.seed)
            fig, _ = plots.plot_repeat(run, world)
        elif args.task == "homing":
            from predinav.experiments.homing import homing_run

            run = homing_run(config, args.seed)
            fig, _ = plots.plot_homing(run, world)
        elif args.task == "shortcut":
            from predinav.experiments.shortcut import shortcut_run

            run = shortcut_run(config, args.seed)
            fig, _ = plots.plot_shortcut(run, world)
        else:
            from predinav.experiments.repeat import build_graph, goal_run, open_sequence

            built = build_graph(config, args.seed)
            goal = args.goal_cell
            if goal is None:
                goal = max(start + 1, len(open_sequence(built.sequence)) // 3)
            elif goal >= len(open_sequence(built.sequence)):
                n = len(open_sequence(built.sequence))
                raise PredinavError(
                    f"--goal-cell {goal} is beyond the route's {n} place cells (0..{n - 1})"
                )
            run = goal_run(config, args.seed, goal, built)
            fig, _ = plots.plot_task_map(world, run.exploration,
                                         [(run.task, plots.REPEAT_COLOUR, "goal")],
                                         f"go to place cell, seed {args.seed}")  # fmt: skip
        figures = dict(run.figures, outcome=str(run.task.outcome))

    def write() -> None:
        (out / f"run-{args.task}.json").write_text(json.dumps(figures, indent=2) + "\n", "utf-8")
        try:
            fig.savefig(out / f"run-{args.task}.png", dpi=110)
        finally:
            plt.close(fig)

    write_or_keep(f"run-{args.task}", write, lambda: figures, str(out))
    for k, v in figures.items():
        if k != "sequence":
            print(f"{k}: {v}")
    print(f"wrote {out / f'run-{args.task}.json'} and {out / f'run-{args.task}.png'}")
    return 0
