"""Arguments that several commands share, defined once."""

from __future__ import annotations

import argparse

# The simulator's perception-noise defaults (VisionParams; docs/interpretation.md, "The visual
# system"),
# repeated here so that ``--help`` need not import the simulator; a test holds them equal.
ANGLE_NOISE_DEG = 0.5
DEPTH_NOISE = 0.01


def add_noise_args(p: argparse.ArgumentParser) -> None:
    """``--angle-noise DEG`` and ``--depth-noise FRACTION``: the seeded perception noise."""
    p.add_argument(
        "--angle-noise",
        type=float,
        default=ANGLE_NOISE_DEG,
        metavar="DEG",
        help=f"bearing noise standard deviation in degrees (default {ANGLE_NOISE_DEG})",
    )
    p.add_argument(
        "--depth-noise",
        type=float,
        default=DEPTH_NOISE,
        metavar="FRACTION",
        help=f"multiplicative depth noise standard deviation (default {DEPTH_NOISE})",
    )
