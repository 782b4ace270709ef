"""Every CLI value is checked before any work, with one line naming the flag; output folders
are checked before the first step, and results survive a failure to write them at the end."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from cli_errors import one_line_error

from predinav.cli import build_parser, main
from predinav.commands import _args

CORRIDOR = str(Path(__file__).parents[1] / "tasks" / "corridor_tasks.toml")

# one argv prefix per command that runs something (a scenario where one is needed)
COMMANDS = [
    ["render", "loop"],
    ["demo"],
    ["experiment", "drift"],
    ["experiment", "spacing"],
    ["experiment", "repeat"],
    ["experiment", "homing"],
    ["experiment", "robustness"],
    ["experiment", "shortcut"],
    ["run", "loop"],
    ["view", "loop"],
    ["track", "arena"],
    ["dataset", "killian"],
    ["bench"],
]


def _walk(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    """(command path, parser) of every parser and sub-parser."""
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, (*prefix, name))


def _flags(argv: list[str]) -> set[str]:
    parser = dict(_walk(build_parser()))[tuple(argv[:2] if argv[0] == "experiment" else argv[:1])]
    return {o for a in parser._actions for o in a.option_strings}


def test_no_flag_takes_an_unchecked_number():
    """Every typed flag of every command goes through a checker of ``commands._args``: a bare
    int or float would take -5 or 1e9 as given."""
    for path, parser in _walk(build_parser()):
        for action in parser._actions:
            assert action.type not in (int, float), (path, action.option_strings)
            if action.type is not None:
                assert action.type.__module__ == _args.__name__, (path, action.option_strings)


@pytest.mark.parametrize("command", COMMANDS, ids=" ".join)
def test_a_negative_seed_is_refused_by_every_command(capsys, command):
    assert "--seed" in _flags(command) or command == ["dataset", "killian"]
    if "--seed" in _flags(command):
        one_line_error(capsys, [*command, "--seed", "-1"], "--seed", "got -1")


@pytest.mark.parametrize(
    ("flag", "value"),
    [("--angle-noise", "1e9"), ("--angle-noise", "nan"), ("--depth-noise", "5"),
     ("--depth-noise", "-0.1"), ("--jobs", "1000"), ("--jobs", "0"), ("--fps", "0"),
     ("--fps", "inf"), ("--max-steps", "-5"), ("--max-steps", "0"), ("--runs", "0"),
     ("--steps", "-1"), ("--speed", "65"), ("--start-cell", "-1"), ("--goal-cell", "-3"),
     ("--spacings", "0.3,-1"), ("--scans", "1"), ("--spacing", "0"), ("--inset", "-1"),
     ("--margin", "nan"), ("--start", "-2"), ("--pose", "1 nan 0"), ("--renew-turn", "180"),
     ("--renew-turn", "-1"), ("--refine-steps", "-1"), ("--refine-steps", "1001"),
     ("--refine-steps", "2.5")],
)  # fmt: skip
def test_out_of_range_values_are_refused_by_every_command_that_takes_them(capsys, flag, value):
    users = [c for c in COMMANDS if flag in _flags(c)]
    assert users, flag
    for command in users:
        one_line_error(capsys, [*command, flag, *value.split()], flag)


def test_jobs_is_capped_at_a_multiple_of_the_cpus(capsys):
    top = _args.max_jobs()
    assert build_parser().parse_args(["experiment", "drift", "--jobs", str(top)]).jobs == top
    one_line_error(capsys, ["experiment", "drift", "--jobs", str(top + 1)], f"1..{top}")


@pytest.mark.parametrize("kind", ["file", "under a file", "unwritable"])
@pytest.mark.parametrize(
    "command", [["experiment", "drift", "--runs", "1"], ["experiment", "repeat", "--runs", "1"],
                ["run", CORRIDOR], ["demo"], ["track", "arena", "--steps", "5"]],
    ids=" ".join,
)  # fmt: skip
def test_an_unusable_out_is_refused_before_the_first_step(tmp_path, capsys, kind, command):
    afile = tmp_path / "afile"
    afile.write_text("x")
    out = {"file": afile, "under a file": afile / "sub", "unwritable": Path("/proc/predinav")}
    one_line_error(capsys, [*command, "--out", str(out[kind])], "--out", str(out[kind]))
    assert afile.read_text() == "x"


def test_render_out_at_a_folder_is_refused(tmp_path, capsys):
    one_line_error(capsys, ["render", "loop", "--out", str(tmp_path)], "--out", "folder")
    (tmp_path / "x.png").mkdir()
    one_line_error(capsys, ["render", "loop", "--out", str(tmp_path / "x.png")], "folder")


def test_start_and_goal_beyond_the_route_are_one_line_errors(tmp_path, capsys):
    out = str(tmp_path / "o")
    one_line_error(capsys, ["run", CORRIDOR, "--task", "goal", "--goal-cell", "0"], "--goal-cell")
    assert main(["run", CORRIDOR, "--task", "goal", "--goal-cell", "999", "--out", out]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--goal-cell 999 is beyond the route's" in err
    assert main(["run", CORRIDOR, "--task", "repeat", "--start-cell", "999", "--out", out]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "start_cell 999 is beyond the route's sequence" in err


def test_results_are_kept_when_the_out_folder_is_lost_during_the_run(tmp_path, capsys,
                                                                     monkeypatch):
    """The folder is checked before the run; if it is replaced by a file while the run goes on,
    the numbers are still saved, in a file the message names."""
    import predinav.experiments.drift as drift

    out = tmp_path / "out"
    real = drift.run_drift

    def run_then_lose_the_folder(*a, **kw):
        result = real(*a, **kw)
        out.rmdir()
        out.write_text("not a folder any more")
        return result

    monkeypatch.setattr(drift, "run_drift", run_then_lose_the_folder)
    argv = ["experiment", "drift", "--runs", "1", "--max-steps", "40", "--out", str(out)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write the results" in err and "saved to" in err
    kept = Path(err.split("saved to ")[1].strip())
    try:
        data = json.loads(kept.read_text())
        assert data["experiment"] == "drift" and data["runs"][0]["steps"] == 40
    finally:
        kept.unlink()
