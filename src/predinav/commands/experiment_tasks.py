"""``predinav experiment repeat|homing|robustness|shortcut``: the tasks of Sec. 5.4-5.6.

Hooked into ``predinav experiment`` by ``add_task_experiments(sub)`` (called from
``predinav.commands.experiment.register``). Each writes NAME.json (parameters, runs, summary)
and the paper's figure (NAME.png), and prints a short table.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, TextIO

from predinav.commands import _args
from predinav.commands._args import add_noise_args

if TYPE_CHECKING:
    from predinav.experiments.repeat import TaskExperimentResult

_EXPERIMENTS = {
    "repeat": ("Sec. 5.4 / Fig. 12: build the graph on the route, then repeat it forward", "loop"),
    "homing": ("Sec. 5.4 / Fig. 13: build the graph, then home backward to the start", "loop"),
    "robustness": (
        "Sec. 5.5 / Fig. 14: build in SCENARIO, repeat in SCENARIO:modified, context update off",
        "loop",
    ),
    "shortcut": (
        "Sec. 5.6 / Fig. 15: build in SCENARIO, cut first-last link, shortcut in SCENARIO:shortcut",
        "loop",
    ),
}


def _arguments(p: argparse.ArgumentParser, default_scenario: str) -> None:
    p.add_argument(
        "--scenario",
        default=default_scenario,
        help=f"bundled name or path to a .toml (default {default_scenario})",
    )
    p.add_argument("--runs", type=_args.count, default=5, help="runs, one per seed (default 5)")
    p.add_argument("--seed", type=_args.seed, default=0, help="first seed; run k uses seed + k")
    add_noise_args(p)
    _args.add_model_args(p)
    _args.add_odometry_args(p, blind=False)
    _args.add_run_args(
        p, "folder for the JSON and the figure (default predinav-out)",
        "step budget of each task run (default 8000)",
    )  # fmt: skip
    p.add_argument(
        "--map",
        default=None,
        metavar="FILE",
        help="build the graph on a saved map (SQLite): load it and keep adding to it, or create "
        "it; the exploration starts at the map's first place cell, so use the scenario that "
        "built it (needs --runs 1; the task itself runs on a copy)",
    )


def add_task_experiments(sub: argparse._SubParsersAction) -> None:
    """Add the four task experiments to ``predinav experiment``'s sub-commands."""
    for name, (text, scenario) in _EXPERIMENTS.items():
        p = sub.add_parser(name, help=text, description=text + f"; writes {name}.json and "
                           f"{name}.png.")  # fmt: skip
        _arguments(p, scenario)
        if name == "robustness":
            p.add_argument("--variant", default="modified", help="the changed world's variant")
            p.add_argument("--context-update", action="store_true",
                           help="keep the context update on (Sec. 5.5 turns it off)")  # fmt: skip
        if name == "homing":
            p.add_argument(
                "--recognition",
                action="store_true",
                help="keep the recognition of known place cells on while homing (default off)",
            )
        if name == "shortcut":
            p.add_argument("--variant", default="shortcut", help="the opened world's variant")
            p.add_argument(
                "--start-cell",
                type=_args.index,
                default=2,
                help="index of the start place cell in the route (default 2: third)",
            )
        p.set_defaults(func=run_task_experiment, experiment_name=name)


def config_from_args(args: argparse.Namespace):
    """The TaskConfig of a parsed command line."""
    from dataclasses import replace

    from predinav.experiments.repeat import TaskConfig
    from predinav.tasks import TaskParams

    task = TaskParams()
    if args.max_steps is not None:
        task = replace(task, max_steps=args.max_steps)
    kw = {
        "scenario": args.scenario, "runs": args.runs, "seed": args.seed,
        "angle_noise_deg": args.angle_noise, "depth_noise": args.depth_noise, "task": task,
        "params": _args.model_params(args), "odometry": _args.odometry_config(args)[0],
    }  # fmt: skip
    name = args.experiment_name
    if name == "robustness":
        kw.update(variant=args.variant, context_update=bool(args.context_update))
    if name == "shortcut":
        kw.update(variant=args.variant, start_cell=args.start_cell)
    if name == "homing":
        kw.update(recognition=bool(args.recognition))
    return TaskConfig(**kw)


