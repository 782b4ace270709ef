"""``predinav scenarios``: list the bundled scenarios; ``predinav scenarios generate``: make one."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from predinav.commands import _args

# The generator's kinds and routes, repeated here so that ``--help`` need not import the
# simulator; a test holds them equal to predinav.sim.generate's.
KINDS = ("rooms", "maze", "arena", "campus")
ROUTES = ("plan", "forage")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``scenarios`` command and its ``generate`` sub-command."""
    p = subparsers.add_parser(
        "scenarios",
        help="list the bundled scenarios, or generate one (scenarios generate KIND --seed N)",
        description="List the bundled scenarios (name, size, variants, description). A scenario "
        "is named on the command line by one of these names, by a path to a .toml file, "
        "either as NAME:VARIANT, or by a generated world generate:KIND:SEED[:WxH].",
    )
    p.set_defaults(func=run)
    sub = p.add_subparsers(dest="scenarios_command", metavar="generate")
    g = sub.add_parser(
        "generate",
        help="write a generated scenario file (rooms, maze, arena, campus)",
        description="Generate a world of KIND from a seed, with a route planned through its "
        "free space and back to the start, as a scenario file. The same arguments give the "
        "same file, byte for byte. Kinds: rooms (an office floor), maze (2-4 BU corridors "
        "with loops), arena (an open square with pillars), campus (buildings on open "
        "ground, 300 x 300 BU).",
    )
    g.add_argument("kind", metavar="KIND", help=f"one of {', '.join(KINDS)}")
    g.add_argument("--seed", type=_args.seed, default=0, help="seed, an integer >= 0 (default 0)")
    g.add_argument(
        "--size",
        nargs=2,
        type=_args.int_range(1, 100_000, "a size in BU"),
        metavar=("W", "H"),
        default=None,
        help="width and height in BU (default: rooms 40 30, maze 31 31, arena 24 24, "
        "campus 300 300)",
    )
    g.add_argument(
        "--route",
        default="plan",
        metavar="plan|forage",
        help="plan: a tour of the free space (default); forage: RatInABox's random foraging "
        'over the open ground (arena, campus; pip install "predinav[ratinabox]")',
    )
    g.add_argument(
        "--out", metavar="FILE.toml", default=None, help="write here (default: standard output)"
    )
    g.add_argument(
        "--png",
        metavar="FILE.png",
        default=None,
        help="also draw the world and its route into this picture",
    )
    g.set_defaults(func=run_generate)


def run(args: argparse.Namespace) -> int:
    from predinav.sim.scenario import list_scenarios, load_scenario

    for name, description in list_scenarios():
        s = load_scenario(name)
        variants = ", ".join(s.variant_names)
        size = f"{s.world.width}x{s.world.height} BU"
        extra = f"; variants: {variants}" if variants else ""
        print(f"{name:<10} {size:<11} {description}{extra}")
    return 0


def _writable(path: str, flag: str, suffix: str) -> Path:
    """Fail before any work if ``path`` cannot be written."""
    from predinav.errors import PredinavError

    out = Path(path)
    if out.suffix.lower() != suffix:
        raise PredinavError(f"{flag} {path}: the file name must end in {suffix}")
    parent = out.parent if str(out.parent) else Path(".")
    if out.is_dir():
        raise PredinavError(f"{flag} {path}: is a folder, not a file")
    if not parent.is_dir():
        raise PredinavError(f"{flag} {path}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise PredinavError(f"{flag} {path}: not writable")
    return out


def run_generate(args: argparse.Namespace) -> int:
    from predinav.errors import PredinavError
    from predinav.sim.generate import check_request, generate

    check_request(args.kind, args.seed, None if args.size is None else tuple(args.size), args.route)
    out = None if args.out is None else _writable(args.out, "--out", ".toml")
    png = None if args.png is None else _writable(args.png, "--png", ".png")
    forager = None
    if args.route == "forage":
        from predinav.motion.sources import forager
    world = generate(args.kind, args.seed, args.size, args.route, forager=forager)
    text = world.to_toml()
    if out is None:
        sys.stdout.write(text)
    else:
        try:
            out.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise PredinavError(f"--out {out}: cannot write: {exc.strerror}") from None
        print(
            f"wrote {out}: {world.name}, {world.size[0]} x {world.size[1]} BU, route "
            f"{world.route_length:.0f} BU in {len(world.waypoints)} legs",
            file=sys.stderr,
        )
    if png is not None:
        _draw(world, png)
    return 0


def _draw(world, png: Path) -> None:
    import textwrap
    import tomllib

    import matplotlib.pyplot as plt

    from predinav.plotting.worlds import plot_scenario_route
    from predinav.sim.scenario import parse_scenario

    scenario = parse_scenario(tomllib.loads(world.to_toml()), world.name)
    title = world.command + "\n" + textwrap.fill(world.summary, 80)
    fig, _ = plot_scenario_route(scenario, title=title)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    print(f"wrote {png}", file=sys.stderr)
