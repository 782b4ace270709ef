"""The demo and experiment commands are registered and validate their flags."""

import pytest

from predinav.cli import build_parser, main


def test_commands_are_registered():
    parser = build_parser()
    args = parser.parse_args(["demo", "--out", "x"])
    assert args.out == "x" and callable(args.func)
    args = parser.parse_args(["experiment", "spacing", "--spacings", "0.1,0.3", "--jobs", "2"])
    assert args.spacings == (0.1, 0.3) and args.jobs == 2 and args.runs == 3
    args = parser.parse_args(["experiment", "drift"])
    assert (args.scenario, args.runs, args.seed, args.angle_noise, args.depth_noise) == (
        "loop", 5, 0, 0.5, 0.01,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["experiment", "drift", "--jobs", "0"], "--jobs"),
        (["experiment", "spacing", "--spacings", "0.1,abc"], "--spacings"),
        (["experiment", "spacing", "--spacings", "0.1,-1", "--runs", "1"], "spacings"),
        (["experiment", "drift", "--angle-noise", "-1", "--max-steps", "3"], "--angle-noise"),
    ],
)
def test_bad_flags_are_one_line_errors(argv, needle, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1
