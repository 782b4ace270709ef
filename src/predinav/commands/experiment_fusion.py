"""``predinav experiment fusion``: vision alone, odometry alone and both, side by side.

Hooked into ``predinav experiment`` by ``add_fusion_experiment(sub)``. Writes fusion.json
(parameters, runs, a summary per mode with the drift experiment's keys) and fusion.png (the
three paths over the map and the error over time of the most typical run), and prints a table.
"""

from __future__ import annotations

import argparse
import sys

from predinav.commands import _args
from predinav.commands._args import add_noise_args


def add_fusion_experiment(sub: argparse._SubParsersAction) -> None:
    """Add ``fusion`` to ``predinav experiment``'s sub-commands."""
    text = "self-motion fused with vision: vision only, odometry only and fused, side by side"
    p = sub.add_parser(
        "fusion",
        help=text,
        description=f"{text.capitalize()}. Each run explores the route three ways on one seed "
        "(the same views; the odometry draws from a stream of its own): the model on the "
        "views, the odometry's dead reckoning from the true start, and the model given both. "
        "With --blind-from/--blind-steps the views of that stretch reach the models empty, and "
        "a third model run, vision only without the stretch, is the level to recover to. "
        "Writes fusion.json and fusion.png.",
    )
    p.add_argument(
        "--scenario",
        default="loop",
        help="bundled name, path to a .toml, or NAME:VARIANT (default: loop; ignored with --kind)",
    )
    p.add_argument(
        "--runs", type=_args.count, default=5, help="runs on --scenario, one per seed (default 5)"
    )
    p.add_argument(
        "--kind",
        default=None,
        metavar="KIND",
        help="run in generated worlds instead: rooms, maze, arena, campus, or all (rooms, maze "
        "and arena), one run per world as in 'experiment generalise' (default: --scenario)",
    )
    _args.add_world_args(p, "with --kind: ")
    p.add_argument(
        "--seed",
        type=_args.seed,
        default=0,
        help="first seed (or world seed); run k uses seed + k (default 0)",
    )
    add_noise_args(p)
    _args.add_model_args(p)
    _args.add_odometry_args(p, default="wheel")
    _args.add_run_args(p, "folder for fusion.json and fusion.png (default predinav-out)")
    p.set_defaults(func=run_fusion_command)


def fusion_config(args: argparse.Namespace):
    """The FusionConfig the flags ask for, checked before any run (the blind span against the
    route of the scenario, or of every generated world)."""
    from predinav.experiments.fusion import FusionConfig

    kinds = () if args.kind is None else _args.generated_kinds(args.kind)
    odometry, blind = _args.odometry_config(args)
    config = FusionConfig(
        scenario=args.scenario,
        runs=args.runs,
        seed=args.seed,
        angle_noise_deg=args.angle_noise,
        depth_noise=args.depth_noise,
        params=_args.model_params(args),
        kinds=kinds,
        worlds=args.worlds,
        size=None if args.size is None else (args.size[0], args.size[1]),
        max_steps=args.max_steps,
        odometry=odometry,
        blind=blind,
    )
    names = list(dict.fromkeys(name for name, _ in config.units()))  # each world once
    _args.check_blind_within_worlds(blind, names, args.max_steps)
    return config


