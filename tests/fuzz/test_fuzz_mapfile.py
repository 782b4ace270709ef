"""Fuzz the map store: byte mutations, truncations and hand edits (any SQL value in any column)
of a valid map, opened read-only and for writing."""

from __future__ import annotations

import sqlite3
import sys
import tempfile
from pathlib import Path

from fuzz_common import FUZZ, assert_one_line
from hypothesis import given
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parents[1] / "store"))

from store_synth import build  # noqa: E402

from predinav.errors import MapFileError  # noqa: E402
from predinav.store import MapStore  # noqa: E402


def _valid_map() -> bytes:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "m.map"
        nav_graph = build(6)
        with MapStore.create(path) as store:
            store.append_graph(
                nav_graph, {"active": 2, "position": [0.1, 0.2], "heading": 0.5,
                            "velocity": [0.0, 0.0], "omega": 0.0, "step": 9}
            )  # fmt: skip
        return path.read_bytes()


VALID = _valid_map()

COLUMNS = {
    "meta": ["key", "value"],
    "grid_modules": ["idx", "size", "spacing", "orientation_deg", "params"],
    "place_cells": ["id", "n_cues", "types", "xy", "counts", "created", "updated"],
    "grid_cells": ["place_cell", "module", "i", "j"],
    "edges": ["a", "b", "dx", "dy"],
}
sql_values = st.one_of(
    st.none(), st.integers(-(2**63), 2**63 - 1), st.floats(allow_nan=False),
    st.text(max_size=40), st.binary(max_size=40),
    st.sampled_from(['{"a": 1}', "[]", "{}", '{"active": 99}', '{"position": [1]}',
                     '{"heading": 1e999}', "null", "1", '"x"', "[" * 2000, "nan"]),
)  # fmt: skip
edits = st.one_of(
    st.tuples(st.just("update"), st.sampled_from(sorted(COLUMNS)), st.data()),
    st.tuples(st.just("meta"), st.sampled_from(["magic", "schema", "params", "state", "created",
                                                "updated", "predinav_version", "other"]),
              sql_values),
    st.tuples(st.just("delete"), st.sampled_from(sorted(COLUMNS)), st.integers(0, 10)),
    st.tuples(st.just("pragma"), st.sampled_from(["user_version", "application_id"]),
              st.integers(-5, 2**31 - 1)),
)  # fmt: skip


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _check(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        path = folder / "m.map"
        path.write_bytes(data)
        for readonly in (True, False):
            before = _files(folder)
            try:
                with MapStore.open(path, readonly=readonly) as store:
                    info = store.info()
                    assert info.place_cells >= 0 and info.edges >= 0
                    nav = store.load(resume="last")
                    assert len(nav.graph) == info.place_cells
            except MapFileError as exc:
                assert_one_line(exc)
                assert _files(folder) == before  # refused: byte-identical, nothing beside it
            else:
                if readonly:
                    assert _files(folder) == before


@FUZZ
@given(st.lists(st.tuples(st.integers(0, len(VALID) - 1), st.integers(0, 255)), max_size=6),
       st.integers(0, len(VALID)))  # fmt: skip
def test_byte_mutations(flips, cut):
    data = bytearray(VALID)
    for pos, value in flips:
        data[pos] = value
    _check(bytes(data[:cut]) if cut < 100 or cut % 3 == 0 else bytes(data))


@FUZZ
@given(st.lists(edits, min_size=1, max_size=3))
def test_hand_edits(changes):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "m.map"
        path.write_bytes(VALID)
        con = sqlite3.connect(path, isolation_level=None)
        try:
            for kind, what, arg in changes:
                if kind == "update":
                    column = arg.draw(st.sampled_from(COLUMNS[what]))
                    value = arg.draw(sql_values)
                    con.execute(f"UPDATE {what} SET {column} = ? WHERE rowid IN "
                                f"(SELECT rowid FROM {what} LIMIT 1)", (value,))  # fmt: skip
                elif kind == "meta":
                    con.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                                (what, arg))  # fmt: skip
                elif kind == "delete":
                    con.execute(f"DELETE FROM {what} WHERE rowid IN "
                                f"(SELECT rowid FROM {what} LIMIT 1 OFFSET {arg})")  # fmt: skip
                else:
                    con.execute(f"PRAGMA {what} = {int(arg)}")
        except sqlite3.IntegrityError:
            pass  # a constraint refused the edit: the file keeps what SQLite accepted
        finally:
            con.close()
        data = path.read_bytes()
    _check(data)