def run_experiment(name: str, config, jobs: int = 1):
    """Run one of the four experiments and return its TaskExperimentResult."""
    if name == "repeat":
        from predinav.experiments.repeat import run_repeat as fn
    elif name == "homing":
        from predinav.experiments.homing import run_homing as fn
    elif name == "robustness":
        from predinav.experiments.robustness import run_robustness as fn
    else:
        from predinav.experiments.shortcut import run_shortcut as fn
    return fn(config, jobs=jobs)


def write_outputs(result, out_dir) -> list:
    """NAME.json and NAME.png (the figure of the median run); returns the paths."""
    import json
    from pathlib import Path

    import matplotlib.pyplot as plt

    from predinav.experiments.common import resolve_scenario
    from predinav.plotting import tasks as plots

    name = result.experiment
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8")
    key = {"repeat": "mean_deviation_bu", "homing": "final_error_bu",
           "robustness": "mean_deviation_bu", "shortcut": "path_length_bu"}[name]  # fmt: skip
    order = sorted(range(len(result.runs)), key=lambda i: result.runs[i].figures[key])
    typical = result.runs[order[len(order) // 2]]
    world = resolve_scenario(result.config.task_scenario).world
    draw = {"repeat": plots.plot_repeat, "homing": plots.plot_homing,
            "robustness": plots.plot_robustness, "shortcut": plots.plot_shortcut}[name]  # fmt: skip
    fig = draw(typical, world)[0]
    fig.savefig(out / f"{name}.png", dpi=110)
    plt.close(fig)
    return [path, out / f"{name}.png"]


def print_table(result: TaskExperimentResult, file: TextIO | None = None) -> None:
    """The runs as a table and the summary, on ``file`` (standard output as it is at the call,
    so that a redirected or captured stdout is honoured)."""
    file = sys.stdout if file is None else file
    runs = [r.to_json() for r in result.runs]
    keys = list(runs[0])
    print(" ".join(f"{k[:14]:>14}" for k in keys), file=file)
    for r in runs:
        cells = []
        for k in keys:
            v = r[k]
            cells.append(f"{v:>14.3f}" if isinstance(v, float) else f"{v!s:>14}")
        print(" ".join(cells), file=file)
    print(f"summary: {result.summary}", file=file)


def run_on_map(name: str, config, path: str):
    """The experiment's single run, its graph built on (and committed to) the map at ``path``."""
    from predinav.errors import PredinavError
    from predinav.experiments.repeat import TaskExperimentResult, build_graph
    from predinav.store import open_or_create_map

    if config.runs != 1:
        raise PredinavError("--map needs --runs 1: every run would add to the same map")
    if name == "repeat":
        from predinav.experiments.repeat import repeat_run as fn
    elif name == "homing":
        from predinav.experiments.homing import homing_run as fn
    elif name == "robustness":
        from predinav.experiments.robustness import robustness_run as fn
    else:
        from predinav.experiments.shortcut import shortcut_run as fn
    nav, writer = open_or_create_map(path, config.params)
    try:
        built = build_graph(config, config.seed, navigator=nav, on_step=writer.after_step)
    finally:
        writer.close(nav)
    return TaskExperimentResult(name, config, [fn(config, config.seed, built)])


def run_task_experiment(args: argparse.Namespace) -> int:
    from predinav.commands._output import prepare_out_dir, write_or_keep

    config = config_from_args(args)
    prepare_out_dir(args.out)
    name = args.experiment_name
    print(f"{name}: {config.runs} runs on {config.scenario} ...", file=sys.stderr, flush=True)
    if args.map is None:
        result = run_experiment(name, config, jobs=args.jobs)
    else:
        result = run_on_map(name, config, args.map)
    paths = write_or_keep(name, lambda: write_outputs(result, args.out), result.to_json, args.out)
    print_table(result)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0
