"""``predinav experiment drift|spacing``: the mapping experiments of Sec. 5.2-5.3.

The experiments return result objects (``predinav.experiments``); this command writes their JSON,
figures and TUM trajectories, and prints a short table.
"""

from __future__ import annotations

import argparse
import sys

from predinav.commands import _args
from predinav.commands._args import add_noise_args


def _common(p: argparse.ArgumentParser, runs: int) -> None:
    p.add_argument(
        "--scenario",
        default="loop",
        help="bundled name, path to a .toml, or NAME:VARIANT (default: loop)",
    )
    p.add_argument(
        "--runs", type=_args.count, default=runs, help=f"runs, one per seed (default {runs})"
    )
    p.add_argument(
        "--seed", type=_args.seed, default=0, help="first seed; run k uses seed + k (default 0)"
    )
    add_noise_args(p)
    _args.add_model_args(p)
    _args.add_run_args(p, "folder for the JSON, figures and trajectories (default predinav-out)")
    p.add_argument(
        "--kernel",
        choices=("numpy", "reference", "fast"),
        default=None,
        help="implementation of Eq. 5 (default: the model's default)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``experiment`` command and its sub-commands."""
    p = subparsers.add_parser(
        "experiment",
        help="run an experiment of the paper (Sec. 5.2-5.6: drift, spacing, repeat, homing, "
        "robustness, shortcut) or beyond it (kidnap, generalise, fusion)",
        description="Run one of the paper's experiments and write its JSON and figures.",
    )
    sub = p.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)
    d = sub.add_parser(
        "drift",
        help="Sec. 5.3 / Fig. 10-11: drift of the estimate along the route, loop closure",
        description="Explore the scenario's route once per seed; write drift.json, drift.png "
        "(Fig. 10), graph.png (Fig. 11) and gt-SEED.tum / est-SEED.tum.",
    )
    _common(d, runs=5)
    d.add_argument(
        "--map",
        default=None,
        metavar="FILE",
        help="load this saved map (SQLite) and keep adding to it, or create it; the run starts "
        "at the map's first place cell, so use it with the scenario that built the map "
        "(needs --runs 1)",
    )
    _args.add_odometry_args(d)
    d.set_defaults(func=run_drift_command)
    s = sub.add_parser(
        "spacing",
        help="Sec. 5.2 / Fig. 9: precision and noise sensitivity against the grid spacing",
        description="For each grid spacing: the drift runs and a noise-sensitivity probe; "
        "writes spacing.json and spacing.png (Fig. 9: the module at 0.1, 0.3 and 0.9 BU).",
    )
    _common(s, runs=3)
    s.add_argument(
        "--spacings",
        type=_args.spacing_list,
        default=(0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0),
        help="comma-separated spacings in BU (default 0.1,0.2,0.3,0.5,0.7,0.9,1.0)",
    )
    _args.add_odometry_args(s, blind=False)
    s.set_defaults(func=run_spacing_command)
    from predinav.commands.experiment_generalise import add_generalise_experiment
    from predinav.commands.experiment_tasks import add_task_experiments

    add_task_experiments(sub)
    from predinav.commands.experiment_kidnap import add_kidnap_experiment

    add_kidnap_experiment(sub, _common, _params)
    add_generalise_experiment(sub)
    from predinav.commands.experiment_fusion import add_fusion_experiment

    add_fusion_experiment(sub)


def _params(args: argparse.Namespace):
    from dataclasses import replace

    params = _args.model_params(args)
    if args.kernel is not None:
        modules = tuple(replace(m, kernel=args.kernel) for m in params.grid_modules)
        params = replace(params, grid_modules=modules)
    return params


def _check(args: argparse.Namespace):
    """What argparse cannot check alone, before any work: the model's parameters (``--set``),
    returned, then the output folder."""
    from predinav.commands._output import prepare_out_dir

    params = _params(args)
    prepare_out_dir(args.out)
    return params


