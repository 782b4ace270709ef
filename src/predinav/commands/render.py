"""``predinav render SCENARIO``: draw the paper's Figure 8 for one pose."""

from __future__ import annotations

import argparse
import math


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
        type=float,
        metavar=("X", "Y", "HEADING"),
        help="pose to view from: x and y in BU, heading in degrees CCW from east "
        "(default: the scenario's start)",
    )
    p.add_argument(
        "--out",
        metavar="FILE.png",
        default=None,
        help="write the picture here (default: SCENARIO.png in the current folder)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the perception noise (default 0)")
    p.add_argument(
        "--angle-noise",
        type=float,
        default=None,
        metavar="DEG",
        help="bearing noise standard deviation in degrees (default 0.5)",
    )
    p.add_argument(
        "--depth-noise",
        type=float,
        default=None,
        metavar="FRACTION",
        help="multiplicative depth noise standard deviation (default 0.01)",
    )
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
    if out.suffix.lower() != ".png":
        raise PredinavError(f"--out {out}: the picture is a PNG, name it FILE.png")
    if out.parent and not out.parent.exists():
        raise PredinavError(f"--out {out}: folder {out.parent} does not exist")

    from matplotlib.figure import Figure  # no pyplot: no backend, no window

    from predinav.plotting.scene import figure8_size, plot_figure8

    title = (
        f"{scenario.label}: pose ({pose.x:.2f}, {pose.y:.2f}, {pose.heading_deg:.1f} deg), "
        f"{len(obs.context)} cues, noise {vision.angle_noise_deg:g} deg / {vision.depth_noise:g}"
    )
    fig = Figure(figsize=figure8_size(scenario.world))
    plot_figure8(scenario.world, pose, obs, vision, route=scenario.waypoints, title=title, fig=fig)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    return 0
