"""predinav experiment generalise: the drift experiment in generated worlds; the JSON's keys, its
summary against the runs (recomputed here with the statistics module), and clean errors."""

import json
import statistics

import pytest

from predinav.cli import main
from predinav.experiments.common import Recognition
from predinav.experiments.drift import DriftConfig, run_drift
from predinav.experiments.generalise import WRONG_CLOSURE_BU, GeneraliseConfig

RUN_KEYS = {
    "world_seed", "kind", "size", "route_length_bu", "mean_error_bu", "max_error_bu",
    "mean_heading_error_deg", "place_cells", "loop_closures", "wrong_closures", "lost",
    "global_estimate_pct", "steps", "seconds",
}  # fmt: skip


def spread(values):
    return {
        "median": statistics.median(values),
        "p90": statistics.quantiles(values, n=10, method="inclusive")[8],
        "max": max(values),
    }


def test_generalise_on_two_tiny_worlds(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["experiment", "generalise", "--kind", "arena", "--worlds", "2", "--seed", "3"]
    assert main([*argv, "--size", "10", "10", "--out", str(out)]) == 0
    data = json.loads((out / "generalise.json").read_text(encoding="utf-8"))
    assert (out / "generalise.png").read_bytes().startswith(b"\x89PNG")
    runs = data["runs"]
    assert [r["world_seed"] for r in runs] == [3, 4]
    for r in runs:
        assert set(r) == RUN_KEYS
        assert r["kind"] == "arena" and r["size"] == [10, 10]
        assert 0 <= r["wrong_closures"] <= r["loop_closures"]
        assert r["mean_error_bu"] <= r["max_error_bu"] and r["steps"] > 100
        assert r["route_length_bu"] > 20 and r["place_cells"] >= 1
    s = data["summary"]
    assert set(s) == {
        "mean_error_bu", "max_error_bu", "wrong_closures", "lost", "global_estimate_pct_min"
    }
    assert s["global_estimate_pct_min"] == min(r["global_estimate_pct"] for r in runs)
    for key in ("mean_error_bu", "max_error_bu"):
        want = spread([r[key] for r in runs])
        assert s[key] == pytest.approx(want, rel=1e-12)
    assert s["wrong_closures"] == sum(r["wrong_closures"] for r in runs)
    assert s["lost"] == sum(r["lost"] for r in runs)
    assert data["parameters"]["wrong_closure_bu"] == WRONG_CLOSURE_BU
    assert "arena" in capsys.readouterr().out
    # a world's run is the drift experiment's run in that generated world
    drift = run_drift(DriftConfig(scenario="generate:arena:4:10x10", runs=1, seed=4))
    assert drift.runs[0].mean_error_bu == runs[1]["mean_error_bu"]
    assert drift.runs[0].steps == runs[1]["steps"]


def test_wrong_closure_threshold_is_the_recognitions():
    assert Recognition(0, 1, 0, WRONG_CLOSURE_BU).correct
    assert not Recognition(0, 1, 0, WRONG_CLOSURE_BU + 1e-9).correct


def test_all_is_every_kind_but_campus():
    from predinav.experiments.generalise import ALL_KINDS

    assert ALL_KINDS == ("rooms", "maze", "arena")
    assert GeneraliseConfig(kinds=ALL_KINDS, worlds=2, seed=5).worlds_to_run() == [
        ("rooms", 5), ("rooms", 6), ("maze", 5), ("maze", 6), ("arena", 5), ("arena", 6),
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--kind", "bogus"], "--kind must be one of"),
        (["--worlds", "0"], "--worlds: must be a positive integer"),
        (["--seed", "-2"], "--seed: must be an integer >= 0"),
        (["--jobs", "0"], "--jobs: must be a number of processes"),
        (["--kind", "maze", "--size", "5", "5"], "too small for kind 'maze'"),
    ],
)
def test_bad_arguments_are_one_line(argv, expected, capsys, tmp_path):
    assert main(["experiment", "generalise", *argv, "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("predinav: error:") and expected in err and "\n" not in err
    assert not (tmp_path / "o").exists()
