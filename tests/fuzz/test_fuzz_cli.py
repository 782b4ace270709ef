"""Fuzz the CLI's argument handling: random flags with random values on every command. Parsing
either refuses with one line naming the problem, or gives values inside their documented
ranges; nothing runs (the parser alone is exercised)."""

from __future__ import annotations

import argparse
import math

from fuzz_common import FUZZ, assert_one_line
from hypothesis import given
from hypothesis import strategies as st

from predinav.cli import UsageError, build_parser
from predinav.commands import _args

PARSER = build_parser()


def _walk(parser, prefix=()):
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, (*prefix, name))


COMMANDS = {
    path: sorted(o for a in p._actions for o in a.option_strings if o not in ("-h", "--help"))
    for path, p in _walk(PARSER)
    if path and not any(isinstance(a, argparse._SubParsersAction) for a in p._actions)
}
POSITIONAL = {"render": "loop", "run": "loop", "view": "loop", "track": "arena",
              "dataset": "killian", "map": None}  # fmt: skip

values = st.one_of(
    st.sampled_from(["-1", "0", "1", "5", "1e9", "-5", "nan", "inf", "-inf", "1e-9", "1000",
                     "0.3,-1", "0.1,0.3", "", " ", "abc", "1_000", "0x10", "9" * 5000, "/", ".",
                     "/proc/x", "loop", "x.png", "x.gif", "--seed", "-", "1,2,,3"]),
    st.integers(-(10**12), 10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=12),
)  # fmt: skip


def _check_ranges(ns: argparse.Namespace) -> None:
    """Every checked value that parsed lies inside its flag's range."""
    d = vars(ns)
    if d.get("seed") is not None:
        assert isinstance(d["seed"], int) and d["seed"] >= 0
    for key in ("runs", "steps", "max_steps"):
        if d.get(key) is not None:
            assert 1 <= d[key] <= _args.MAX_STEPS
    if d.get("jobs") is not None:
        assert 1 <= d["jobs"] <= _args.max_jobs()
    if d.get("angle_noise") is not None:
        assert 0 <= d["angle_noise"] <= _args.MAX_ANGLE_NOISE_DEG
    if d.get("depth_noise") is not None:
        assert 0 <= d["depth_noise"] <= _args.MAX_DEPTH_NOISE
    if d.get("fps") is not None:
        assert 0 < d["fps"] <= _args.MAX_FPS
    for key in ("start_cell", "goal_cell"):
        if d.get(key) is not None:
            assert d[key] >= 0
    if isinstance(d.get("spacings"), tuple):
        assert d["spacings"] and all(0 < s <= 10 for s in d["spacings"])
    for key in ("inset", "margin", "start", "spacing"):
        if isinstance(d.get(key), float):
            assert math.isfinite(d[key]) and d[key] >= 0
    if d.get("pose") is not None:
        assert all(math.isfinite(v) for v in d["pose"])


@FUZZ
@given(st.sampled_from(sorted(COMMANDS)), st.data())
def test_random_flags(command, data):
    flags = COMMANDS[command]
    argv = list(command)
    head = POSITIONAL.get(command[0])
    if head is not None:
        argv.append(head)
    if command == ("map", "info"):
        argv.append(data.draw(values))
    for _ in range(data.draw(st.integers(0, 4)) if flags else 0):
        flag = data.draw(st.sampled_from(flags))
        argv.append(flag)
        argv += [data.draw(values) for _ in range(data.draw(st.integers(0, 3)))]
    try:
        ns = PARSER.parse_args(argv)
    except UsageError as exc:
        assert_one_line(exc)
        return
    except SystemExit as exc:  # --version only (--help is never drawn)
        assert "--version" in argv and exc.code == 0
        return
    _check_ranges(ns)


@FUZZ
@given(st.lists(values, max_size=6))
def test_random_argv(argv):
    try:
        ns = PARSER.parse_args(argv)
    except UsageError as exc:
        assert_one_line(exc)
    except SystemExit as exc:
        assert exc.code == 0 and ({"-h", "--help", "--version"} & set(argv))
    else:
        _check_ranges(ns)