def run_fusion_command(args: argparse.Namespace) -> int:
    from predinav.commands._output import prepare_out_dir, write_or_keep
    from predinav.experiments.fusion import run_fusion

    config = fusion_config(args)  # every flag checked before the folder is made
    prepare_out_dir(args.out)
    total = len(config.units())
    count = [0]

    def progress(run) -> None:
        count[0] += 1
        errs = ", ".join(
            f"{m} {r.mean_error_bu:.3f}/{r.max_error_bu:.3f}" for m, r in run.modes.items()
        )
        print(
            f"fusion: {count[0]}/{total} {run.scenario} seed {run.seed}: mean/max BU {errs}",
            file=sys.stderr,
            flush=True,
        )

    result = run_fusion(config, jobs=args.jobs, progress=progress)
    paths = write_or_keep(
        "fusion", lambda: write_fusion_outputs(result, args.out), result.to_json, str(args.out)
    )
    print_fusion_table(result)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def write_fusion_outputs(result, out_dir) -> list:
    """fusion.json and fusion.png (the run whose fused mean error is the median); the paths."""
    import json
    from pathlib import Path

    import matplotlib.pyplot as plt
    import numpy as np

    from predinav.plotting.fusion import plot_fusion
    from predinav.sim import load_scenario

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "fusion.json"
    path.write_text(json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8")
    order = np.argsort([r.modes["fused"].mean_error_bu for r in result.runs])
    typical = result.runs[int(order[len(order) // 2])]
    fig, _ = plot_fusion(typical, load_scenario(typical.scenario).world)
    try:
        fig.savefig(out / "fusion.png", dpi=110)
    finally:
        plt.close(fig)
    return [path, out / "fusion.png"]


def print_fusion_table(result, file=None) -> None:
    """Per run and mode the mean and max error; the summary per mode; whether fused wins."""
    from predinav.experiments.fusion import MODES

    file = file if file is not None else sys.stdout

    def f(v, fmt=".3f"):
        return "-" if v is None else format(v, fmt)

    blind = result.config.blind
    head = f"{'run':<26} " + " ".join(f"{m + ' mean/max':>17}" for m in MODES)
    if blind is not None:
        head += f" {'odo drift':>9} " + " ".join(f"{m[:3] + ' end/rec':>13}" for m in MODES)
    print(head, file=file)
    for r in result.runs:
        line = f"{r.scenario[:20] + ' ' + str(r.seed):<26} " + " ".join(
            f"{r.modes[m].mean_error_bu:>8.3f}/{r.modes[m].max_error_bu:<8.3f}" for m in MODES
        )
        if blind is not None:
            b = r.blind
            line += f" {f(b['odometry_drift_bu']):>9} " + " ".join(
                f"{f(b[m]['error_at_end_bu'], '.2f'):>6}/{f(b[m]['steps_to_recover'], 'd'):<6}"
                for m in MODES
            )
        print(line, file=file)
    s = result.summary
    stat = result.statistic
    key_mean, key_max = (
        ("median_mean_error_bu", "median_max_error_bu")
        if stat == "median"
        else ("mean_error_bu", "max_error_bu")
    )
    what = "median over worlds" if stat == "median" else "mean over runs, max of maxima"
    print(f"summary ({what}):", file=file)
    for m in MODES:
        line = f"  {m:<9} mean {s[m][key_mean]:.3f} BU, max {s[m][key_max]:.3f} BU"
        if blind is not None:
            line += (
                f", error at the blind stretch's end (median) "
                f"{f(s[m]['error_at_blind_end_bu']['median'])} BU, recovered "
                f"{s[m]['recovered']}/{len(result.runs)}"
            )
            if m != "odometry":
                line += (
                    f", a known place recognised {s[m]['relocked']}/{len(result.runs)} (median "
                    f"{f(s[m]['steps_to_relock']['median'], '.0f')} views after the stretch)"
                )
        print(line, file=file)
    wins = result.fused_beats_both()
    print(
        f"fused beats both: mean {'yes' if wins['mean_error_bu'] else 'no'}, max "
        f"{'yes' if wins['max_error_bu'] else 'no'}"
        + (
            f"; fused within the odometry's drift over the blind stretch "
            f"{wins['fused_within_odometry_drift']}, recovered within 100 steps "
            f"{wins['fused_recovered_within_100_steps']}"
            if blind is not None
            else ""
        ),
        file=file,
    )
    if result.config.odometry.kind == "imu":
        print(
            "odometry only with --odometry imu: a gyro measures no translation, so its dead "
            "reckoning turns in place at the start",
            file=file,
        )
