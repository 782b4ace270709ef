"""Saved maps: exact round trips, incremental writes, kill -9 safety, bad files left untouched."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from store_synth import assert_same_graph, build, iterate

from predinav.cli import main
from predinav.errors import MapFileError
from predinav.model.graph import NavigationGraph
from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    HeadDirectionParams,
    NavigatorParams,
    PlaceCellParams,
)
from predinav.store import APPLICATION_ID, SCHEMA_VERSION, MapStore, open_or_create_map

HERE = Path(__file__).parent


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _saved(path: Path, k: int) -> NavigationGraph:
    graph = build(k)
    with MapStore.create(path) as store:
        store.writer().sync(graph)
    return graph


# ---------------------------------------------------------------------------------------------
# round trips
# ---------------------------------------------------------------------------------------------
def test_synthetic_graph_round_trips_exactly(tmp_path):
    path = tmp_path / "m.map"
    graph = _saved(path, 40)
    with MapStore.open(path) as store:
        loaded = store.load_graph()
        assert store.info().place_cells == 40
        assert store.info().edges == len(graph.edges())
    assert_same_graph(graph, loaded)
    # the file is one self-contained SQLite file after a clean close
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.map"]
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    assert con.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    con.close()


def test_incremental_writes_match_the_graph_after_every_sync(tmp_path):
    path = tmp_path / "m.map"
    graph = NavigationGraph()
    with MapStore.create(path) as store:
        writer = store.writer()
        for i in range(25):
            iterate(graph, i)
            stats = writer.sync(graph)
            assert stats.committed and i in stats.new_cells
            # a second reader sees exactly the graph so far
            with MapStore.open(path, readonly=True) as reader:
                assert_same_graph(graph, reader.load_graph())
        # nothing changed: no transaction
        assert not writer.sync(graph).committed
        assert writer.commits == 25


def test_params_round_trip_exactly(tmp_path):
    params = NavigatorParams(
        head_direction=HeadDirectionParams(n_cells=180, tracking_window_deg=7.5),
        place_cell=PlaceCellParams(alpha=1.25, context_update=False, normalisation="geometric"),
        grid_modules=(
            GridModuleParams(spacing=0.3),
            GridModuleParams(spacing=0.1 + 0.2, orientation_deg=17.0, refine_levels=()),
        ),
        graph=GraphParams(recognition_threshold=0.2, min_hops=4),
        max_cue_distance=6.5,
    )
    path = tmp_path / "p.map"
    MapStore.create(path, params).close()
    with MapStore.open(path) as store:
        assert store.params == params
        info = store.info()
    assert [m["orientation_deg"] for m in info.grid_modules] == [0.0, 17.0]


def test_save_reopen_and_continue_gives_the_same_graph(tmp_path):
    """A run of N + M steps in one go, and N steps saved, reopened (resume="last") and continued
    for M steps on the same simulation, give the same graph and the same estimates."""
    from predinav.model.navigator import Navigator
    from predinav.sim import Simulation, load_scenario
    from predinav.store import open_or_create_map

    n, m = 100, 150
    scenario = load_scenario("arena")

    def drive(sim, follower, nav, steps, writer=None):
        out = []
        for _ in range(steps):
            est = nav.step(sim.observe().context)
            if writer is not None:
                writer.after_step(nav, est)
            out.append((est.place_cell, *est.position, est.heading))
            sim.apply(follower.next_command(sim.true_pose))
        return out

    sim = Simulation(scenario, seed=3)
    follower = sim.route_follower()
    reference_nav = Navigator()
    reference = drive(sim, follower, reference_nav, n + m)

    path = tmp_path / "run.map"
    sim = Simulation(scenario, seed=3)
    follower = sim.route_follower()
    nav, writer = open_or_create_map(path)
    first = drive(sim, follower, nav, n, writer)
    writer.close(nav)
    cells_at_n = len(nav.graph)
    del nav, writer

    nav2, writer2 = open_or_create_map(path, resume="last")
    assert len(nav2.graph) == cells_at_n
    second = drive(sim, follower, nav2, m, writer2)
    writer2.close(nav2)
    assert first + second == reference
    assert len(reference_nav.graph) > cells_at_n  # the continuation created place cells
    assert_same_graph(reference_nav.graph, nav2.graph)
    with MapStore.open(path) as store:
        assert_same_graph(reference_nav.graph, store.load_graph())


def test_open_or_create_map(tmp_path):
    path = tmp_path / "x.map"
    nav, writer = open_or_create_map(path, NavigatorParams(max_cue_distance=5.0))
    assert path.exists() and len(nav.graph) == 0
    writer.close(nav)
    # reopening brings the map's own parameters; other ones are refused, naming the field
    nav, writer = open_or_create_map(path)
    assert nav.params.max_cue_distance == 5.0
    writer.close()
    with pytest.raises(MapFileError, match=r"max_cue_distance: map 5\.0, given 6\.0"):
        open_or_create_map(path, NavigatorParams(max_cue_distance=6.0))
    nav, writer = open_or_create_map(
        path, NavigatorParams(max_cue_distance=6.0), on_params_mismatch="use_map"
    )
    assert nav.params.max_cue_distance == 5.0
    writer.close()


def test_resume_at_origin_activates_the_first_place_cell(tmp_path):
    path = tmp_path / "o.map"
    _saved(path, 5)
    with MapStore.open(path) as store:
        nav = store.load()  # resume="origin"
        assert nav.active_id == 0 and nav.heading == 0.0
        np.testing.assert_array_equal(nav.position, [0.0, 0.0])
        assert store.load(resume="none").active_id is None


def test_create_refuses_an_existing_file(tmp_path):
    path = tmp_path / "exists.map"
    path.write_text("keep me")
    before = _digest(path)
    with pytest.raises(MapFileError, match="already exists"):
        MapStore.create(path)
    assert _digest(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exists.map"]


# ---------------------------------------------------------------------------------------------
# kill -9 while writing
# ---------------------------------------------------------------------------------------------
def test_kill_minus_9_loses_nothing_committed(tmp_path):
    path = tmp_path / "killed.map"
    child = subprocess.Popen(
        [sys.executable, str(HERE / "store_kill_child.py"), str(path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    printed: list[int] = []
    try:
        assert child.stdout is not None
        while len(printed) < 60:
            line = child.stdout.readline()
            assert line, f"child ended early with {child.poll()}"
            printed.append(int(line))
        os.kill(child.pid, signal.SIGKILL)
        rest, _ = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL
    printed += [int(x) for x in rest.split()]
    # the killed writer left its WAL behind: the crash path, not a clean close, is tested
    assert (tmp_path / "killed.map-wal").exists()
    assert printed == list(range(len(printed)))
    with MapStore.open(path) as store:
        loaded = store.load_graph()
        state = store.state()
    k = len(loaded)
    # every committed place cell is there; at most one more was committed but not yet printed
    assert len(printed) <= k <= len(printed) + 1
    assert_same_graph(build(k), loaded)
    assert state is not None and state["active"] == k - 1
    # and the map goes on being written after the crash
    graph = build(k)
    with MapStore.open(path) as store:
        writer = store.writer(graph)
        iterate(graph, k)
        assert writer.sync(graph).new_cells == (k,)
    with MapStore.open(path) as store:
        assert_same_graph(graph, store.load_graph())


def test_kill_minus_9_while_exploring_with_the_model(tmp_path):
    """The same with a real Navigator exploring the arena: the map holds every place cell the
    child reported, and exactly the graph of a replay up to the last committed step."""
    from predinav.model.navigator import Navigator
    from predinav.sim import Simulation, load_scenario

    path = tmp_path / "route.map"
    child = subprocess.Popen(
        [sys.executable, str(HERE / "store_route_child.py"), str(path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    reported: list[int] = []
    try:
        assert child.stdout is not None
        while len(reported) < 6:
            line = child.stdout.readline()
            assert line, f"child ended early with {child.poll()}"
            reported.append(int(line.split()[0]))
        os.kill(child.pid, signal.SIGKILL)
        rest, _ = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL
    reported += [int(x.split()[0]) for x in rest.splitlines() if x.strip()]
    with MapStore.open(path) as store:
        stored = store.load_graph()
        last_step = store.state()["step"]
    assert set(reported) <= set(stored.ids)
    sim = Simulation(load_scenario("arena"), seed=4)
    follower = sim.route_follower()
    nav = Navigator()
    for _ in range(last_step + 1):
        nav.step(sim.observe().context)
        sim.apply(follower.next_command(sim.true_pose))
    assert_same_graph(nav.graph, stored)


# ---------------------------------------------------------------------------------------------
# bad files: a clear MapFileError, the file byte-identical, nothing created beside it
# ---------------------------------------------------------------------------------------------
def _newer_schema(path: Path) -> None:
    _saved(path, 3)
    con = sqlite3.connect(path)
    con.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    con.close()


def _not_a_map(path: Path) -> None:
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE t (x)")
    con.execute("INSERT INTO t VALUES (1)")
    con.commit()
    con.close()


def _other_app_with_our_tables(path: Path) -> None:
    _saved(path, 3)
    con = sqlite3.connect(path)
    con.execute("PRAGMA application_id = 1234")
    con.close()


def _map_without_magic(path: Path) -> None:
    _saved(path, 3)
    con = sqlite3.connect(path)
    con.execute("UPDATE meta SET value = 'something-else' WHERE key = 'magic'")
    con.commit()
    con.close()


def _corrupt_pages(path: Path) -> None:
    _saved(path, 60)
    data = bytearray(path.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    rng = np.random.default_rng(0)
    data[page : len(data)] = rng.integers(0, 256, len(data) - page, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))


def _corrupt_one_page(path: Path) -> None:
    _saved(path, 60)
    data = bytearray(path.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    data[2 * page + 10 : 2 * page + 200] = b"\xff" * 190
    path.write_bytes(bytes(data))


def _truncated(path: Path) -> None:
    _saved(path, 60)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2 + 100])


def _bad_header(path: Path) -> None:
    _saved(path, 3)
    data = bytearray(path.read_bytes())
    data[0:6] = b"SQLitX"
    path.write_bytes(bytes(data))


def _text_file(path: Path) -> None:
    path.write_text("place cells: 3\nthis is not a map\n")


def _empty_file(path: Path) -> None:
    path.write_bytes(b"")


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (_newer_schema, "newer than the 1"),
        (_not_a_map, "not a predinav map"),
        (_other_app_with_our_tables, "not a predinav map"),
        (_map_without_magic, "not a predinav map"),
        (_corrupt_pages, "corrupt"),
        (_corrupt_one_page, "corrupt"),
        (_truncated, "corrupt"),
        (_bad_header, "not a predinav map"),
        (_text_file, "not a predinav map"),
        (_empty_file, "not a predinav map"),
    ],
)
def test_bad_files_raise_and_stay_byte_identical(tmp_path, make, message, capsys):
    path = tmp_path / "bad.map"
    make(path)
    listing = sorted(p.name for p in tmp_path.iterdir())
    before = _digest(path)
    mtime = path.stat().st_mtime_ns
    for attempt in (
        lambda: MapStore.open(path),
        lambda: MapStore.open(path, readonly=True),
        lambda: open_or_create_map(path),
    ):
        with pytest.raises(MapFileError, match=message) as err:
            attempt()
        assert str(path) in str(err.value)
    assert main(["map", "info", str(path)]) == 1
    assert message in capsys.readouterr().err
    assert _digest(path) == before
    assert path.stat().st_mtime_ns == mtime
    assert sorted(p.name for p in tmp_path.iterdir()) == listing


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(MapFileError, match="no such map file"):
        MapStore.open(tmp_path / "nope.map")
    with pytest.raises(MapFileError, match="directory"):
        MapStore.open(tmp_path)


# ---------------------------------------------------------------------------------------------
# predinav map info
# ---------------------------------------------------------------------------------------------
def test_map_info_prints_what_is_in_the_file(tmp_path, capsys):
    path = tmp_path / "i.map"
    graph = _saved(path, 12)
    before = _digest(path)
    assert main(["map", "info", str(path)]) == 0
    out = capsys.readouterr().out
    cues = sum(len(pc) for pc in graph.place_cells)
    assert f"place cells   12 ({cues} cues" in out
    assert f"edges         {len(graph.edges())}\n" in out
    assert "schema        1\n" in out
    assert "predinav      created with 0.1.0" in out
    assert "grid module   0: 11 x 11 cells, spacing 0.3 BU" in out
    assert "place_cell.alpha = 1.5" in out
    created = [ln for ln in out.splitlines() if ln.startswith("created")][0]
    assert time.strftime("%Y-", time.gmtime()) in created
    assert _digest(path) == before
    assert main(["map", "info", "--json", str(path)]) == 0
    import json

    data = json.loads(capsys.readouterr().out)
    assert data["place_cells"] == 12 and data["params"]["place_cell"]["alpha"] == 1.5
    with MapStore.open(path, readonly=True) as store:
        assert dataclasses.is_dataclass(store.info())
    # reading creates nothing beside the file and changes nothing in it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["i.map"]
    assert _digest(path) == before


def test_averaged_contexts_continue_exactly(tmp_path):
    """With the context update by averaging, each stored cue carries how many observations its
    position averages; a reloaded map must average the next observation exactly as before."""
    pcp = PlaceCellParams(average_cues=True)
    params = NavigatorParams(place_cell=pcp)
    graph = NavigationGraph(pcp)
    rng = np.random.default_rng(2)
    pc = graph.add_place_cell(np.array([0, 1, 2], np.int8), rng.normal(0, 2, (3, 2)))
    for k in range(4):  # cue 0 seen four more times, cue 1 once
        seen = pc.xy[: 1 if k else 2] + rng.normal(0, 0.05, (1 if k else 2, 2))
        pc.add_cues(pc.types[: len(seen)], seen)
    path = tmp_path / "avg.map"
    with MapStore.create(path, params) as store:
        store.writer().sync(graph)
    with MapStore.open(path) as store:
        loaded = store.load_graph()
    assert_same_graph(graph, loaded)
    obs = pc.xy[:2] + 0.1
    pc.add_cues(pc.types[:2], obs)
    loaded[0].add_cues(loaded[0].types[:2], obs)
    np.testing.assert_array_equal(pc.xy, loaded[0].xy)


def test_a_map_with_a_dangling_edge_is_reported_not_crashed(tmp_path):
    path = tmp_path / "dangling.map"
    _saved(path, 3)
    con = sqlite3.connect(path)
    con.execute("INSERT INTO edges (a, b, dx, dy) VALUES (1, 99, 0.0, 0.0)")  # no cell 99
    con.commit()
    con.close()
    before = _digest(path)
    with pytest.raises(MapFileError, match="corrupt map file .1 row.s. of edges"):
        MapStore.open(path)
    assert _digest(path) == before


def test_a_fused_run_saved_reopened_and_continued_goes_on_as_if_never_interrupted(
    tmp_path, capsys, edit_map_state
):
    """With self-motion, the filter's state (the pose's covariance, the odometer's calibration)
    is saved with the map: N + M fused steps in one go, and N saved, reopened and continued for
    M, give the same estimates, bit for bit; without the filter state they do not."""
    import json
    import shutil

    from predinav.model.navigator import Navigator
    from predinav.sim import OdometryParams, Simulation, load_scenario
    from predinav.store import open_or_create_map

    n, m = 120, 150
    scenario = load_scenario("arena")
    wheel = OdometryParams.defaults("wheel")

    def drive(sim, follower, nav, steps, writer=None):
        out = []
        for _ in range(steps):
            obs = sim.observe()
            est = nav.step(obs.context, motion=obs.motion)
            if writer is not None:
                writer.after_step(nav, est)
            out.append((est.place_cell, *est.position, est.heading))
            sim.apply(follower.next_command(sim.true_pose))
        return out

    def fresh():
        sim = Simulation(scenario, seed=3, odometry=wheel)
        return sim, sim.route_follower()

    sim, follower = fresh()
    reference_nav = Navigator()
    reference = drive(sim, follower, reference_nav, n + m)

    path = tmp_path / "run.map"
    sim, follower = fresh()
    nav, writer = open_or_create_map(path)
    first = drive(sim, follower, nav, n, writer)
    saved = nav.filter_state
    writer.close(nav)
    assert saved.calibrated and saved.sensor[1] != 0.0  # the view has calibrated the odometer
    with MapStore.open(path) as store:
        stored = json.loads(store.meta()["state"])["filter"]
    assert np.array_equal(np.array(stored["covariance"]), saved.covariance)
    assert stored["sensor"] == list(saved.sensor)
    assert main(["map", "info", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    shown = [ln for ln in out if ln.startswith("self-motion")]
    assert len(shown) == 1 and f"{100 * saved.sensor[1]:+.2f} %" in shown[0]
    # and what the filter measured of the sensors' noise, from the saved sums
    noise = [ln for ln in out if ln.startswith("sensor noise")]
    assert saved.noise and len(noise) == 1 and f"({int(saved.noise[-1])} pairs" in noise[0]

    # resumed with the filter state: the same run
    bare = tmp_path / "bare.map"
    shutil.copyfile(path, bare)
    nav2, writer2 = open_or_create_map(path, resume="last")
    assert np.array_equal(nav2.filter_state.covariance, saved.covariance)
    second = drive(sim, follower, nav2, m, writer2)
    writer2.close(nav2)
    assert first + second == reference

    # the same map without the filter state (as a map saved before it was kept): another run
    edit_map_state(bare, lambda state: {k: v for k, v in state.items() if k != "filter"})
    sim, follower = fresh()
    drive(sim, follower, Navigator(), n)  # the simulation at step n again (it ignores the model)
    nav3, writer3 = open_or_create_map(bare, resume="last")
    assert not nav3.filter_state.calibrated
    third = drive(sim, follower, nav3, m, writer3)
    writer3.close(nav3)
    assert third != second


def test_a_corrupt_filter_state_is_refused_naming_the_file(tmp_path, edit_map_state):
    path = tmp_path / "f.map"
    nav, writer = open_or_create_map(path)
    writer.close(nav)
    good = {"covariance": None, "sensor": [0.0, 0.01], "sensor_covariance": [[0, 0], [0, 1e-4]]}
    bad = [
        {**good, "sensor": [0.0]},
        {**good, "sensor_covariance": [[0, 1], [0, 1e-4]]},  # not symmetric
        {**good, "covariance": [[0.0] * 5] * 4},
        {**good, "sensor": [float("nan"), 0.0]},
        {**good, "noise": [0.0] * 10},  # the measured noise's sums are 11
        {**good, "chain": [0.0, 1.0, float("nan"), 0.0, 0.0, 0.0]},
        {**good, "chain": "none"},
    ]
    for fs in bad:
        edit_map_state(path, lambda _, fs=fs: {"active": None, "step": 0, "filter": fs})
        with pytest.raises(MapFileError, match=r"f\.map: corrupt map file \(meta state: filter"):
            MapStore.open(path).close()


def test_a_corrupt_lost_state_is_refused_naming_the_file(tmp_path, edit_map_state):
    path = tmp_path / "l.map"
    nav, writer = open_or_create_map(path)
    writer.close(nav)
    good = {"lost": False, "travel": 0.0, "fragment": [], "abandoned": [],
            "recent_quality": 0.5, "surprises": 0, "doubts": 0}  # fmt: skip
    bad = [
        "not an object",
        {k: v for k, v in good.items() if k != "recent_quality"},
        {**good, "abandoned": [3, 3]},
        {**good, "recent_quality": -0.5},
        {**good, "lost": 1},
        {**good, "travel": -1.0},
        {**good, "fragment": [1.5]},
        {**good, "abandoned": "all"},
        {**good, "recent_quality": float("nan")},
        {**good, "doubts": -2},
    ]
    for ls in bad:
        edit_map_state(path, lambda _, ls=ls: {"active": None, "step": 0, "lost": ls})
        with pytest.raises(MapFileError, match=r"l\.map: corrupt map file \(meta state: lost"):
            MapStore.open(path).close()


def test_a_corrupt_continuity_watch_is_refused_naming_the_file(tmp_path, edit_map_state):
    path = tmp_path / "w.map"
    nav, writer = open_or_create_map(path)
    writer.close(nav)
    good = {"types": [0, 1], "xy": [[1.0, 0.0], [2.0, 0.5]], "heading": 0.1,
            "position": [0.2, 0.0], "cell": 0, "lowest": 0.6, "pose": [0.05, 0.0, 0.0]}  # fmt: skip
    bad = [
        "not an object",
        {k: v for k, v in good.items() if k != "lowest"},
        {**good, "types": [0]},
        {**good, "xy": [[1.0, float("nan")], [2.0, 0.5]]},
        {**good, "types": [0.5, 1]},
        {**good, "heading": "north"},
        {**good, "position": [0.2]},
        {**good, "pose": [0.0, 0.0]},
        {**good, "cell": -1},
        {**good, "lowest": 1.5},
    ]
    for w in bad:
        edit_map_state(path, lambda _, w=w: {"active": None, "step": 0, "watch": w})
        with pytest.raises(MapFileError, match=r"w\.map: corrupt map file \(meta state: watch"):
            MapStore.open(path).close()
