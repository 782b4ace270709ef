"""The ``predinav`` command line: a thin layer over the library, one module per command.

Each module in ``predinav.commands`` defines ``register(subparsers)``; it imports nothing heavy at
top level so that ``--help`` stays fast. Known errors (PredinavError) become one line and exit 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from predinav import __version__
from predinav.errors import PredinavError

# The command modules, in the order ``predinav --help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "predinav.commands.scenarios",
    "predinav.commands.render",
    "predinav.commands.demo",
    "predinav.commands.experiment",
    "predinav.commands.run",
    "predinav.commands.view",
    "predinav.commands.track",
    "predinav.commands.map",
    "predinav.commands.dataset",
    "predinav.commands.sweep",
    "predinav.commands.bench",
)


class UsageError(PredinavError):
    """A flag or argument the parser refused (its message names the flag)."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors become one line naming the flag and exit code 1,
    as the library's errors do; the sub-command parsers inherit it."""

    def error(self, message: str):  # type: ignore[override]
        line = " ".join(message.split())  # argparse quotes the value given, however long
        if len(line) > 300:
            line = line[:297] + "..."
        raise UsageError(f"{line} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every command registered."""
    parser = _Parser(
        prog="predinav",
        description=(
            "Predictive bio-inspired visual navigation (Gay et al., Information 2021): "
            "a block-world simulator, the place/grid/head-direction cell model, its experiments."
        ),
    )
    parser.add_argument("--version", action="version", version=f"predinav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(f"predinav: error: {exc}", file=sys.stderr)
        return 1
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except PredinavError as exc:
        print(f"predinav: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("predinav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. ``predinav map info F | head``: the reader left, not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
