"""``predinav track SCENARIO --motion ratinabox|sargolini``: the model tracked under animal motion.

The agent follows RatInABox's random-foraging model or the real rat of Sargolini et al. (2006)
(shipped with RatInABox, an optional extra), scaled to the scenario; the Navigator sees only the
contexts; the tracking error is the global estimate against the true poses.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from predinav.commands import _args
from predinav.commands._args import add_noise_args


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``track`` command."""
    p = subparsers.add_parser(
        "track",
        help="track the model while the agent moves like a rat (RatInABox)",
        description="Drive the agent with RatInABox's random-foraging model (--motion ratinabox) "
        "or replay the real rat trajectory RatInABox ships (--motion sargolini: Sargolini et "
        "al. 2006, a 1 m box scaled onto the scenario), and report the tracking error of the "
        "model's global estimate against ground truth. Needs: pip install 'predinav[ratinabox]'.",
    )
    p.add_argument("scenario", help="a bundled scenario name (arena) or a .toml path")
    p.add_argument("--motion", choices=("ratinabox", "sargolini"), default="sargolini")
    p.add_argument(
        "--steps", type=_args.count, default=None, help="simulation steps (default: the whole path)"
    )
    _args.add_seed_arg(p, "perception noise and foraging seed")
    p.add_argument(
        "--start",
        type=_args.non_negative,
        default=0.0,
        metavar="SECONDS",
        help="start this far into the Sargolini recording (default 0)",
    )
    p.add_argument(
        "--inset",
        type=_args.non_negative,
        default=0.0,
        metavar="BU",
        help="keep the rat's box this far inside the arena's walls (default 0: its walls are "
        "the arena's)",
    )
    add_noise_args(p)
    p.add_argument(
        "--margin",
        type=_args.non_negative,
        default=None,
        metavar="BU",
        help="clearance kept beyond the agent's radius when the path is made free",
    )
    p.add_argument(
        "--map", metavar="FILE", help="load this map and keep adding to it (or create it)"
    )
    p.add_argument("--out", metavar="DIR", help="write track.json, TUM files and track.png here")
    _args.add_model_args(p)
    _args.add_odometry_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from predinav.motion import FollowerParams, TrackConfig, track_motion

    odometry, blind = _args.odometry_config(args)
    params = _args.model_params(args)  # a bad --set fails here, before any work
    if blind is not None and args.steps is not None and blind.start >= args.steps:
        from predinav.errors import PredinavError

        raise PredinavError(f"--blind-from {blind.start}: the run has {args.steps} steps")
    follower = FollowerParams()
    if args.margin is not None:
        follower = replace(follower, margin=args.margin)
    config = TrackConfig(
        angle_noise_deg=args.angle_noise,
        depth_noise=args.depth_noise,
        follower=follower,
        start_s=args.start,
        inset_bu=args.inset,
        odometry=odometry,
        blind=blind,
    )
    if args.out:
        from predinav.commands._output import prepare_out_dir

        prepare_out_dir(args.out)
    navigator = writer = None
    if args.map:
        from predinav.store import open_or_create_map

        # the run must start where the map was begun (same --motion and --start, and for
        # ratinabox the same --seed): the navigator resumes at the first place cell
        # a new map is made with the model the flags ask for; an existing one keeps its own
        new = not os.path.lexists(args.map)
        navigator, writer = open_or_create_map(
            args.map, params if new else None, resume="origin"
        )
        try:
            _args.switch_model(navigator, args)
        except BaseException:
            writer.close()  # a flag the map cannot take: the map is left as it was
            raise
    progress = _progress(args.steps)

    def on_step(nav, est):
        if writer is not None:
            writer.after_step(nav, est)
        progress(est.step + 1)

    try:
        result = track_motion(
            args.scenario,
            args.motion,
            args.steps,
            args.seed,
            config=config,
            navigator=navigator,
            on_step=on_step,
            params=None if navigator is not None else params,
        )
    finally:
        if writer is not None:
            writer.close(navigator)
    summary = result.summary()
    summary["config"] = {
        "angle_noise_deg": config.angle_noise_deg,
        "depth_noise": config.depth_noise,
        "margin_bu": config.follower.margin,
        "start_s": config.start_s,
        "inset_bu": config.inset_bu,
    }
    if odometry is not None:
        summary["config"]["odometry"] = odometry.to_dict()
    if blind is not None:
        summary["config"]["blind"] = blind.to_dict()
    summary["config"]["model"] = (navigator.params if navigator is not None else params).to_dict()
    print(
        f"{summary['scenario']}: {summary['steps']} steps, {summary['rat_seconds']:.1f} s of rat "
        f"motion, {summary['path_length_bu']:.1f} BU travelled, {summary['place_cells']} place "
        f"cells, {summary['recognitions']} recognitions ({summary['wrong_recognitions']} wrong)"
    )
    print(
        f"tracking error: mean {summary['mean_error_bu']} BU, RMSE {summary['rmse_bu']} BU, "
        f"max {summary['max_error_bu']} BU, final {summary['final_error_bu']} BU, "
        f"heading {summary['mean_heading_error_deg']} deg mean"
    )
    if odometry is not None:
        print(
            f"odometry alone (dead reckoning): mean {summary['odometry_mean_error_bu']} BU, max "
            f"{summary['odometry_max_error_bu']} BU; {summary['dead_reckoned_steps']} steps "
            "dead-reckoned by the model"
        )
    if summary["global_estimate_pct"] < 100.0:
        print(
            f"global estimate on {summary['global_estimate_steps']} of {summary['steps']} steps "
            f"({summary['global_estimate_pct']} %) only: the errors are over those; the model "
            "tracked the rest in place cells not connected to the first one (lost)"
        )
    if args.out:
        from predinav.commands._output import write_or_keep

        paths = write_or_keep(
            "track",
            lambda: write_outputs(result, summary, Path(args.out), args.scenario),
            lambda: summary,
            args.out,
        )
        for path in paths:
            print(f"wrote {path}")
    return 0


def write_outputs(result, summary: dict, out: Path, scenario_spec: str) -> list[Path]:
    """track.json, gt.tum / est.tum (t = step index in s) and track.png."""
    import matplotlib.pyplot as plt
    import numpy as np

    from predinav.evaluation.trajectory import Trajectory, write_tum
    from predinav.experiments.common import resolve_scenario
    from predinav.plotting.drift import plot_drift

    out.mkdir(parents=True, exist_ok=True)
    rec = result.record
    paths = [out / "track.json"]
    paths[0].write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    t = np.arange(rec.steps, dtype=float)
    ok = np.all(np.isfinite(rec.global_estimate), axis=1)
    head = f"predinav track: {rec.scenario}, seed {rec.seed}"
    paths.append(write_tum(out / "gt.tum", Trajectory(t, rec.ground_truth), head + ", truth"))
    paths.append(
        write_tum(out / "est.tum", Trajectory(t[ok], rec.global_estimate[ok]), head + ", estimate")
    )
    world = resolve_scenario(scenario_spec).world
    fig, _ = plot_drift(rec, world)
    fig.savefig(out / "track.png", dpi=110)
    plt.close(fig)
    paths.append(out / "track.png")
    return paths


def _progress(total: int | None):
    def report(step: int) -> None:
        if step % 2000 == 0:
            tail = f"/{total}" if total else ""
            print(f"track: step {step}{tail}", file=sys.stderr, flush=True)

    return report
