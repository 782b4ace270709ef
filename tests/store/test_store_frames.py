"""Saved maps keep the SE(2) frames of links and the relaxed poses; older maps load without them."""

from __future__ import annotations

import sqlite3
from dataclasses import replace

import numpy as np
import pytest

from predinav.model.graph import NavigationGraph
from predinav.model.params import NavigatorParams
from predinav.store import MapStore


def _params(on: bool) -> NavigatorParams:
    p = NavigatorParams()
    return replace(p, relaxation=replace(p.relaxation, enabled=on))


def _graph() -> NavigationGraph:
    g = NavigationGraph()
    rng = np.random.default_rng(4)
    for _ in range(5):
        g.add_place_cell(np.array([1, 2], np.int8), rng.normal(0, 1, (2, 2)))
    info = np.array([[40.0, 1.0, 0.5], [1.0, 30.0, 0.2], [0.5, 0.2, 900.0]])
    g.link(0, 1, [1.5, 0.0], information=info)
    g.link(1, 2, [0.0, 1.5], information=info)
    g.link(2, 3, [-1.5, 0.0])
    g.link(3, 0, [0.1, -1.45], 0.03, information=2 * info, closure=True)  # linked from 3 to 0
    g.link(2, 4, [0.3, 0.2], -0.2, closure=True)
    g.set_poses({k: np.array([k * 0.5, -k * 0.25, 0.01 * k]) for k in range(4)})
    return g


def test_frames_and_poses_round_trip_exactly(tmp_path) -> None:
    path = tmp_path / "m.db"
    g = _graph()
    with MapStore.create(path, _params(True)) as store:
        store.append_graph(g)
    with MapStore.open(path, readonly=True) as store:
        h = store.load_graph()
    loaded = {(a, b): link for a, b, link in h.links()}
    assert loaded.keys() == {(a, b) for a, b, _ in g.links()}  # each as it was linked
    for a, b, x in g.links():
        y = loaded[(a, b)]
        np.testing.assert_array_equal(x.offset, y.offset)
        assert x.rotation == y.rotation and x.closure == y.closure
        if x.information is None:
            assert y.information is None
        else:
            np.testing.assert_array_equal(x.information, y.information)
        # both directions as before, to the bit
        np.testing.assert_array_equal(g.neighbours(a)[b], h.neighbours(a)[b])
        np.testing.assert_array_equal(g.neighbours(b)[a], h.neighbours(b)[a])
    assert h.poses().keys() == g.poses().keys()
    for k, p in g.poses().items():
        np.testing.assert_array_equal(h.pose(k), p)


def test_a_relaxing_navigator_continues_a_saved_map_from_its_poses(tmp_path) -> None:
    path = tmp_path / "m.db"
    with MapStore.create(path, _params(True)) as store:
        store.append_graph(_graph())
    with MapStore.open(path, readonly=True) as store:
        nav = store.load()
        off = store.load(params=_params(False))
    assert nav.relaxation and nav.map_relaxation is not None
    # the closures were relaxed again on loading: the poses agree with the links better than
    # the stored (arbitrary) ones did
    assert nav.map_relaxation.relaxations == 1
    assert nav.graph.has_poses and nav.graph.pose(4) is not None
    # off: the paper's model, positions from the links
    assert not off.relaxation and not off.graph.has_poses


def test_an_older_map_without_the_tables_loads_with_the_defaults(tmp_path) -> None:
    path = tmp_path / "m.db"
    with MapStore.create(path, _params(False)) as store:
        store.append_graph(_graph())
    con = sqlite3.connect(path)
    con.execute("DROP TABLE edge_frames")
    con.execute("DROP TABLE cell_poses")
    con.commit()
    con.close()
    with MapStore.open(path, readonly=True) as store:
        h = store.load_graph()
        assert store.edge_frames() == {} and store.cell_poses() == {}
    assert not h.has_poses
    for a, b, link in h.links():
        assert link.rotation == 0.0 and link.information is None and not link.closure
        assert a < b
    # and writing to it creates them
    with MapStore.open(path) as store:
        store.append_graph(_graph())
        # every edge but 2-3 (aligned, unmeasured, linked from 2 to 3: nothing to add)
        assert set(store.edge_frames()) == {(0, 1), (1, 2), (0, 3), (2, 4)}
        assert len(store.cell_poses()) == 4


def test_the_headings_place_cells_were_recorded_at_round_trip_and_are_checked(tmp_path) -> None:
    from predinav.store.mapfile import MapFileError

    path = tmp_path / "m.db"
    g = NavigationGraph()
    for k, heading in enumerate((0.25, None, -3.0)):
        g.add_place_cell(np.array([1], np.int8), np.array([[k, 1.0]]), heading=heading)
    with MapStore.create(path, _params(False)) as store:
        store.append_graph(g)
    with MapStore.open(path, readonly=True) as store:
        assert store.cell_headings() == {0: 0.25, 2: -3.0}  # the one not known is not kept
        h = store.load_graph()
    assert [h[k].heading for k in range(3)] == [0.25, None, -3.0]
    # an older map: no table, headings not known
    con = sqlite3.connect(path)
    con.execute("DROP TABLE cell_headings")
    con.commit()
    con.close()
    with MapStore.open(path, readonly=True) as store:
        assert [store.load_graph()[k].heading for k in range(3)] == [None, None, None]
    # a heading that is not finite, or of a place cell the map lacks, is refused
    for k, row in enumerate(((0, 1e309), (7, 0.5))):
        bad = tmp_path / f"bad{k}.db"
        with MapStore.create(bad, _params(False)) as store:
            store.append_graph(g)
        con = sqlite3.connect(bad)
        con.execute("INSERT OR REPLACE INTO cell_headings (place_cell, heading) VALUES (?, ?)", row)
        con.commit()
        con.close()
        with pytest.raises(MapFileError, match=rf"bad{k}\.db: corrupt map file .*cell {row[0]}"):
            MapStore.open(bad, readonly=True)
