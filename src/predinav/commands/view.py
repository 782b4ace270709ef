"""``predinav view SCENARIO``: the interactive viewer (pygame), or a headless recorded replay."""

from __future__ import annotations

import argparse

from predinav.commands import _args
from predinav.commands._args import add_noise_args


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``view`` command."""
    p = subparsers.add_parser(
        "view",
        help="watch the cells work and drive the agent with the arrow keys (pygame window)",
        description="Open the viewer on a scenario: the top view (blocks, the agent and its field "
        "of view, the estimated pose, place cells and graph edges), the polar view, the grid "
        "module, the head direction cells and the place cells' activities. Keys: arrows drive, "
        "F follows the scenario's route, R repeat, H homing, click a place cell (on the map or "
        "its bar) then S shortcut, "
        "U context update on/off, space pause, +/- speed, Ctrl+S save the map, P screenshot, "
        "Esc quit. With --headless nothing is shown: the agent follows the scenario's route and "
        'the frames go to --record. Needs the viewer extra: pip install "predinav[viewer]".',
    )
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="bundled name (see 'predinav scenarios'), path to a .toml, or NAME:VARIANT",
    )
    p.add_argument(
        "--map",
        metavar="FILE",
        default=None,
        help="map file: loaded and added to if it exists, created otherwise; Ctrl+S saves to it",
    )
    p.add_argument(
        "--record",
        metavar="FILE.gif",
        type=_args.out_file((".gif", ".mp4"), "recording"),
        default=None,
        help="record every shown frame to a .gif (or .mp4 where ffmpeg exists)",
    )
    p.add_argument(
        "--headless",
        action="store_true",
        help="no window: follow the scenario's route and record (for replays, CI)",
    )
    p.add_argument(
        "--steps",
        type=_args.count,
        default=None,
        metavar="N",
        help="stop after N model steps (headless default: the whole route)",
    )
    p.add_argument(
        "--speed",
        type=_args.int_range(1, 64, "a number of steps per frame"),
        default=None,
        metavar="K",
        help="simulation steps per frame (default 1; headless: enough for at most 300 frames)",
    )
    p.add_argument(
        "--fps",
        type=_args.fps,
        default=30.0,
        help=f"frame rate of the window and the recording, up to {_args.MAX_FPS:g} (default 30)",
    )
    p.add_argument(
        "--route",
        action="store_true",
        help="start by following the scenario's route (the arrow keys take over)",
    )
    p.add_argument(
        "--no-update",
        action="store_true",
        help="start with the place cells' context update off (Sec. 5.5)",
    )
    p.add_argument(
        "--screenshots",
        metavar="DIR",
        default=".",
        help="folder for the P screenshots (default: the current folder)",
    )
    _args.add_seed_arg(p)
    add_noise_args(p)
    p.set_defaults(func=run)


def headless_speed(steps: int | None, route_steps: int, max_frames: int = 300) -> int:
    """Steps per frame so that a headless replay draws at most ``max_frames`` frames."""
    total = steps if steps is not None else route_steps
    return max(1, -(-int(total) // max_frames))


def run(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from predinav.sim import VisionParams, load_scenario
    from predinav.viewer.app import App
    from predinav.viewer.state import Mode, ViewerParams, ViewerState

    if args.screenshots != ".":
        from predinav.commands._output import prepare_out_dir

        prepare_out_dir(args.screenshots, "--screenshots")
    scenario = load_scenario(args.scenario)
    vision = VisionParams(angle_noise_deg=args.angle_noise, depth_noise=args.depth_noise)
    speed = args.speed
    if speed is None:
        if args.headless:
            wp = np.vstack([scenario.start.xy, scenario.waypoints])
            length = float(np.sum(np.hypot(*np.diff(wp, axis=0).T)))
            route_steps = int(length / scenario.speed + 4 * math.pi / scenario.turn_rate * len(wp))
            speed = headless_speed(args.steps, route_steps)
        else:
            speed = 1
    navigator = writer = None
    if args.map:
        from predinav.store import open_or_create_map

        navigator, writer = open_or_create_map(args.map)
    mode = Mode.ROUTE if (args.headless or args.route) else Mode.MANUAL
    state = ViewerState(
        scenario,
        seed=args.seed,
        vision=vision,
        viewer=ViewerParams(steps_per_frame=speed),
        mode=mode,
        navigator=navigator,
    )
    if writer is not None:
        state.attach_map(writer)
    if args.no_update:
        state.set_context_update(False)
    app = App(
        state,
        headless=args.headless,
        record=args.record,
        map_path=args.map,
        screenshot_dir=args.screenshots,
        fps=args.fps,
    )
    frames = app.run(steps=args.steps)
    err_bu, err_deg = state.errors()
    rate = frames / app.elapsed_s if app.elapsed_s > 0 else float("nan")
    print(
        f"predinav view: {scenario.label}, {state.step_count} steps, {frames} frames "
        f"({rate:.1f} frames/s), {len(state.navigator.graph)} place cells, "
        f"final error {err_bu:.2f} BU {err_deg:.1f} deg"
    )
    if app.recorded is not None:
        print(f"recorded {app.recorded}")
    return 0
