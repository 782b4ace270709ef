"""``--map FILE`` on the drift experiment and on ``predinav run --task explore``."""

from __future__ import annotations

import json

from predinav.cli import main
from predinav.store import MapStore


def _cells(path) -> int:
    store = MapStore.open(path, readonly=True)
    try:
        return len(store.load_graph())
    finally:
        store.close()


def test_drift_map_is_created_then_continued(tmp_path):
    path = tmp_path / "loop.sqlite"
    args = ["experiment", "drift", "--runs", "1", "--max-steps", "400", "--map", str(path)]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    first = _cells(path)
    run_a = json.loads((tmp_path / "a" / "drift.json").read_text())["runs"][0]
    assert first == run_a["place_cells"] > 1
    # the same stretch of route again, from the map: the known place cells are tracked, so the
    # map grows by far less than a fresh run would add
    assert main([*args, "--seed", "1", "--out", str(tmp_path / "b")]) == 0
    second = _cells(path)
    assert first <= second < 2 * first - 1


def test_drift_map_recognises_a_place_cell_loaded_from_the_file(tmp_path):
    """A map of most of the loop, then the whole route again from it: the new place cells made
    past the map's end close the loop on place cell 0, which this run did not create, so its
    true origin is unknown. The recognition is recorded (not judged), nothing raises."""
    path = tmp_path / "loop.sqlite"
    base = ["experiment", "drift", "--runs", "1", "--map", str(path)]
    assert main([*base, "--max-steps", "1200", "--out", str(tmp_path / "a")]) == 0
    loaded = _cells(path)
    assert main([*base, "--seed", "1", "--out", str(tmp_path / "b")]) == 0
    run = json.loads((tmp_path / "b" / "drift.json").read_text())["runs"][0]
    assert run["place_cells"] > loaded  # the part of the route the map did not have
    assert run["recognitions"] >= 1
    assert run["wrong_recognitions"] == 0  # an unjudged recognition is not counted as wrong


def test_map_needs_a_single_run(tmp_path, capsys):
    path = tmp_path / "m.sqlite"
    args = ["experiment", "drift", "--runs", "2", "--map", str(path), "--out", str(tmp_path)]
    assert main(args) == 1
    assert "--runs 1" in capsys.readouterr().err
    assert not path.exists()


def test_run_explore_writes_the_map(tmp_path):
    path = tmp_path / "run.sqlite"
    out = tmp_path / "o"
    args = ["run", "loop", "--task", "explore", "--max-steps", "300", "--map", str(path)]
    assert main([*args, "--out", str(out)]) == 0
    figures = json.loads((out / "run-explore.json").read_text())
    assert _cells(path) == figures["place_cells"] > 1
    assert main(["run", "loop", "--task", "repeat", "--map", str(path), "--out", str(out)]) == 1


def test_task_experiment_builds_on_the_map(tmp_path):
    path = tmp_path / "task.sqlite"
    out = tmp_path / "r"
    args = ["experiment", "repeat", "--runs", "1", "--map", str(path), "--out", str(out)]
    assert main(args) == 0
    result = json.loads((out / "repeat.json").read_text())
    assert result["runs"][0]["reached"] is True
    assert _cells(path) > 10