def write_drift_outputs(result, out_dir, scenario) -> list:
    """drift.json, drift.png, graph.png and the TUM files of every run; returns the paths."""
    import json
    from pathlib import Path

    import matplotlib.pyplot as plt
    import numpy as np

    from predinav.plotting.drift import plot_drift, plot_graph_figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    path = out / "drift.json"
    path.write_text(json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8")
    paths.append(path)
    # the figures show the most typical run: the one whose mean error is the median
    order = np.argsort([r.mean_error_bu for r in result.runs])
    typical = result.runs[int(order[len(order) // 2])].record
    fig, _ = plot_drift(typical, scenario.world)
    fig.savefig(out / "drift.png", dpi=110)
    plt.close(fig)
    fig, _ = plot_graph_figure(typical, scenario.world)
    fig.savefig(out / "graph.png", dpi=110)
    plt.close(fig)
    paths += [out / "drift.png", out / "graph.png"]
    paths += write_tum_files(result, out)
    return paths


def save_drift_outputs(result, out_dir, scenario) -> list:
    """``write_drift_outputs``, keeping drift.json in the temporary folder if that fails."""
    from predinav.commands._output import write_or_keep

    return write_or_keep(
        "drift",
        lambda: write_drift_outputs(result, out_dir, scenario),
        result.to_json,
        str(out_dir),
    )


def write_tum_files(result, out) -> list:
    """gt-SEED.tum and est-SEED.tum per run (t = step index in s; estimate steps without a
    place cell are left out)."""
    import numpy as np

    from predinav.evaluation.trajectory import Trajectory, write_tum

    paths = []
    for run in result.runs:
        rec = run.record
        t = np.arange(rec.steps, dtype=float)
        ok = np.all(np.isfinite(rec.global_estimate), axis=1)
        header = f"predinav drift: {rec.scenario}, seed {rec.seed}"
        paths.append(
            write_tum(
                out / f"gt-{rec.seed}.tum",
                Trajectory(t, rec.ground_truth),
                header + ", ground truth",
            )
        )
        paths.append(
            write_tum(
                out / f"est-{rec.seed}.tum",
                Trajectory(t[ok], rec.global_estimate[ok]),
                header + ", global estimate",
            )
        )
    return paths


def print_drift_table(result, file=None) -> None:
    """A short table of the runs and the summary (on stdout by default)."""
    file = file if file is not None else sys.stdout

    def f(v, fmt=".3f"):
        return "-" if v is None else format(v, fmt)

    print(
        f"{'seed':>5} {'mean BU':>8} {'max BU':>7} {'head deg':>8} {'cells':>5} "
        f"{'closed':>6} {'closure BU':>10} {'steps':>6} {'time s':>6}",
        file=file,
    )
    for r in result.runs:
        print(
            f"{r.seed:>5} {r.mean_error_bu:>8.3f} {r.max_error_bu:>7.3f} "
            f"{r.mean_heading_error_deg:>8.2f} {r.place_cells:>5} {str(r.loop_closed):>6} "
            f"{f(r.closure_error_bu):>10} {r.steps:>6} {r.elapsed_s:>6.1f}",
            file=file,
        )
    s = result.summary
    print(
        f"summary: mean {s['mean_error_bu']:.3f} BU, max {s['max_error_bu']:.3f} BU, "
        f"closure {f(s['closure_error_bu'])} BU, loop closed {s['loop_closure_rate']:.0%} "
        f"(paper, Sec. 5.3: mean 0.63, max 1.90, closure 0.69)",
        file=file,
    )
    partial = [r for r in result.runs if r.global_estimate_pct < 100.0]
    if partial:
        seeds = ", ".join(f"{r.seed} ({r.global_estimate_pct:.1f} %)" for r in partial)
        print(
            f"global estimate on part of the steps only, seeds {seeds}: the errors are over "
            "those; the rest was tracked in place cells not connected to the first one (lost)",
            file=file,
        )


def run_drift_command(args: argparse.Namespace) -> int:
    from predinav.experiments.common import resolve_scenario
    from predinav.experiments.drift import DriftConfig, run_drift

    params = _check(args)
    odometry, blind = _args.odometry_config(args)
    scenario = resolve_scenario(args.scenario)
    _args.check_blind_within_route(blind, scenario, args.max_steps)
    config = DriftConfig(
        scenario=args.scenario,
        runs=args.runs,
        seed=args.seed,
        angle_noise_deg=args.angle_noise,
        depth_noise=args.depth_noise,
        params=params,
        max_steps=args.max_steps,
        odometry=odometry,
        blind=blind,
    )

    def progress(seed: int, step: int) -> None:
        if args.jobs > 1:
            print(f"drift: seed {seed} done ({step} steps)", file=sys.stderr, flush=True)
        elif step % 250 == 0:
            print(f"drift: seed {seed}, step {step}", file=sys.stderr, flush=True)

    if args.jobs > 1:
        print(f"drift: {args.runs} runs on {args.jobs} processes ...", file=sys.stderr, flush=True)
    if args.map is None:
        result = run_drift(config, jobs=args.jobs, progress=progress)
    else:
        result = _run_drift_on_map(config, args.map, progress)
    paths = save_drift_outputs(result, args.out, scenario)
    print_drift_table(result)
    print(f"wrote {', '.join(str(p) for p in paths[:3])} and {len(paths) - 3} TUM files")
    return 0


def _run_drift_on_map(config, path: str, progress):
    """The single drift run with its navigator loaded from (and committed to) a map file."""
    from predinav.errors import PredinavError
    from predinav.experiments.drift import DriftResult, run_one
    from predinav.store import open_or_create_map

    if config.runs != 1:
        raise PredinavError("--map needs --runs 1: every run would add to the same map")
    nav, writer = open_or_create_map(path, config.params)
    try:
        run = run_one(
            config,
            config.seed,
            lambda step: progress(config.seed, step),
            navigator=nav,
            on_step=writer.after_step,
        )
    finally:
        writer.close(nav)
    print(f"map {path}: {len(nav.graph)} place cells", file=sys.stderr)
    return DriftResult(config, [run])


def run_spacing_command(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import matplotlib.pyplot as plt

    from predinav.commands._output import write_or_keep
    from predinav.experiments.spacing import SpacingConfig, run_spacing
    from predinav.plotting.drift import plot_grid_activities

    odometry, _ = _args.odometry_config(args)  # every flag checked before the folder is made
    params = _check(args)
    config = SpacingConfig(
        scenario=args.scenario,
        spacings=args.spacings,
        runs=args.runs,
        seed=args.seed,
        angle_noise_deg=args.angle_noise,
        depth_noise=args.depth_noise,
        params=params,
        max_steps=args.max_steps,
        odometry=odometry,
    )

    def progress(spacing: float) -> None:
        state = "done" if args.jobs > 1 else "..."
        print(f"spacing: {spacing:g} BU {state}", file=sys.stderr, flush=True)

    result = run_spacing(config, jobs=args.jobs, progress=progress)
    out = Path(args.out)

    def write() -> None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "spacing.json").write_text(
            json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8"
        )
        sp = list(result.activities)
        fig, _ = plot_grid_activities([result.activities[s] for s in sp], sp)
        try:
            fig.savefig(out / "spacing.png", dpi=110)
        finally:
            plt.close(fig)

    write_or_keep("spacing", write, result.to_json, str(out))

    def f(v, fmt=".3f"):
        return "-" if v is None else format(v, fmt)

    print(
        f"{'spacing':>7} {'mean BU':>8} {'max BU':>7} {'cells':>6} {'closed':>6} "
        f"{'noise BU':>8} {'noise(bary) BU':>14}"
    )
    for p in result.points:
        print(
            f"{p.spacing:>7g} {f(p.mean_error_bu):>8} {f(p.max_error_bu):>7} "
            f"{f(p.place_cells, '.1f'):>6} {f(p.loop_closure_rate, '.0%'):>6} "
            f"{p.probe.noise_sensitivity_bu:>8.4f} {p.probe.barycenter_noise_sensitivity_bu:>14.4f}"
        )
    print(f"wrote {out / 'spacing.json'} and {out / 'spacing.png'}")
    return 0
