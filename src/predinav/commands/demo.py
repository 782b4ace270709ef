"""``predinav demo``: the quick start. The drift experiment on ``loop``, one run, with figures."""

from __future__ import annotations

import argparse

from predinav.commands import _args


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` command."""
    p = subparsers.add_parser(
        "demo",
        help="map the 'loop' scenario once and show how well the model tracks itself",
        description="Explore the route of the 'loop' scenario (Sec. 5.3 of the paper, one run), "
        "print the errors against ground truth, and write Fig. 10 (drift.png) and Fig. 11 "
        "(graph.png) with drift.json and the TUM trajectories.",
    )
    p.add_argument(
        "--out",
        default="predinav-out",
        metavar="DIR",
        help="folder for the figures and files (default ./predinav-out)",
    )
    _args.add_seed_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys
    import time
    from pathlib import Path

    from predinav.commands._output import prepare_out_dir
    from predinav.commands.experiment import print_drift_table, save_drift_outputs
    from predinav.experiments.common import resolve_scenario
    from predinav.experiments.drift import DriftConfig, run_drift

    prepare_out_dir(args.out)
    scenario = resolve_scenario("loop")
    config = DriftConfig(scenario="loop", runs=1, seed=args.seed)
    print(f"predinav demo: exploring '{scenario.label}' ({scenario.description})", flush=True)
    t0 = time.perf_counter()

    def progress(seed: int, step: int) -> None:
        if step % 250 == 0:
            print(f"  step {step} ...", file=sys.stderr, flush=True)

    result = run_drift(config, progress=progress)
    paths = save_drift_outputs(result, args.out, scenario)
    print_drift_table(result)
    out = Path(args.out).resolve()
    print(
        f"done in {time.perf_counter() - t0:.0f} s. Figures: {out / 'drift.png'} (Fig. 10), "
        f"{out / 'graph.png'} (Fig. 11); numbers in {out / 'drift.json'}; "
        f"trajectories (TUM) beside them."
    )
    return 0 if paths else 1
