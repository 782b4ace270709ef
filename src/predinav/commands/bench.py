"""``predinav bench [--quick] [--json FILE]``: the performance figures, in one run."""

from __future__ import annotations

import argparse
import sys

from predinav.commands import _args


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bench`` command."""
    p = subparsers.add_parser(
        "bench",
        help="measure the kernels, the step rate, place recognition and memory side by side",
        description="Measure, in one process: the reference and the fast grid search (360 x 121 "
        "on contexts of 'loop'), the model's other compiled paths beside their plain references "
        "(Eq. 4 over 360 headings, the recognition gate's shortest paths over 1,000 place cells, "
        "a range scan's cue detection), the full step over 2,000 exploration steps, place "
        "recognition "
        "for 100, 1,000 and 10,000 stored place cells (query time, recall@1 against the "
        "exhaustive search), memory per place cell, Numba's on-disk cache, and, beside the step "
        "rate, RatInABox's Agent.update() rate (the ratio of the two compares machines whose "
        "absolute speeds differ). Prints a table; --json writes every figure.",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer repetitions, steps and queries (a CI-sized run; every key is still filled)",
    )
    p.add_argument(
        "--json",
        metavar="FILE",
        type=_args.out_file(),
        default=None,
        help="write the results as JSON here",
    )
    _args.add_seed_arg(p, "seed of worlds, poses and noise")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from predinav.bench import BenchConfig, format_table, run_bench, write_json

    cfg = BenchConfig.quick() if args.quick else BenchConfig()
    cfg = replace(cfg, seed=args.seed)
    result = run_bench(cfg, progress=lambda msg: print(f"bench: {msg}", file=sys.stderr))
    print(format_table(result))
    if args.json:
        write_json(result, args.json)
        print(f"wrote {args.json}", file=sys.stderr)
    return 0
