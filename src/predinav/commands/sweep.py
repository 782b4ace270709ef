"""``predinav sweep SPEC.toml --out RESULTS.csv``, ``predinav sweep plot`` and ``sweep bench``.

A sweep runs every point of a spec on Dask (a LocalCluster of ``--workers`` processes, or the
cluster at ``--scheduler``) and appends one CSV row per run; running the same command again runs
only the missing points. ``plot`` draws a figure against a parameter; ``bench`` measures the
throughput on 1 and on N workers.
"""

from __future__ import annotations

import argparse
import sys

from predinav.commands import _args
from predinav.errors import PredinavError


class _SubcommandsWithDefault(argparse._SubParsersAction):
    """Sub-commands of which the first, ``run``, may be left out: ``predinav sweep SPEC`` is
    ``predinav sweep run SPEC``."""

    def __call__(self, parser, namespace, values, option_string=None):
        if values and values[0] not in self._name_parser_map:
            values = ["run", *values]
        super().__call__(parser, namespace, values, option_string)


class _AnyName(dict):
    """The choices of ``_SubcommandsWithDefault``: any first word is accepted (a spec path)."""

    def __contains__(self, key: object) -> bool:
        return True


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` command and its ``plot`` and ``bench`` sub-commands."""
    p = subparsers.add_parser(
        "sweep",
        help="run a parameter sweep on Dask (SPEC.toml), plot or benchmark one",
        description="predinav sweep SPEC.toml --out RESULTS.csv [--workers N | --scheduler "
        "ADDRESS]: run every point of the spec, one CSV row per run; again: only the missing "
        "points. predinav sweep plot RESULTS.csv --x PARAM --y FIGURE: the figure. predinav "
        "sweep bench SPEC.toml: throughput on 1 and 2 workers. Needs pip install "
        '"predinav[sweep]".',
    )
    sub = p.add_subparsers(
        dest="sweep_action",
        metavar="{SPEC.toml | run SPEC.toml | plot RESULTS.csv | bench SPEC.toml}",
        action=_SubcommandsWithDefault,
        required=True,
    )
    r = sub.add_parser(
        "run",
        help="run a sweep (the default: 'predinav sweep SPEC.toml ...')",
        description="Run every point of SPEC not yet in RESULTS, one CSV row per run, appended "
        "as each run finishes.",
    )
    r.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (see the README)")
    r.add_argument(
        "--out",
        default=None,
        metavar="RESULTS.csv",
        help="the results table: created, or resumed if it exists (needed unless --check)",
    )
    where = r.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_args.jobs,
        default=None,
        metavar="N",
        help="worker processes of a local Dask cluster (default: the CPUs)",
    )
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="an existing Dask scheduler, e.g. tcp://HOST:8786",
    )
    r.add_argument(
        "--retry-failed",
        action="store_true",
        help="run the points recorded as failed again (their rows are replaced)",
    )
    r.add_argument(
        "--check", action="store_true", help="check the spec and print its points, run nothing"
    )
    r.set_defaults(func=run_command)

    pl = sub.add_parser(
        "plot",
        help="a figure against a parameter: mean and spread over the seeds, or a heat map",
        description="Plot FIGURE against PARAM over the finished runs of RESULTS: the mean and "
        "one standard deviation over the seeds (and scenarios), one line per value of --hue; "
        "with --heatmap, the mean over PARAM and the --hue parameter.",
    )
    pl.add_argument("results", metavar="RESULTS.csv")
    pl.add_argument("--x", required=True, metavar="PARAM", help="a parameter column")
    pl.add_argument(
        "--y",
        required=True,
        metavar="FIGURE[,FIGURE]",
        help="a figure column; several, comma-separated, side by side",
    )
    pl.add_argument("--hue", default=None, metavar="PARAM", help="a second parameter")
    pl.add_argument("--heatmap", action="store_true", help="a heat map over --x and --hue")
    pl.add_argument("--log-y", action="store_true", help="a logarithmic y axis")
    pl.add_argument("--out", default="sweep.png", metavar="PNG", help="default sweep.png")
    pl.set_defaults(func=plot_command)

    b = sub.add_parser(
        "bench",
        help="throughput of a sweep on 1 and on N workers",
        description="Run the whole spec once per worker count, each on a fresh LocalCluster "
        "whose workers are warmed up first, into fresh tables in --out; print the runs per "
        "minute, the speed-up, whether the figures agree, and the load average.",
    )
    b.add_argument("spec", metavar="SPEC.toml")
    b.add_argument(
        "--workers",
        default="1,2",
        metavar="N,M",
        help="worker counts, comma-separated (default 1,2)",
    )
    b.add_argument(
        "--out",
        default="predinav-out/sweep-bench",
        metavar="DIR",
        help="folder for the tables (default predinav-out/sweep-bench)",
    )
    b.add_argument("--repeat", type=_args.count, default=1, metavar="R",
                   help="rounds, the worker counts alternating; the best of each is compared "
                   "(default 1)")  # fmt: skip
    b.add_argument("--json", default=None, metavar="FILE", help="write the figures as JSON")
    b.set_defaults(func=bench_command)
    sub.choices = _AnyName(sub.choices)


def run_command(args: argparse.Namespace) -> int:
    import os

    from predinav.parallel import DaskExecutor
    from predinav.sweep import load_spec, run_sweep

    spec = load_spec(args.spec)
    points = spec.points()
    what = spec.experiment + (f" --motion {'|'.join(spec.motions)}" if spec.motions else "")
    if args.check:
        motions = len(spec.motions) or 1
        grid = len(points) // (len(spec.scenarios) * motions * len(spec.seeds))
        by_motion = f"{motions} motions x " if motions > 1 else ""
        print(
            f"{args.spec}: {len(points)} runs of {what} ({len(spec.scenarios)} "
            f"scenarios x {by_motion}{grid} grid points x {len(spec.seeds)} seeds); parameters: "
            + (", ".join(p for p in spec.parameters if p != "motion") or "the defaults")
        )
        return 0
    if args.out is None:
        raise PredinavError("predinav sweep needs --out RESULTS.csv (the results table)")
    if args.workers is not None and args.workers < 1:
        raise PredinavError(f"--workers must be >= 1, got {args.workers}")
    workers = args.workers or os.cpu_count() or 1
    where = args.scheduler or f"a local cluster of {workers} workers"
    print(f"sweep: {len(points)} runs of {what} on {where}", file=sys.stderr)
    with DaskExecutor(
        workers=None if args.scheduler else workers, scheduler=args.scheduler,
        retries=spec.retries,
    ) as executor:  # fmt: skip
        report = run_sweep(spec, args.out, executor, retry_failed=args.retry_failed)
    print(report.text())
    print(f"wrote {args.out}")
    return 0 if report.failed == 0 else 1


def plot_command(args: argparse.Namespace) -> int:
    import matplotlib.pyplot as plt

    from predinav.plotting.sweep import plot_sweep, plot_sweep_heatmap
    from predinav.sweep.results import read_results, summarise

    if args.heatmap and args.hue is None:
        raise PredinavError("--heatmap needs --hue: the second parameter")
    results = read_results(args.results)
    names = [y.strip() for y in args.y.split(",") if y.strip()]
    summaries = [summarise(results, args.x, y, args.hue) for y in names]
    if args.heatmap:
        size = (1.2 + 1.1 * len(summaries[0].x_values), 1.4 + 0.6 * len(summaries[0].hue_values))
    else:
        size = (7.0, 4.5)
    fig, axes = plt.subplots(
        1, len(summaries), figsize=(size[0] * len(summaries), size[1]), squeeze=False
    )
    for summary, ax in zip(summaries, axes[0], strict=True):
        if args.heatmap:
            plot_sweep_heatmap(summary, ax=ax)
        else:
            plot_sweep(summary, log_y=args.log_y, ax=ax)
    fig.savefig(args.out, dpi=120)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0


def bench_command(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from predinav.sweep import load_spec
    from predinav.sweep.bench import measure_throughput

    try:
        workers = tuple(int(v) for v in args.workers.split(",") if v.strip())
    except ValueError:
        raise PredinavError(
            f"--workers must be comma-separated integers, got {args.workers!r}"
        ) from None
    if not workers or min(workers) < 1:
        raise PredinavError(f"--workers must be integers >= 1, got {args.workers!r}")
    if args.repeat < 1:
        raise PredinavError(f"--repeat must be >= 1, got {args.repeat}")
    spec = load_spec(args.spec)
    result = measure_throughput(spec, args.out, workers, repeat=args.repeat)
    print(result.text())
    if args.json:
        data = {
            "spec": result.spec,
            "points": result.runs[0].report.points,
            "repeat": args.repeat,
            "cpus": result.cpus,
            "load_average_before": list(result.load_before),
            "load_average_after": list(result.load_after),
            "identical_figures": result.identical,
            "speedup_best": result.speedup,
            "workers": [
                {"workers": b.workers, "wall_s": b.report.wall_s,
                 "runs_per_minute": b.report.runs_per_minute, "run_s": b.report.run_s,
                 "cpu_s": b.report.cpu_s,
                 "startup_s": b.startup_s, "failed": b.report.failed}
                for b in result.runs
            ],
        }  # fmt: skip
        Path(args.json).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    return 0
