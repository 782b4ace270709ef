"""``predinav render SCENARIO``: draw the paper's Figure 8 for one pose."""

from __future__ import annotations

import argparse
import math

from predinav.commands import _args


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``render`` command."""
    p = subparsers.add_parser(
        "render",
        help="draw Figure 8 (top view, polar view, context) for a pose of a scenario",
        description="Draw the paper's Figure 8 for one pose: (a) the top view with the agent and "
        "its field of view, (b) the polar view, (c) the Cartesian context (faces in their block "
        "colours, inner corners yellow, outer corners cyan, colour changes magenta).",
    )
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="bundled name (see 'predinav scenarios'), path to a .toml, or NAME:VARIANT",
    )
    p.add_argument(
        "--pose",
        nargs=3,
        type=_args.coordinate,
        metavar=("X", "Y", "HEADING"),
        help="pose to view from: x and y in BU, heading in degrees CCW from east "
        "(default: the scenario's start)",
    )
    p.add_argument(
        "--out",
        metavar="FILE.png",
        type=_args.out_file((".png",), "PNG picture"),
        default=None,
        help="write the picture here (default: SCENARIO.png in the current folder)",
    )
    _args.add_seed_arg(p)
    _args.add_noise_args(p, defaults=False)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from pathlib import Path

    from predinav.errors import PredinavError
    from predinav.sim.agent import Pose
    from predinav.sim.scenario import load_scenario
    from predinav.sim.simulation import Simulation
    from predinav.sim.vision import VisionParams

    scenario = load_scenario(args.scenario)
    vision = VisionParams()
    if args.angle_noise is not None:
        vision = replace(vision, angle_noise_deg=args.angle_noise)
    if args.depth_noise is not None:
        vision = replace(vision, depth_noise=args.depth_noise)
    pose = scenario.start
    if args.pose is not None:
        x, y, h = args.pose
        pose = Pose(x, y, math.radians(h))
        if not scenario.world.is_free(x, y, scenario.radius):
            raise PredinavError(
                f"--pose ({x:g}, {y:g}) is inside a block or closer than the agent's radius "
                f"{scenario.radius:g} BU to one in {scenario.label}"
            )
    sim = Simulation(scenario, vision, seed=args.seed, start=pose)
    obs = sim.observe()
    out = Path(args.out) if args.out else Path(f"{scenario.label.replace(':', '_')}.png")
    if out.is_dir():
        raise PredinavError(f"--out {out}: is a folder; give a file name FILE.png")

    from matplotlib.figure import Figure  # no pyplot: no backend, no window

    from predinav.plotting.scene import figure8_size, plot_figure8

    title = (
        f"{scenario.label}: pose ({pose.x:.2f}, {pose.y:.2f}, {pose.heading_deg:.1f} deg), "
        f"{len(obs.context)} cues, noise {vision.angle_noise_deg:g} deg / {vision.depth_noise:g}"
    )
    fig = Figure(figsize=figure8_size(scenario.world))
    plot_figure8(scenario.world, pose, obs, vision, route=scenario.waypoints, title=title, fig=fig)
    try:
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise PredinavError(f"--out {out}: cannot write the picture ({exc.strerror})") from None
    print(f"wrote {out}")
    return 0
