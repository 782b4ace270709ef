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
    # refined frames, a default beyond the paper that the laser's defaults inherit, are off
    assert base.graph.refine_steps == 8 and got.graph.refine_steps == 0
    assert got.grid_modules == base.grid_modules
    assert got.graph == replace(base.graph, refine_steps=0)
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


@pytest.mark.parametrize("argv", RUNNING, ids=" ".join)
def test_set_changes_the_named_parameters_and_nothing_else(argv):
    from predinav.model.params import GraphParams, GridModuleParams

    base = building_params() if argv[0] == "dataset" else NavigatorParams()
    args = build_parser().parse_args(
        [*argv, "--set", "graph.distinct_shifts=[1.0, 2]", "--set",
         "grid_modules.0.prediction_weight=0.01", "--set", "graph.activity_window_deg=none",
         "--set", "grid_modules.0.pairing=nearest"]
    )  # fmt: skip
    got = _args.model_params(args, base if argv[0] == "dataset" else None)
    graph = replace(base.graph, distinct_shifts=(1.0, 2.0), activity_window_deg=None)
    grid = replace(base.grid_modules[0], prediction_weight=0.01, pairing="nearest")
    assert got == replace(base, graph=graph, grid_modules=(grid,))
    assert isinstance(got.graph, GraphParams) and isinstance(got.grid_modules[0], GridModuleParams)


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("graph.nope=1", "--set graph.nope: unknown parameter 'nope' in graph"),
        ("graph.drift_bound=-1", "--set graph.drift_bound: GraphParams.drift_bound must be"),
        ("graph.drift_bound=abc", "--set graph.drift_bound: expected a number, got 'abc'"),
        ("graph=1", "--set graph: graph is a group of parameters"),
        ("grid_modules.3.spacing=0.3", "name an index 0-0, not '3'"),
        ("graph.distinct_shifts=1.0", "expected a list"),
        ("graph.recognition=yes", "expected true or false, got 'yes'"),
    ],
)
def test_a_bad_set_is_refused_naming_the_flag_before_any_work(tmp_path, capsys, setting, message):
    from predinav.cli import main

    out = tmp_path / "d"
    assert main(["experiment", "drift", "--runs", "1", "--set", setting, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("text", ["x", "=1", "graph.drift_bound=", "graph..x=1", "graph.x=[1"])
def test_a_malformed_set_is_a_usage_error(text):
    with pytest.raises(UsageError, match="--set"):
        build_parser().parse_args(["experiment", "drift", "--set", text])


def test_set_on_a_loaded_map_must_agree_with_its_parameters():
    from predinav.errors import PredinavError

    nav = Navigator(NavigatorParams())
    same = build_parser().parse_args(["track", "arena", "--set", "graph.drift_bound=0.5"])
    _args.switch_model(nav, same)  # the map's own value: nothing to refuse
    other = build_parser().parse_args(["track", "arena", "--set", "graph.drift_bound=0.6"])
    with pytest.raises(PredinavError, match="--set graph.drift_bound: a map keeps the param"):
        _args.switch_model(nav, other)


@pytest.mark.parametrize("argv", [*RUNNING, ["experiment", "fusion"], ["experiment", "spacing"]],
                         ids=" ".join)  # fmt: skip
def test_every_command_refuses_a_bad_set_before_its_output_folder(tmp_path, capsys, argv):
    from predinav.cli import main

    out = tmp_path / "out"
    assert main([*argv, "--set", "graph.nope=1", "--out", str(out)]) == 1
    assert "--set graph.nope: unknown parameter 'nope'" in capsys.readouterr().err
    assert not out.exists()
