"""One writer per map, special files refused, no litter: the second writer fails at once naming
the map while readers keep working; FIFOs, devices and directories are refused before they are
opened; temporary files of a killed create are removed; a stray -wal gets no -shm beside it; a
hand-edited map with wrong types in its tables fails with one line."""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from predinav.cli import main
from predinav.errors import MapFileError
from predinav.store import MapStore
from predinav.store.mapfile import remove_orphans

HERE = Path(__file__).parent
CHILD = HERE / "store_writer_child.py"


def _env() -> dict[str, str]:
    env = dict(os.environ)
    src = str(Path(__import__("predinav").__file__).parents[1])
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_two_concurrent_writers(tmp_path):
    path = tmp_path / "shared.map"
    first = subprocess.Popen(
        [sys.executable, str(CHILD), str(path), "60", "0.05"],
        stdout=subprocess.PIPE, text=True, env=_env(),
    )  # fmt: skip
    assert first.stdout is not None
    assert first.stdout.readline().strip() == "ready"
    t0 = time.perf_counter()
    second = subprocess.run(
        [sys.executable, str(CHILD), str(path), "5", "0"],
        capture_output=True, text=True, env=_env(), timeout=60,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    assert second.returncode == 1
    line = second.stdout.strip()
    assert line.count("\n") == 0 and str(path) in line and "being written" in line
    # the refusal itself (measured inside the child, after its imports) takes well under 1 s
    took = float(line.split("after ")[1].split(" s")[0])
    assert took < 1.0, (took, wall)
    # a reader works while the first writer runs, and creates nothing beside the map
    before = sorted(p.name for p in tmp_path.iterdir())
    with MapStore.open(path, readonly=True) as store:
        assert store.info().place_cells >= 0
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    out, _ = first.communicate(timeout=120)
    assert first.returncode == 0 and out.strip() == "done"
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert con.execute("SELECT COUNT(*) FROM place_cells").fetchone()[0] == 60
    finally:
        con.close()


def test_a_second_writer_in_the_same_process_fails_and_the_first_keeps_working(tmp_path):
    path = tmp_path / "m.map"
    store = MapStore.create(path)
    try:
        with pytest.raises(MapFileError, match="already open for writing"):
            MapStore.open(path)
        from store_synth import build

        store.append_graph(build(3))
    finally:
        store.close()
    with MapStore.open(path) as again:  # the lock is released on close
        assert again.info().place_cells == 3


@pytest.mark.parametrize("kind", ["fifo", "directory", "device", "socket"])
def test_special_files_are_refused_before_opening(tmp_path, kind, capsys):
    path = tmp_path / "special.map"
    sock = None
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    elif kind == "device":
        path = Path("/dev/null")
    else:
        import socket

        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(path))
    t0 = time.perf_counter()
    try:
        for readonly in (True, False):
            with pytest.raises(MapFileError, match=r"is a (FIFO|directory|device|socket), not a"):
                MapStore.open(path, readonly=readonly)
        assert main(["map", "info", str(path)]) == 1
    finally:
        if sock is not None:
            sock.close()
    assert time.perf_counter() - t0 < 5.0  # a FIFO would block a plain open for ever
    assert str(path) in capsys.readouterr().err


def test_a_fifo_beside_the_map_is_refused(tmp_path):
    path = tmp_path / "m.map"
    MapStore.create(path).close()
    os.mkfifo(tmp_path / "m.map-wal")
    with pytest.raises(MapFileError, match="m.map-wal: is a FIFO"):
        MapStore.open(path, readonly=True)


def test_orphaned_temporary_files_are_removed_on_the_next_create(tmp_path):
    path = tmp_path / "m.map"
    orphans = [tmp_path / ".m.map.k3j9_x2a.tmp", tmp_path / ".m.map.k3j9_x2a.tmp-wal",
               tmp_path / ".m.map.zzzzzzzz.tmp-shm"]  # fmt: skip
    others = [tmp_path / ".other.map.k3j9_x2a.tmp", tmp_path / ".m.map.notes.txt"]
    for p in orphans + others:
        p.write_bytes(b"left by a killed create")
    MapStore.create(path).close()
    names = {p.name for p in tmp_path.iterdir()}
    assert not {p.name for p in orphans} & names
    assert {p.name for p in others} <= names and "m.map" in names


def test_orphans_are_removed_on_a_writable_open_but_not_a_read_only_one(tmp_path):
    path = tmp_path / "m.map"
    MapStore.create(path).close()
    orphan = tmp_path / ".m.map.abcdefgh.tmp"
    orphan.write_bytes(b"x")
    MapStore.open(path, readonly=True).close()
    assert orphan.exists()
    MapStore.open(path).close()
    assert not orphan.exists()


def test_a_create_in_progress_is_left_alone(tmp_path):
    """A temporary file that another process holds locked is being built: not an orphan."""
    tmp = tmp_path / ".m.map.inflight.tmp"
    tmp.write_bytes(b"")
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import fcntl, os, sys, time\n"
         f"fd = os.open({str(tmp)!r}, os.O_RDONLY)\n"
         "fcntl.flock(fd, fcntl.LOCK_EX)\nprint('held', flush=True)\ntime.sleep(30)\n"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        assert remove_orphans(tmp_path / "m.map") == []
        assert tmp.exists()
    finally:
        holder.kill()
        holder.communicate()
    assert remove_orphans(tmp_path / "m.map") == [tmp]


