"""``predinav dataset killian``: the model on the MIT Killian Court laser log."""

from __future__ import annotations

import argparse
import sys
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from predinav.experiments.killian import KillianResult

from predinav.commands import _args


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``dataset`` command."""
    p = subparsers.add_parser(
        "dataset",
        help="run the model on a real sensor log (killian: MIT Killian Court, 2002)",
        description="Run the navigation model on a real laser log from the scans alone (no "
        "odometry) and score it against the reference (the least-squares optimum of the log's "
        "own pose graph) next to the log's odometry. With --odometry, a second run also feeds "
        "the log's odometry to the model as its self-motion (the prediction, corrected by each "
        "scan): the 'fused' row, section and trajectory. Writes est.tum, ref.tum, "
        "odometry.tum, killian.json and killian.png (and est-fused.tum).",
    )
    p.add_argument("name", choices=["killian"], help="the dataset (killian needs rtb-data)")
    p.add_argument("--out", metavar="DIR", default="predinav-out/killian",
                   help="output folder (default: predinav-out/killian)")
    p.add_argument("--scans", type=_args.int_range(2, _args.MAX_STEPS, "a number of scans"),
                   default=None, metavar="N",
                   help="use the first N scans only (default: all 3,873)")
    p.add_argument("--spacing", type=_args.float_range(0.0, 100.0, low_open=True,
                                                       what="a spacing in metres"),
                   default=None, metavar="M",
                   help="grid spacing in metres (default: that of building_params)")
    p.add_argument("--detector", choices=["perception", "segments"], default=None,
                   help="cue detector for the matched and stored contexts (default: "
                   "segments; perception is the simulator's)")
    p.add_argument("--cache-dir", metavar="DIR", default=None,
                   help="where the reference trajectory is cached (default: the user cache)")
    p.add_argument("--odometry", action="store_true",
                   help="also run the model with the log's odometry edges as its self-motion "
                   "(deviations from each edge's information matrix) and report it as 'fused' "
                   "beside the scans-only model; takes about twice as long")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    _args.add_model_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from predinav.commands._output import prepare_out_dir, write_or_keep
    from predinav.experiments.killian import KillianConfig, building_params
    from predinav.experiments.killian import run as run_killian
    from predinav.sensors.killian import load_killian

    config = KillianConfig(scans=args.scans, cache_dir=args.cache_dir, odometry=args.odometry)
    if args.spacing is not None:
        config = replace(config, params=building_params(args.spacing))
    config = replace(config, params=_args.model_params(args, config.params))
    prepare_out_dir(args.out)
    if args.detector is not None:
        store = None if config.store is None else replace(config.store, detector=args.detector)
        config = replace(config, scan=replace(config.scan, detector=args.detector), store=store)
    print("loading the Killian Court log (the reference is computed once, then cached) ...",
          file=sys.stderr)
    log = load_killian(scans=args.scans, cache_dir=args.cache_dir)

    scans = len(log)

    def progress(k: int, n: int) -> None:
        if n > scans:  # two runs: scans only, then fused
            name, k = ("scans only", k) if k <= scans else ("fused", k - scans)
            if k == scans or k % 100 == 0:
                print(f"\r  {name}: scan {k}/{scans}", end="\n" if k == scans else "",
                      file=sys.stderr, flush=True)
        elif k == n or k % 100 == 0:
            print(f"\r  scan {k}/{n}", end="\n" if k == n else "", file=sys.stderr, flush=True)

    result = run_killian(config, log=log, progress=None if args.quiet else progress)
    files = write_or_keep("killian", lambda: write_outputs(result, args.out), result.summary,
                          args.out)
    s = result.summary()
    print(f"{s['scans']} scans, {s['place_cells']} place cells, {s['seconds']:.1f} s "
          f"(real time x {s['realtime_factor']:.0f})")
    if "fused" in s:
        f = s["fused_run"]
        print(f"fused: {f['place_cells']} place cells, {f['seconds']:.1f} s (real time x "
              f"{f['realtime_factor']:.0f}), {f['dead_reckoned_scans']} scans dead-reckoned")
        mn = f.get("measured_noise")
        if mn is not None:
            view, odo = mn["view"], mn["motion"]
            print(f"fused: measured over declared variance: the scans' match x {view[0]:.3g} "
                  f"(position), x {view[2]:.3g} (heading); the odometry x {odo[0]:.3g}, "
                  f"x {odo[2]:.3g} (1: kept as declared)")
    rows = [("model", s["model"])]
    if "fused" in s:
        rows.append(("fused", s["fused"]))
    rows.append(("odometry", s["odometry"]))
    print(f"{'':10s} {'RPE %/10 m':>11s} {'RPE deg/m':>10s} {'ATE m':>8s}")
    for name, e in rows:
        print(f"{name:10s} {_fmt(e['rpe_trans_pct'], '11.2f')} "
              f"{_fmt(e['rpe_rot_deg_per_m'], '10.3f')} {_fmt(e['ate_rmse_m'], '8.2f')}")
    for name, e in rows:
        if "loop_closures" not in e:
            continue
        lc = e["loop_closures"]
        precision = "n/a" if lc["precision"] is None else f"{lc['precision']:.3f}"
        label = "loop closures" if name == "model" else f"loop closures ({name})"
        print(f"{label}: {lc['found']} found, {lc['true_positive']} true, precision "
              f"{precision}, recall {lc['recall']:.3f}")
    print(f"wrote {', '.join(str(p) for p in files.values())}")
    return 0


def _fmt(value: float | None, spec: str) -> str:
    """A figure of the table, or n/a (too few scans estimated to compute it)."""
    width = int(spec.split(".")[0])
    return "n/a".rjust(width) if value is None else format(value, spec)


def write_outputs(result: KillianResult, out: str | PathLike[str]) -> dict[str, Path]:
    """The experiment's files (the trajectories and killian.json) and the figure, killian.png."""
    import matplotlib.pyplot as plt

    from predinav.experiments.killian import write_outputs as write_data
    from predinav.plotting.killian import plot_killian

    files = write_data(result, out)
    fig, _ = plot_killian(result)
    files["figure"] = Path(out) / "killian.png"
    fig.savefig(files["figure"], dpi=150)
    plt.close(fig)
    return files
