"""``predinav experiment generalise``: the drift experiment in many generated worlds.

Hooked into ``predinav experiment`` by ``add_generalise_experiment(sub)``. Writes
generalise.json (parameters, runs, summary) and generalise.png, and prints a short table.
"""

from __future__ import annotations

import argparse
import sys

from predinav.commands import _args
from predinav.commands._args import add_noise_args


def add_generalise_experiment(sub: argparse._SubParsersAction) -> None:
    """Add ``generalise`` to ``predinav experiment``'s sub-commands."""
    text = "the drift experiment once in each of many generated worlds, default parameters"
    p = sub.add_parser(
        "generalise",
        help=text,
        description=f"Run {text}: worlds of KIND with seeds SEED .. SEED + WORLDS - 1 "
        "(predinav scenarios generate), each explored once along its planned route; writes "
        "generalise.json and generalise.png (the worlds, worst first, and the error "
        "distribution).",
    )
    p.add_argument(
        "--kind",
        default="rooms",
        metavar="KIND",
        help="rooms, maze, arena, campus, or all (rooms, maze and arena; default rooms)",
    )
    _args.add_world_args(p)
    p.add_argument("--seed", type=_args.seed, default=0, help="first world seed (default 0)")
    add_noise_args(p)
    _args.add_model_args(p)
    _args.add_run_args(p, "folder for the JSON and the figure (default predinav-out)")
    _args.add_odometry_args(p)
    p.set_defaults(func=run_generalise_command)


def run_generalise_command(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import matplotlib.pyplot as plt

    from predinav.errors import PredinavError
    from predinav.experiments.generalise import GeneraliseConfig, run_generalise
    from predinav.plotting.generalise import plot_generalise

    kinds = _args.generated_kinds(args.kind)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise PredinavError(f"--out {out}: is a file, not a folder")
    odometry, blind = _args.odometry_config(args)
    config = GeneraliseConfig(
        kinds=kinds,
        worlds=args.worlds,
        seed=args.seed,
        size=None if args.size is None else (args.size[0], args.size[1]),
        angle_noise_deg=args.angle_noise,
        depth_noise=args.depth_noise,
        max_steps=args.max_steps,
        params=_args.model_params(args),
        odometry=odometry,
        blind=blind,
    )
    names = [config.scenario_name(k, w) for k, w in config.worlds_to_run()]
    _args.check_blind_within_worlds(blind, names, args.max_steps)
    total = len(names)
    count = [0]

    def progress(run) -> None:
        count[0] += 1
        print(
            f"generalise: {count[0]}/{total} {run.kind} {run.world_seed}: mean "
            f"{run.mean_error_bu:.3f} BU, max {run.max_error_bu:.3f} BU, {run.steps} steps, "
            f"{run.seconds:.0f} s"
            + (
                f" (global estimate on {run.global_estimate_pct:.1f} % of the steps only)"
                if run.global_estimate_pct < 100.0
                else ""
            ),
            file=sys.stderr,
            flush=True,
        )

    result = run_generalise(config, jobs=args.jobs, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    (out / "generalise.json").write_text(
        json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8"
    )
    fig, _ = plot_generalise(result)
    fig.savefig(out / "generalise.png", dpi=100)
    plt.close(fig)
    print_generalise_table(result)
    print(f"wrote {out / 'generalise.json'} and {out / 'generalise.png'}")
    return 0


def print_generalise_table(result, file=None) -> None:
    """One line per kind (and one for all when there are several): median / p90 / max of the
    mean and maximum errors, wrong closures, lost runs, seconds."""
    from predinav.experiments.generalise import summarise

    file = file if file is not None else sys.stdout
    print(
        f"{'kind':<7} {'worlds':>6} {'mean err med/p90/max BU':>24} "
        f"{'max err med/p90/max BU':>24} {'wrong':>5} {'lost':>4} {'seconds':>8}",
        file=file,
    )
    groups = [(k, [r for r in result.runs if r.kind == k]) for k in result.config.kinds]
    if len(groups) > 1:
        groups.append(("all", result.runs))
    for name, runs in groups:
        s = summarise(runs)
        m, x = s["mean_error_bu"], s["max_error_bu"]
        print(
            f"{name:<7} {len(runs):>6} "
            f"{m['median']:>8.2f}{m['p90']:>8.2f}{m['max']:>8.2f} "
            f"{x['median']:>8.2f}{x['p90']:>8.2f}{x['max']:>8.2f} "
            f"{s['wrong_closures']:>5} {s['lost']:>4} {sum(r.seconds for r in runs):>8.0f}",
            file=file,
        )