def test_a_stray_wal_gets_no_shm_and_its_transactions_are_read(tmp_path):
    """A writer killed before its checkpoint leaves a -wal; reading must see its commits and
    create nothing (SQLite itself would create the -shm)."""
    path = tmp_path / "m.map"
    from store_synth import build

    with MapStore.create(path) as store:
        store.append_graph(build(4))
    # a second copy whose last commit sits in its WAL: copy the files while a writer is open
    live = tmp_path / "live"
    live.mkdir()
    shutil.copy(path, live / "m.map")
    con = sqlite3.connect(live / "m.map")
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA wal_autocheckpoint=0")
    con.execute("UPDATE meta SET value = 'edited' WHERE key = 'python'")
    con.commit()
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    shutil.copy(live / "m.map", crashed / "m.map")
    shutil.copy(live / "m.map-wal", crashed / "m.map-wal")
    con.close()
    before = _snapshot(crashed)
    with MapStore.open(crashed / "m.map", readonly=True) as store:
        assert store.meta()["python"] == "edited" and store.info().place_cells == 4
    assert main(["map", "info", str(crashed / "m.map")]) == 0
    assert _snapshot(crashed) == before  # byte-identical, and no -shm


@pytest.mark.parametrize(
    ("sql", "needle"),
    [
        ("UPDATE meta SET value = X'00' WHERE key = 'created'", "meta 'created' holds blob"),
        ("UPDATE meta SET value = 'abc' WHERE key = 'schema'", "meta schema 'abc'"),
        ("INSERT OR REPLACE INTO meta VALUES ('state', '{\"position\": \"x\"}')", "position"),
        ("INSERT OR REPLACE INTO meta VALUES ('state', '{\"heading\": \"north\"}')", "heading"),
        ("INSERT OR REPLACE INTO meta VALUES ('state', '{\"active\": 1.5}')", "active"),
        ("INSERT OR REPLACE INTO meta VALUES ('state', '[1, 2]')", "state: not an object"),
        ("UPDATE meta SET value = '[1]' WHERE key = 'params'", "params is not an object"),
        ("UPDATE grid_modules SET spacing = 'x'", "grid_modules.spacing"),
        ("UPDATE grid_modules SET size = 2.5", "grid_modules.size"),
        ("UPDATE place_cells SET n_cues = 'ten'", "place_cells.n_cues"),
        ("UPDATE place_cells SET created = X'01'", "place_cells.created"),
        ("UPDATE edges SET dx = 'far'", "edges.dx"),
        ("UPDATE edges SET dy = 1e999", "not finite"),
        ("UPDATE grid_cells SET i = 'x'", "grid_cells.i"),
    ],
)
def test_wrong_types_in_a_hand_edited_map_are_one_line_errors(tmp_path, sql, needle, capsys):
    from store_synth import build

    path = tmp_path / "m.map"
    with MapStore.create(path) as store:
        store.append_graph(build(3))
    con = sqlite3.connect(path)
    con.execute(sql)
    con.commit()
    con.close()
    before = _snapshot(tmp_path)
    for readonly in (True, False):
        with pytest.raises(MapFileError, match="corrupt map file") as info:
            MapStore.open(path, readonly=readonly)
        assert needle in str(info.value) and "\n" not in str(info.value)
    assert main(["map", "info", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err
    assert _snapshot(tmp_path) == before


def test_two_writers_creating_the_same_map_at_once(tmp_path):
    """Both find no file and race to create it: one writes, the other is refused naming the map
    (never a UNIQUE constraint failure late in the run, never two silent successes)."""
    path = tmp_path / "new.map"
    procs = [
        subprocess.Popen([sys.executable, str(CHILD), str(path), "40", "0.05"],
                         stdout=subprocess.PIPE, text=True, env=_env())
        for _ in range(2)
    ]  # fmt: skip
    outs = [p.communicate(timeout=120)[0] for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 1], outs
    failed = next(o for o, p in zip(outs, procs, strict=True) if p.returncode == 1)
    assert str(path) in failed and ("being written" in failed or "already exists" in failed)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.map"]  # no temporary file left
    con = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert con.execute("SELECT COUNT(*) FROM place_cells").fetchone()[0] == 40
    finally:
        con.close()


def test_a_stored_context_longer_than_max_cues_is_refused_not_cut(tmp_path):
    import json

    from store_synth import build

    path = tmp_path / "m.map"
    graph = build(4)
    longest = max(len(pc) for pc in graph.place_cells)
    with MapStore.create(path) as store:
        store.append_graph(graph)
    con = sqlite3.connect(path)
    params = json.loads(con.execute("SELECT value FROM meta WHERE key = 'params'").fetchone()[0])
    params["place_cell"]["max_cues"] = longest - 1
    con.execute("UPDATE meta SET value = ? WHERE key = 'params'", (json.dumps(params),))
    con.commit()
    con.close()
    needle = f"stores {longest} cues, more than .* {longest - 1}"
    with MapStore.open(path, readonly=True) as store, pytest.raises(MapFileError, match=needle):
        store.load()
