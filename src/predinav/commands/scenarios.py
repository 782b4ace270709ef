"""``predinav scenarios``: list the bundled scenarios."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``scenarios`` command."""
    p = subparsers.add_parser(
        "scenarios",
        help="list the bundled scenarios",
        description="List the bundled scenarios (name, size, variants, description). A scenario "
        "is named on the command line by one of these names, by a path to a .toml file, or "
        "either as NAME:VARIANT.",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from predinav.sim.scenario import list_scenarios, load_scenario

    for name, description in list_scenarios():
        s = load_scenario(name)
        variants = ", ".join(s.variant_names)
        size = f"{s.world.width}x{s.world.height} BU"
        extra = f"; variants: {variants}" if variants else ""
        print(f"{name:<10} {size:<11} {description}{extra}")
    return 0
