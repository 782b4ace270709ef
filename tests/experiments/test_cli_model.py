"""``--model default|paper`` and the capability flags give the parameters they name, on every
command that runs the model."""

from __future__ import annotations

from dataclasses import replace

import pytest

from predinav.cli import UsageError, build_parser
from predinav.commands import _args
from predinav.experiments.killian import building_params
from predinav.model import Navigator
from predinav.model.params import NavigatorParams

RUNNING = [
    ["experiment", "drift"],
    ["experiment", "kidnap"],
    ["experiment", "generalise"],
    ["experiment", "homing"],
    ["track", "arena"],
    ["dataset", "killian"],
]


def _features(params: NavigatorParams) -> tuple[bool, bool, bool]:
    return (
        params.relaxation.enabled,
        params.relocalisation.enabled,
        params.place_cell.all_round,
    )


@pytest.mark.parametrize("argv", RUNNING, ids=" ".join)
def test_paper_and_default_are_the_two_dataclasses(argv):
    parser = build_parser()
    assert _args.model_params(parser.parse_args(argv)) == NavigatorParams()
    paper = _args.model_params(parser.parse_args([*argv, "--model", "paper"]))
    assert paper == NavigatorParams.paper()


def test_a_flag_switches_one_capability_and_nothing_else():
    parser = build_parser()
    args = parser.parse_args(["experiment", "drift", "--model", "paper", "--relaxation", "on"])
    got = _args.model_params(args)
    paper = NavigatorParams.paper()
    assert got == replace(paper, relaxation=replace(paper.relaxation, enabled=True))
    argv = ["experiment", "drift", "--all-round", "off", "--relocalisation", "on"]
    args = parser.parse_args(argv)
    got = _args.model_params(args)
    assert _features(got)[1:] == (True, False)
    assert got.graph == NavigatorParams().graph and got.relaxation == NavigatorParams().relaxation


def test_paper_on_a_command_with_its_own_defaults_keeps_them_but_the_capabilities():
    base = building_params()
    args = build_parser().parse_args(["dataset", "killian", "--model", "paper"])
    got = _args.model_params(args, base)
    assert _features(got) == (False, False, False)
    assert got.grid_modules == base.grid_modules and got.graph == base.graph
    args = build_parser().parse_args(["dataset", "killian"])
    assert _args.model_params(args, base) == base


def test_switches_on_a_navigator_made_elsewhere():
    nav = Navigator(NavigatorParams())
    before = (nav.relaxation, nav.relocalisation, nav.all_round)
    _args.switch_model(nav, build_parser().parse_args(["track", "arena"]))
    assert (nav.relaxation, nav.relocalisation, nav.all_round) == before
    _args.switch_model(nav, build_parser().parse_args(["track", "arena", "--model", "paper"]))
    assert (nav.relaxation, nav.relocalisation, nav.all_round) == (False, False, False)
    args = build_parser().parse_args(["track", "arena", "--model", "paper", "--all-round", "on"])
    _args.switch_model(nav, args)
    assert (nav.relaxation, nav.relocalisation, nav.all_round) == (False, False, True)


def test_a_wrong_choice_is_refused_naming_the_flag():
    with pytest.raises(UsageError, match="--model: invalid choice: 'published'"):
        build_parser().parse_args(["experiment", "drift", "--model", "published"])


def test_kidnap_refuses_relocalisation_off_before_any_work(tmp_path, capsys):
    from predinav.cli import main

    out = tmp_path / "k"
    argv = ["experiment", "kidnap", "--relocalisation", "off", "--out", str(out)]
    assert main(argv) == 1
    assert "--relocalisation off" in capsys.readouterr().err
    assert not out.exists()
