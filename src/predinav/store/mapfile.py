"""The saved map: a navigation graph in one SQLite file.

What is in it (schema 1, see ``SCHEMA_SQL``): ``meta`` (magic, schema, the predinav version that
created and last wrote it, created/updated UTC times, the NavigatorParams as JSON and the
navigator's pose state), ``grid_modules`` (one row per module), ``place_cells`` (id, stored
context as little-endian blobs: types int8 (M,), xy float64 (M, 2), in the place cell's own frame),
``counts`` float64 (M,) the observations each cue's position averages, when the model keeps them),
``grid_cells`` (the grid cell each place cell is associated with in each module) and ``edges``
(a < b, position of b relative to a, BU), and, for maps written since links carry SE(2)
frames, ``edge_frames`` (per edge: whether it was linked from a to b, the rotation of the far
end's frame, its information matrix as 9 float64, whether a loop closure made it) and
``cell_poses`` (the relaxed pose of each place cell, x, y, heading in the first place cell's
frame), and ``cell_headings`` (the agent's heading in each place cell's own frame when it
recorded its context). These tables are optional: a map without them (an older one) loads with
rotations 0, no information, no closures, no poses and recording headings unknown.
``PRAGMA application_id`` is ``APPLICATION_ID`` and ``PRAGMA user_version`` the schema number.

Durability: the file is in WAL mode and every ``MapWriter.sync`` is one transaction, so a process
killed at any moment loses nothing that was committed and leaves a file that opens (the WAL is
replayed by the next writer; readers see it too). A new map is built in a temporary file beside
the target and linked into place only when complete.

One writer per map: a store opened for writing holds an exclusive ``flock`` on the map file for
as long as it is open (POSIX systems), so a second writer, in this process or another, fails at
once with MapFileError naming the map. Readers take no lock and keep working meanwhile (WAL).
A new map's temporary file is locked the same way while it is built; on the next create or
writable open of that map, temporary files that nobody holds (left by a killed process) are
removed.

Safety: ``MapStore.open`` validates before any write. It first reads the 100-byte SQLite header
with plain file I/O (magic, application id, schema), then opens the file read-only
(``file:...?mode=ro``, with ``immutable=1`` when no WAL is beside it, so that SQLite creates no
-wal/-shm files) to check integrity and the tables. A file that fails any of this raises
MapFileError and is left byte-identical, with nothing created beside it. Only regular files
are opened: a directory, FIFO, device or socket is refused before anything reads it. A map
opened read-only has nothing created beside it either: when a -wal file lies beside it without
its -shm (left by a killed writer), the map and its WAL are read from a private copy in the
temporary folder rather than letting SQLite create the -shm. Every value is type-checked
(``meta`` values are text, the pose state has its fields, numbers are numbers), so that a
hand-edited map fails with one line, not later in the model.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import sqlite3
import stat
import struct
import sys
import tempfile
import urllib.parse
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from predinav.errors import ContextError, MapFileError, PredinavError
from predinav.store import params_json

try:  # POSIX: one writer per map through an exclusive flock
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock (documented)
    fcntl = None  # type: ignore[assignment]

if TYPE_CHECKING:  # the model is imported lazily: ``predinav map info`` needs none of it
    from predinav.model.graph import NavigationGraph
    from predinav.model.navigator import Estimate, LostState, Navigator
    from predinav.model.params import NavigatorParams

SCHEMA_VERSION: int = 1
"""The schema this predinav writes and the newest it reads (PRAGMA user_version)."""

APPLICATION_ID: int = 0x50444E56
"""PRAGMA application_id of a predinav map: the bytes 'PDNV'."""

MAGIC: str = "predinav-map"
"""meta['magic'] of a predinav map."""

_SQLITE_MAGIC = b"SQLite format 3\x00"

SCHEMA_SQL = """
CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE grid_modules (
    idx             INTEGER PRIMARY KEY,
    size            INTEGER NOT NULL,
    spacing         REAL NOT NULL,
    orientation_deg REAL NOT NULL,
    params          TEXT NOT NULL
);
CREATE TABLE place_cells (
    id      INTEGER PRIMARY KEY,
    n_cues  INTEGER NOT NULL,
    types   BLOB NOT NULL,
    xy      BLOB NOT NULL,
    counts  BLOB,
    created TEXT NOT NULL,
    updated TEXT NOT NULL
);
CREATE TABLE grid_cells (
    place_cell INTEGER NOT NULL REFERENCES place_cells(id),
    module     INTEGER NOT NULL REFERENCES grid_modules(idx),
    i          INTEGER NOT NULL,
    j          INTEGER NOT NULL,
    PRIMARY KEY (place_cell, module)
);
CREATE TABLE edges (
    a  INTEGER NOT NULL REFERENCES place_cells(id),
    b  INTEGER NOT NULL REFERENCES place_cells(id),
    dx REAL NOT NULL,
    dy REAL NOT NULL,
    PRIMARY KEY (a, b),
    CHECK (a < b)
);
"""

FRAMES_SQL = """
CREATE TABLE IF NOT EXISTS edge_frames (
    a           INTEGER NOT NULL REFERENCES place_cells(id),
    b           INTEGER NOT NULL REFERENCES place_cells(id),
    forward     INTEGER NOT NULL,
    rotation    REAL NOT NULL,
    information BLOB,
    closure     INTEGER NOT NULL,
    PRIMARY KEY (a, b),
    CHECK (a < b)
);
CREATE TABLE IF NOT EXISTS cell_poses (
    place_cell INTEGER PRIMARY KEY REFERENCES place_cells(id),
    x          REAL NOT NULL,
    y          REAL NOT NULL,
    heading    REAL NOT NULL
);
"""
"""The optional tables of SE(2) links and relaxed poses (created by the first write that needs
them; absent from older maps)."""

HEADINGS_SQL = """
CREATE TABLE IF NOT EXISTS cell_headings (
    place_cell INTEGER PRIMARY KEY REFERENCES place_cells(id),
    heading    REAL NOT NULL
)
"""
"""The optional table of the headings place cells were recorded at (``PlaceCell.heading``;
created by the first write of a place cell that knows it)."""

_TABLES = ("meta", "grid_modules", "place_cells", "grid_cells", "edges")
_REQUIRED_META = ("magic", "schema", "predinav_version", "created", "updated", "params")


def _one(text: object, limit: int = 300) -> str:
    """``text`` on one line (SQLite's reports span lines), cut to ``limit`` characters."""
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _short(value: object, limit: int = 60) -> str:
    """A stored value for a message: its repr, cut (a hand-edited value can be of any size)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _version() -> str:
    from predinav import __version__

    return __version__


# ---------------------------------------------------------------------------------------------
# validation without side effects
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Header:
    page_size: int
    wal: bool
    user_version: int
    application_id: int
    pages: int | None


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _regular(path: Path, what: str = "map file") -> os.stat_result:
    """``os.stat(path)``, refusing anything but a regular file before it is opened."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise MapFileError(f"{path}: no such {what}") from None
    except OSError as exc:
        raise MapFileError(f"{path}: cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise MapFileError(f"{path}: is {_kind(st.st_mode)}, not a {what}")
    return st


def _open_regular(path: Path, flags: int = os.O_RDONLY) -> int:
    """A file descriptor on the regular file ``path``; never blocks on a FIFO swapped in."""
    _regular(path)
    try:
        fd = os.open(path, flags | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise MapFileError(f"{path}: no such map file") from None
    except OSError as exc:
        raise MapFileError(f"{path}: cannot be read ({exc.strerror})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise MapFileError(f"{path}: is {_kind(mode)}, not a map file")
    return fd


def _read_header(path: Path) -> _Header:
    """The SQLite header fields we check, read with plain file I/O (no SQLite, no side effect)."""
    fd = _open_regular(path)
    try:
        head = os.pread(fd, 100, 0)
        size = os.fstat(fd).st_size
    except OSError as exc:
        raise MapFileError(f"{path}: cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(head) < 100 or not head.startswith(_SQLITE_MAGIC):
        raise MapFileError(f"{path}: not a predinav map (not an SQLite database)")
    (page_size,) = struct.unpack(">H", head[16:18])
    page_size = 65536 if page_size == 1 else page_size
    if page_size < 512 or page_size & (page_size - 1):
        raise MapFileError(f"{path}: corrupt map file (bad SQLite page size {page_size})")
    write_v, read_v = head[18], head[19]
    if write_v not in (1, 2) or read_v not in (1, 2):
        raise MapFileError(f"{path}: corrupt map file (bad SQLite format bytes)")
    (user_version,) = struct.unpack(">i", head[60:64])
    (application_id,) = struct.unpack(">i", head[68:72])
    change, valid_for = head[24:28], head[92:96]
    (n_pages,) = struct.unpack(">I", head[28:32])
    pages = n_pages if change == valid_for and n_pages > 0 else None
    if application_id != APPLICATION_ID:
        raise MapFileError(
            f"{path}: not a predinav map (an SQLite database with application_id "
            f"{application_id:#x}, a map has {APPLICATION_ID:#x})"
        )
    if user_version > SCHEMA_VERSION:
        raise MapFileError(
            f"{path}: written with map schema {user_version}, newer than the {SCHEMA_VERSION} "
            f"this predinav {_version()} reads; upgrade predinav to open it"
        )
    if user_version < 1:
        raise MapFileError(f"{path}: corrupt map file (schema version {user_version})")
    if size % page_size or (pages is not None and size < pages * page_size):
        raise MapFileError(
            f"{path}: corrupt map file (truncated: {size} bytes, pages of {page_size})"
        )
    return _Header(page_size, read_v == 2, user_version, application_id, pages)


def _ro_uri(path: Path, immutable: bool) -> str:
    quoted = urllib.parse.quote(str(path.resolve()))
    return f"file:{quoted}?mode=ro" + ("&immutable=1" if immutable else "")


def _wal_path(path: Path) -> Path:
    return path.with_name(path.name + "-wal")


def _shm_path(path: Path) -> Path:
    return path.with_name(path.name + "-shm")


class _ReadView:
    """How to read a map without creating anything beside it: the SQLite URI to open, and the
    private copy (map and WAL) to delete afterwards when one was needed."""

    def __init__(self, path: Path) -> None:
        self.copy_dir: Path | None = None
        wal, shm = _wal_path(path), _shm_path(path)
        for side in (wal, shm):
            if os.path.lexists(side):
                _regular(side, "SQLite side file")
        has_wal = wal.exists() and wal.stat().st_size > 0
        if not has_wal:
            # no committed transactions beside the file: read it as it is, creating nothing
            self.uri = _ro_uri(path, immutable=True)
        elif shm.exists():
            # a writer is running (or was killed): its -shm is there, SQLite creates nothing
            self.uri = _ro_uri(path, immutable=False)
        else:
            # a WAL without its -shm: SQLite would create the -shm; read a private copy instead
            self.copy_dir = Path(tempfile.mkdtemp(prefix="predinav-map-"))
            try:
                copy = self.copy_dir / path.name
                shutil.copyfile(path, copy)
                shutil.copyfile(wal, _wal_path(copy))
            except OSError as exc:
                self.close()
                raise MapFileError(f"{path}: cannot be read ({exc.strerror})") from None
            self.uri = _ro_uri(copy, immutable=False)

    def connect(self) -> sqlite3.Connection:
        return sqlite3.connect(self.uri, uri=True, isolation_level=None)

    def close(self) -> None:
        if self.copy_dir is not None:
            shutil.rmtree(self.copy_dir, ignore_errors=True)
            self.copy_dir = None


def _validate(path: Path) -> dict[str, str]:
    """Check that ``path`` is a readable predinav map without changing it; return its meta."""
    header = _read_header(path)
    view = _ReadView(path)
    try:
        try:
            con = view.connect()
        except sqlite3.Error as exc:
            raise MapFileError(f"{path}: cannot be opened as a map ({_one(exc)})") from None
        try:
            return _check_contents(con, path, header)
        except (sqlite3.Error, UnicodeDecodeError) as exc:  # text columns decode as UTF-8
            raise MapFileError(f"{path}: corrupt map file ({_one(exc)})") from None
        finally:
            con.close()
    finally:
        view.close()


def _check_contents(con: sqlite3.Connection, path: Path, header: _Header) -> dict[str, str]:
    # integrity_check, not quick_check: it also checks that the indexes match their tables
    rows = con.execute("PRAGMA integrity_check").fetchall()
    if [r[0] for r in rows] != ["ok"]:
        detail = _one("; ".join(str(r[0]) for r in rows[:3]))
        raise MapFileError(f"{path}: corrupt map file (integrity check: {detail})")
    uv = con.execute("PRAGMA user_version").fetchone()[0]
    if uv > SCHEMA_VERSION:
        raise MapFileError(
            f"{path}: written with map schema {uv}, newer than the {SCHEMA_VERSION} this "
            f"predinav {_version()} reads; upgrade predinav to open it"
        )
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    missing = [t for t in _TABLES if t not in tables]
    if missing:
        raise MapFileError(f"{path}: not a predinav map (missing table(s) {missing})")
    for key, kind in con.execute(
        "SELECT key, typeof(value) FROM meta WHERE typeof(key) != 'text' OR typeof(value) != 'text'"
    ):
        raise MapFileError(f"{path}: corrupt map file (meta {_short(key)} holds {kind}, not text)")
    meta = dict(con.execute("SELECT key, value FROM meta").fetchall())
    if meta.get("magic") != MAGIC:
        raise MapFileError(f"{path}: not a predinav map (meta magic {_short(meta.get('magic'))})")
    absent = [k for k in _REQUIRED_META if k not in meta]
    if absent:
        raise MapFileError(f"{path}: corrupt map file (meta lacks {absent})")
    for key in ("params", "state"):
        if key in meta:
            try:
                value = json.loads(meta[key])
            except (json.JSONDecodeError, RecursionError):
                raise MapFileError(f"{path}: corrupt map file (meta {key} is not JSON)") from None
            if key == "params" and not isinstance(value, dict):
                raise MapFileError(f"{path}: corrupt map file (meta params is not an object)")
            if key == "state":
                _check_state(path, value)
    if meta["schema"] != str(uv):
        raise MapFileError(
            f"{path}: corrupt map file (meta schema {_short(meta['schema'])} but user_version {uv})"
        )
    _check_column_types(con, path)
    dangling = con.execute("PRAGMA foreign_key_check").fetchall()
    if dangling:
        table, rowid = dangling[0][0], dangling[0][1]
        raise MapFileError(
            f"{path}: corrupt map file ({len(dangling)} row(s) of {table} name a missing place "
            f"cell or module, e.g. row {rowid})"
        )
    # every row must decode: a map that opens must also load
    for cid, n, tb, xb, cb in con.execute("SELECT id, n_cues, types, xy, counts FROM place_cells"):
        if not (isinstance(tb, bytes) and isinstance(xb, bytes)):
            raise MapFileError(f"{path}: corrupt map file (place cell {cid} context not a blob)")
        if len(tb) != n or len(xb) != 16 * n or (cb is not None and len(cb) != 8 * n):
            raise MapFileError(f"{path}: corrupt map file (place cell {cid} context size)")
        if cb is not None and not isinstance(cb, bytes):
            raise MapFileError(f"{path}: corrupt map file (place cell {cid} counts not a blob)")
    return meta


_COLUMN_TYPES: dict[str, dict[str, tuple[str, ...]]] = {
    "grid_modules": {
        "idx": ("integer",),
        "size": ("integer",),
        "spacing": ("real", "integer"),
        "orientation_deg": ("real", "integer"),
        "params": ("text",),
    },
    "place_cells": {
        "id": ("integer",),
        "n_cues": ("integer",),
        "types": ("blob",),
        "xy": ("blob",),
        "counts": ("blob", "null"),
        "created": ("text",),
        "updated": ("text",),
    },
    "grid_cells": {
        "place_cell": ("integer",),
        "module": ("integer",),
        "i": ("integer",),
        "j": ("integer",),
    },
    "edges": {
        "a": ("integer",),
        "b": ("integer",),
        "dx": ("real", "integer"),
        "dy": ("real", "integer"),
    },
    "edge_frames": {
        "a": ("integer",),
        "b": ("integer",),
        "forward": ("integer",),
        "rotation": ("real", "integer"),
        "information": ("blob", "null"),
        "closure": ("integer",),
    },
    "cell_poses": {
        "place_cell": ("integer",),
        "x": ("real", "integer"),
        "y": ("real", "integer"),
        "heading": ("real", "integer"),
    },
    "cell_headings": {
        "place_cell": ("integer",),
        "heading": ("real", "integer"),
    },
}
"""The SQLite storage class each column must hold (SQLite itself accepts any value anywhere)."""


_OPTIONAL_ROW_CHECKS: tuple[tuple[str, str, Callable[[tuple], str]], ...] = (
    (
        "edge_frames",
        "SELECT a, b FROM edge_frames WHERE NOT abs(rotation) < 1e300 "
        "OR (information IS NOT NULL AND length(information) != 72) LIMIT 1",
        lambda r: f"edge frame {r[0]}-{r[1]}",
    ),
    (
        "cell_poses",
        "SELECT place_cell FROM cell_poses WHERE NOT abs(x) < 1e300 OR NOT abs(y) < 1e300 "
        "OR NOT abs(heading) < 1e300 LIMIT 1",
        lambda r: f"pose of place cell {r[0]}",
    ),
    (
        "cell_headings",
        "SELECT place_cell FROM cell_headings WHERE NOT abs(heading) < 1e300 "
        "OR place_cell NOT IN (SELECT id FROM place_cells) LIMIT 1",
        lambda r: f"recording heading of place cell {r[0]}",
    ),
)
"""Per optional table (absent from older maps): the first row out of range, and how the error
names it."""


def _check_column_types(con: sqlite3.Connection, path: Path) -> None:
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    for table, columns in _COLUMN_TYPES.items():
        if table not in tables:  # the optional tables of older maps
            continue
        for column, kinds in columns.items():
            allowed = ", ".join(f"'{k}'" for k in kinds)
            row = con.execute(
                f"SELECT rowid, typeof({column}) FROM {table} "
                f"WHERE typeof({column}) NOT IN ({allowed}) LIMIT 1"
            ).fetchone()
            if row is not None:
                raise MapFileError(
                    f"{path}: corrupt map file ({table}.{column} of row {row[0]} holds {row[1]}, "
                    f"not {' or '.join(kinds)})"
                )
    bad = con.execute(
        "SELECT a, b FROM edges WHERE abs(dx) > 1e300 OR abs(dy) > 1e300 LIMIT 1"
    ).fetchone()
    if bad is not None:
        raise MapFileError(f"{path}: corrupt map file (edge {bad[0]}-{bad[1]} is not finite)")
    for table, query, what in _OPTIONAL_ROW_CHECKS:
        if table not in tables:
            continue
        bad = con.execute(query).fetchone()
        if bad is not None:
            raise MapFileError(f"{path}: corrupt map file ({what(bad)})")
    bad = con.execute(
        "SELECT idx FROM grid_modules WHERE size < 1 OR NOT abs(spacing) < 1e300 "
        "OR NOT abs(orientation_deg) < 1e300 LIMIT 1"
    ).fetchone()
    if bad is not None:
        raise MapFileError(f"{path}: corrupt map file (grid module {bad[0]} out of range)")
    bad = con.execute("SELECT id FROM place_cells WHERE n_cues < 0 LIMIT 1").fetchone()
    if bad is not None:
        raise MapFileError(f"{path}: corrupt map file (place cell {bad[0]} has < 0 cues)")


def _finite_number(value: Any) -> bool:
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _check_state(path: Path, state: Any) -> None:
    """The stored pose state has the fields ``navigator_state`` writes, of the right types."""

    def fail(what: str) -> MapFileError:
        return MapFileError(f"{path}: corrupt map file (meta state: {what})")

    if not isinstance(state, dict):
        raise fail("not an object")
    active = state.get("active")
    if active is not None and (not isinstance(active, int) or isinstance(active, bool)):
        raise fail(f"active must be a place cell id or null, got {type(active).__name__}")
    for key in ("position", "velocity"):
        if key in state:
            v = state[key]
            if not (isinstance(v, list) and len(v) == 2 and all(map(_finite_number, v))):
                raise fail(f"{key} must be two finite numbers")
    for key in ("heading", "omega"):
        if key in state and not _finite_number(state[key]):
            raise fail(f"{key} must be a finite number")
    step = state.get("step", 0)
    if not isinstance(step, int) or isinstance(step, bool):
        raise fail("step must be an integer")
    if not isinstance(state.get("measured", False), bool):
        raise fail("measured must be true or false")
    if "filter" in state:
        _check_filter_state(state["filter"], fail)
    if "lost" in state:
        _check_lost_state(state["lost"], fail)
    if "watch" in state:
        _check_view_watch(state["watch"], fail)


_LOST_KEYS = ("lost", "travel", "fragment", "abandoned", "recent_quality", "surprises", "doubts")
"""The keys of a stored lost state (``navigator_state``'s ``lost``)."""


def _check_lost_state(ls: Any, fail: Any) -> None:
    """The stored lost state (``navigator_state``'s ``lost``): the fields ``LostState`` has, of
    its types (whether the place cells exist is checked when the map is loaded)."""
    if not isinstance(ls, dict):
        raise fail("lost is not an object")
    missing = [k for k in _LOST_KEYS if k not in ls]
    if missing:
        raise fail(f"lost lacks {', '.join(missing)}")

    def integer(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= 0

    if not isinstance(ls.get("lost"), bool):
        raise fail("lost.lost must be true or false")
    travel = ls.get("travel")
    if not (_finite_number(travel) and travel >= 0):
        raise fail("lost.travel must be a finite number >= 0")
    for key in ("fragment", "abandoned"):
        v = ls.get(key)
        if not (isinstance(v, list) and all(map(integer, v))):
            raise fail(f"lost.{key} must be a list of place cell ids")
        if len(set(v)) != len(v):
            raise fail(f"lost.{key} lists a place cell twice")
    q = ls.get("recent_quality")
    if q is not None and not (_finite_number(q) and q >= 0):
        raise fail("lost.recent_quality must be a finite number >= 0 or null")
    for key in ("surprises", "doubts"):
        if not integer(ls.get(key)):
            raise fail(f"lost.{key} must be an integer >= 0")


def _check_view_watch(w: Any, fail: Any) -> None:
    """The stored continuity watch (``navigator_state``'s ``watch``): the fields ``ViewWatch``
    has, of its types (whether the place cell exists is checked when the map is loaded)."""
    if not isinstance(w, dict):
        raise fail("watch is not an object")
    missing = [k for k in ("types", "xy", "heading", "position", "cell", "lowest") if k not in w]
    if missing:
        raise fail(f"watch lacks {', '.join(missing)}")
    types, xy = w["types"], w["xy"]
    if not (isinstance(types, list) and all(isinstance(t, int) for t in types)):
        raise fail("watch.types must be a list of cue types")
    if not (
        isinstance(xy, list)
        and len(xy) == len(types)
        and all(isinstance(p, list) and len(p) == 2 and all(map(_finite_number, p)) for p in xy)
    ):
        raise fail("watch.xy must be a list of one finite (x, y) per cue type")
    if not _finite_number(w["heading"]):
        raise fail("watch.heading must be a finite number")
    for key, n in (("position", 2), ("pose", 3)):
        v = w.get(key)
        if v is None and key == "pose":
            continue
        if not (isinstance(v, list) and len(v) == n and all(map(_finite_number, v))):
            raise fail(f"watch.{key} must be {n} finite numbers")
    cell = w["cell"]
    if not isinstance(cell, int) or isinstance(cell, bool) or cell < 0:
        raise fail("watch.cell must be a place cell id")
    if not (_finite_number(w["lowest"]) and 0.0 <= w["lowest"] <= 1.0):
        raise fail("watch.lowest must be a number in [0, 1]")


def _check_filter_state(fs: Any, fail: Any) -> None:
    """The stored filter state (``navigator_state``'s ``filter``): matrices of finite numbers,
    symmetric, of the filter's sizes."""

    def matrix(key: str, n: int, nullable: bool = False) -> None:
        v = fs.get(key)
        if v is None and nullable:
            return
        ok = (
            isinstance(v, list)
            and len(v) == n
            and all(isinstance(r, list) and len(r) == n and all(map(_finite_number, r)) for r in v)
        )
        if not ok or not np.allclose(np.asarray(v, float), np.asarray(v, float).T):
            raise fail(f"filter {key} must be a symmetric {n} x {n} matrix of finite numbers")

    if not isinstance(fs, dict):
        raise fail("filter is not an object")
    sensor = fs.get("sensor")
    if not (isinstance(sensor, list) and len(sensor) == 2 and all(map(_finite_number, sensor))):
        raise fail("filter sensor must be two finite numbers")
    matrix("covariance", 5, nullable=True)
    matrix("sensor_covariance", 2)
    # the measured sensor noise, kept since this release (absent: none measured)
    for key, sizes in (("noise", (11,)), ("chain", (6, 9))):
        v = fs.get(key, [])
        if not (isinstance(v, list) and len(v) in (0, *sizes) and all(map(_finite_number, v))):
            sizes_text = " or ".join(map(str, sizes))
            raise fail(f"filter {key} must be a list of {sizes_text} finite numbers")


# ---------------------------------------------------------------------------------------------
# one writer per map; temporary files of a killed create
# ---------------------------------------------------------------------------------------------
_TMP_SUFFIX = ".tmp"
_TMP_CHARS = frozenset("abcdefghijklmnopqrstuvwxyz0123456789_")  # tempfile's random names


class _WriterLock:
    """An exclusive ``flock`` on a map file, held while a writer has it open.

    flock locks belong to the open file, so a second writer fails even in the same process;
    they are separate from the POSIX locks SQLite takes, which a close of any descriptor on the
    file would drop: a map already locked by this process is refused before a second
    descriptor is opened, and the lock's descriptor is closed only after SQLite's connection.
    """

    _held: dict[tuple[int, int], Path] = {}
    """(device, inode) of the maps this process holds."""

    def __init__(self, path: Path, fd: int | None, key: tuple[int, int]) -> None:
        self.path, self._fd, self._key = path, fd, key

    @classmethod
    def acquire(cls, path: Path) -> _WriterLock:
        st = _regular(path)
        key = (st.st_dev, st.st_ino)
        if key in cls._held:
            raise MapFileError(f"{path}: the map is already open for writing in this process")
        if fcntl is None:  # pragma: no cover - no flock on this platform
            cls._held[key] = path
            return cls(path, None, key)
        fd = _open_regular(path)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise MapFileError(f"{path}: {_BUSY}") from None
        except OSError as exc:
            os.close(fd)
            raise MapFileError(f"{path}: cannot lock the map ({exc.strerror})") from None
        if os.fstat(fd).st_ino != st.st_ino:  # replaced between the stat and the open
            os.close(fd)
            raise MapFileError(f"{path}: the map file was replaced while it was opened")
        cls._held[key] = path
        return cls(path, fd, key)

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        self._held.pop(self._key, None)


_BUSY = (
    "the map is being written by another predinav run (one writer per map; "
    "'predinav map info' can read it meanwhile)"
)


def _is_orphan_name(name: str, prefix: str) -> str | None:
    """The temporary file ``name`` belongs to (without -wal/-shm), if it is one of the map's."""
    base = name
    for side in ("-wal", "-shm", "-journal"):
        if base.endswith(side):
            base = base[: -len(side)]
            break
    if not (base.startswith(prefix) and base.endswith(_TMP_SUFFIX)):
        return None
    middle = base[len(prefix) : -len(_TMP_SUFFIX)]
    return base if middle and set(middle) <= _TMP_CHARS else None


def remove_orphans(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that a killed ``MapStore.create`` of ``path`` left beside it
    (``.NAME.XXXXXXXX.tmp`` and their -wal/-shm); a create still running holds a lock on its
    file and is left alone. Returns what was removed."""
    path = Path(path)
    prefix = f".{path.name}."
    try:
        names = os.listdir(path.parent)
    except OSError:
        return []
    groups: dict[str, list[str]] = {}
    for name in names:
        base = _is_orphan_name(name, prefix)
        if base is not None:
            groups.setdefault(base, []).append(name)
    removed: list[Path] = []
    for base, members in sorted(groups.items()):
        tmp = path.parent / base
        if base in members and not _unlocked_regular(tmp):
            continue  # being built right now, or not ours to touch
        for name in members:
            victim = path.parent / name
            try:
                if stat.S_ISREG(os.lstat(victim).st_mode):
                    victim.unlink()
                    removed.append(victim)
            except OSError:
                pass  # vanished meanwhile, or not removable: leave it
    return removed


def _unlocked_regular(path: Path) -> bool:
    """Whether ``path`` is a regular file that no process holds a flock on."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return False
        if fcntl is None:  # pragma: no cover
            return True
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False
        return True
    finally:
        os.close(fd)


# ---------------------------------------------------------------------------------------------
# the store
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MapInfo:
    """What ``predinav map info`` prints: a summary of a map file."""

    path: Path
    schema: int
    created_with: str
    """The predinav version that created the map."""
    written_with: str
    """The predinav version that last wrote to it."""
    created: str
    updated: str
    place_cells: int
    edges: int
    cues: int
    grid_modules: tuple[dict[str, Any], ...]
    params: dict[str, Any]
    state: dict[str, Any] | None
    file_bytes: int

    def to_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["path"] = str(self.path)
        d["grid_modules"] = list(self.grid_modules)
        return d


@dataclass(frozen=True)
class StoredCell:
    """One place cell as stored: id, context (in its own frame) and grid cell per module."""

    id: int
    types: np.ndarray
    xy: np.ndarray
    grid_cells: tuple[tuple[int, int], ...]
    counts: np.ndarray | None = None
    """Observations averaged into each cue's position (context update by averaging)."""


@dataclass(frozen=True)
class SyncStats:
    """What one ``MapWriter.sync`` committed."""

    new_cells: tuple[int, ...] = ()
    updated_cells: tuple[int, ...] = ()
    edges_added: int = 0
    edges_removed: int = 0
    committed: bool = False


def _sqlite_errors(method):
    """A MapStore read whose SQLite error (a page damaged after the checks) is a MapFileError."""
    import functools

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except (sqlite3.Error, UnicodeDecodeError) as exc:
            raise MapFileError(f"{self.path}: corrupt map file ({_one(exc)})") from None

    return wrapper


class MapStore:
    """An open map file. Build with ``MapStore.create`` or ``MapStore.open``; close it (or use
    ``with``). Reading: ``params``, ``info()``, ``cells()``, ``edges()``, ``load_graph()``,
    ``load()``. Writing: ``writer(...)`` (incremental) or ``append_graph`` (one transaction)."""

    def __init__(
        self,
        path: Path,
        con: sqlite3.Connection,
        readonly: bool,
        lock: _WriterLock | None = None,
        view: _ReadView | None = None,
    ) -> None:
        self.path = path
        self._con = con
        self.readonly = readonly
        self._lock = lock
        self._view = view

    # construction ------------------------------------------------------------------------------
    @classmethod
    def create(cls, path: str | os.PathLike, params: NavigatorParams | None = None) -> MapStore:
        """A new, empty map at ``path`` (which must not exist) for a Navigator with ``params``.

        The file appears complete or not at all: it is built in a temporary file in the same
        folder (locked while it is built) and hard-linked into place (which fails if ``path``
        appeared meanwhile). Temporary files of this map left by a killed process are removed.
        """
        from predinav.model.params import NavigatorParams

        path = Path(path)
        params = params if params is not None else NavigatorParams()
        if os.path.lexists(path):
            if not os.path.isfile(path):
                raise MapFileError(f"{path}: already exists and is not a map file")
            raise MapFileError(f"{path}: already exists (open it to continue the map)")
        if not os.path.isdir(path.parent):
            raise MapFileError(f"{path}: folder {path.parent} does not exist")
        remove_orphans(path)
        try:
            fd, tmp_name = tempfile.mkstemp(
                prefix=f".{path.name}.", suffix=_TMP_SUFFIX, dir=path.parent
            )
        except OSError as exc:
            raise MapFileError(f"{path}: cannot create the map ({exc.strerror})") from None
        tmp = Path(tmp_name)
        try:
            if fcntl is not None:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # "being built": not an orphan
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a map is an ordinary file
            con = sqlite3.connect(tmp, isolation_level=None)
            try:
                _initialise(con, params)
            finally:
                con.close()
            try:
                os.link(tmp, path)
            except FileExistsError:
                raise MapFileError(f"{path}: already exists (created meanwhile)") from None
            except OSError:  # a file system without hard links: no-clobber rename instead
                if path.exists():
                    raise MapFileError(f"{path}: already exists (created meanwhile)") from None
                os.replace(tmp, path)
        finally:
            for leftover in (tmp, _wal_path(tmp), _shm_path(tmp)):
                with contextlib.suppress(FileNotFoundError):
                    leftover.unlink()
            os.close(fd)  # after SQLite closed the file: closing releases this process's locks
        return cls.open(path)

    @classmethod
    def open(cls, path: str | os.PathLike, *, readonly: bool = False) -> MapStore:
        """Open an existing map, validating it first without changing it.

        Raises MapFileError for a missing file, a file that is not a predinav map, a map from a
        newer schema, or a corrupt one; such a file is left byte-identical. For writing, the map
        is locked first (MapFileError at once if another writer holds it) and temporary files
        of a killed ``create`` are removed; read-only, nothing is locked, created or removed.
        """
        path = Path(path)
        if readonly:
            _validate(path)
            view = _ReadView(path)
            try:
                con = view.connect()
            except sqlite3.Error as exc:
                view.close()
                raise MapFileError(f"{path}: cannot be opened ({_one(exc)})") from None
            return cls(path, con, True, view=view)
        lock = _WriterLock.acquire(path)
        try:
            _validate(path)
            remove_orphans(path)
            con = sqlite3.connect(path, isolation_level=None, timeout=10.0)
            try:
                mode = con.execute("PRAGMA journal_mode = WAL").fetchone()[0]
                if mode != "wal":
                    raise MapFileError(f"{path}: cannot switch to WAL journal (got {mode})")
                con.execute("PRAGMA synchronous = NORMAL")
                con.execute("PRAGMA foreign_keys = ON")
            except BaseException:
                con.close()
                raise
        except sqlite3.Error as exc:
            lock.release()
            raise MapFileError(f"{path}: cannot be opened for writing ({_one(exc)})") from None
        except BaseException:
            lock.release()
            raise
        return cls(path, con, False, lock=lock)

    def close(self) -> None:
        """Close the file (a clean close checkpoints the WAL into the main file), then release
        the writer's lock."""
        if self._con is not None:
            self._con.close()
            self._con = None  # type: ignore[assignment]
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        if self._view is not None:
            self._view.close()
            self._view = None

    def __enter__(self) -> MapStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def con(self) -> sqlite3.Connection:
        if self._con is None:
            raise MapFileError(f"{self.path}: the map is closed")
        return self._con

    # reading -----------------------------------------------------------------------------------
    @_sqlite_errors
    def meta(self) -> dict[str, str]:
        return dict(self.con.execute("SELECT key, value FROM meta").fetchall())

    @property
    def params(self) -> NavigatorParams:
        """The NavigatorParams the map was built with."""
        from predinav.model.params import NavigatorParams

        text = self.meta()["params"]
        try:
            return params_json.loads(NavigatorParams, text)
        except PredinavError as exc:
            raise MapFileError(f"{self.path}: stored parameters do not fit: {_one(exc)}") from None

    def state(self) -> dict[str, Any] | None:
        """The navigator's pose state at the last sync (see ``navigator_state``), or None."""
        text = self.meta().get("state")
        return None if text is None else json.loads(text)

    @_sqlite_errors
    def cells(self) -> list[StoredCell]:
        """Every stored place cell, by id."""
        grid: dict[int, dict[int, tuple[int, int]]] = {}
        for pc, m, i, j in self.con.execute("SELECT place_cell, module, i, j FROM grid_cells"):
            grid.setdefault(pc, {})[m] = (int(i), int(j))
        out = []
        for cid, n, tb, xb, cb in self.con.execute(
            "SELECT id, n_cues, types, xy, counts FROM place_cells ORDER BY id"
        ):
            types = np.frombuffer(tb, dtype="<i1").astype(np.int8)
            xy = np.frombuffer(xb, dtype="<f8").astype(np.float64).reshape(n, 2)
            counts = None if cb is None else np.frombuffer(cb, dtype="<f8").astype(np.float64)
            g = grid.get(cid, {})
            out.append(StoredCell(int(cid), types, xy, tuple(g[m] for m in sorted(g)), counts))
        return out

    @_sqlite_errors
    def edges(self) -> list[tuple[int, int, np.ndarray]]:
        """Every edge once as (a, b, position of b relative to a) with a < b, sorted."""
        return [
            (int(a), int(b), np.array([dx, dy]))
            for a, b, dx, dy in self.con.execute("SELECT a, b, dx, dy FROM edges ORDER BY a, b")
        ]

    def _has_table(self, name: str) -> bool:
        row = self.con.execute(
            "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", (name,)
        ).fetchone()
        return row is not None

    @_sqlite_errors
    def edge_frames(self) -> dict[tuple[int, int], tuple[bool, float, np.ndarray | None, bool]]:
        """Per edge (a < b): (linked from a to b, rotation, information (3, 3) or None,
        closure); empty for a map without SE(2) links."""
        if not self._has_table("edge_frames"):
            return {}
        out = {}
        for a, b, fwd, rot, info, closure in self.con.execute(
            "SELECT a, b, forward, rotation, information, closure FROM edge_frames"
        ):
            mat = None if info is None else np.frombuffer(info, "<f8").astype(float).reshape(3, 3)
            out[(int(a), int(b))] = (bool(fwd), float(rot), mat, bool(closure))
        return out

    @_sqlite_errors
    def cell_headings(self) -> dict[int, float]:
        """The headings the place cells were recorded at; empty for a map without them."""
        if not self._has_table("cell_headings"):
            return {}
        return {
            int(c): float(h)
            for c, h in self.con.execute("SELECT place_cell, heading FROM cell_headings")
        }

    @_sqlite_errors
    def cell_poses(self) -> dict[int, np.ndarray]:
        """The place cells' relaxed poses (x, y, heading); empty for a map without them."""
        if not self._has_table("cell_poses"):
            return {}
        return {
            int(c): np.array([x, y, h], float)
            for c, x, y, h in self.con.execute("SELECT place_cell, x, y, heading FROM cell_poses")
        }

    @_sqlite_errors
    def info(self) -> MapInfo:
        """A summary of the map (``predinav map info``)."""
        meta = self.meta()
        con = self.con
        n_cells, n_cues = con.execute(
            "SELECT COUNT(*), COALESCE(SUM(n_cues), 0) FROM place_cells"
        ).fetchone()
        n_edges = con.execute("SELECT COUNT(*) FROM edges").fetchone()[0]
        modules = tuple(
            {"index": idx, "size": size, "spacing": spacing, "orientation_deg": orient}
            for idx, size, spacing, orient in con.execute(
                "SELECT idx, size, spacing, orientation_deg FROM grid_modules ORDER BY idx"
            )
        )
        return MapInfo(
            path=self.path,
            schema=int(meta["schema"]),
            created_with=meta["predinav_version"],
            written_with=meta.get("written_with", meta["predinav_version"]),
            created=meta["created"],
            updated=meta["updated"],
            place_cells=int(n_cells),
            edges=int(n_edges),
            cues=int(n_cues),
            grid_modules=modules,
            params=json.loads(meta["params"]),
            state=None if "state" not in meta else json.loads(meta["state"]),
            file_bytes=self.path.stat().st_size,
        )

    def load_graph(self) -> NavigationGraph:
        """The stored navigation graph, rebuilt through NavigationGraph's public methods."""
        from predinav.model.graph import NavigationGraph

        params = self.params
        try:
            return self._rebuild(NavigationGraph(params.place_cell))
        except MapFileError:
            raise
        except (PredinavError, ValueError, KeyError) as exc:
            raise MapFileError(f"{self.path}: corrupt map file ({_one(exc)})") from None

    def _rebuild(self, graph: NavigationGraph) -> NavigationGraph:
        cap = graph.place_cell_params.max_cues
        headings = self.cell_headings()
        for cell in self.cells():
            if cell.counts is not None and len(cell.counts) != len(cell.types):
                raise MapFileError(
                    f"place cell {cell.id}: {len(cell.counts)} counts for {len(cell.types)} cues"
                )
            if len(cell.types) > cap:  # the model would keep only the first max_cues
                raise MapFileError(
                    f"{self.path}: place cell {cell.id} stores {len(cell.types)} cues, more than "
                    f"the map's PlaceCellParams.max_cues {cap}: loading it would drop cues"
                )
            pc = graph.add_place_cell(
                cell.types, cell.xy, cell.grid_cells, cell.counts, headings.get(cell.id)
            )
            if pc.id != cell.id:
                raise MapFileError(
                    f"{self.path}: place cell ids are not 0..N-1 in order (stored {cell.id}, "
                    f"rebuilt {pc.id}); this predinav cannot restore such a map"
                )
        frames = self.edge_frames()
        for a, b, off in self.edges():
            frame = frames.get((a, b))
            if frame is None:
                graph.link(a, b, off)
                continue
            forward, rot, info, closure = frame
            if forward:
                graph.link(a, b, off, rot, info, closure)
            else:
                graph.link(b, a, -off, rot, info, closure)
        poses = self.cell_poses()
        if poses:
            graph.set_poses(poses)
        return graph

    def load(
        self,
        resume: Literal["origin", "last", "none"] = "origin",
        params: NavigatorParams | None = None,
        **navigator_kwargs: Any,
    ) -> Navigator:
        """A Navigator holding the stored graph, with the map's parameters (or ``params``).

        ``resume`` sets where the navigator believes it is:
        - "origin" (default): at the first place cell's origin with heading 0, i.e. where the
          agent started when the map was begun: a new run from the scenario's start continues
          the map (the next border event links to it or recognises it);
        - "last": the pose state of the last sync (continuing an interrupted run);
        - "none": no active place cell (the next step starts a new, unconnected component).

        With "last" the lost-and-found state comes back as it was (``Navigator.lost_state``); from
        another pose the model is not lost, but the place cells of lost fragments, including one
        it was lost in, stay apart from the map (never recognised, never a relocalisation).
        """
        from predinav.model.navigator import Navigator

        nav = Navigator(params if params is not None else self.params, **navigator_kwargs)
        graph = self.load_graph()
        if not nav.relaxation:  # the paper's model places cells by the links, not by poses
            graph.clear_poses()
        _install_graph(nav, graph)
        if resume not in ("origin", "last", "none"):
            raise MapFileError(f"resume must be 'origin', 'last' or 'none', got {resume!r}")
        state = self.state()
        try:
            if resume == "last" and state is not None and state.get("active") is not None:
                restore_navigator_state(nav, state)
            else:
                if resume == "origin" and len(graph):
                    nav.set_pose(graph.ids[0], np.zeros(2), 0.0)
                lost = _stored_lost_state(state)
                if lost is not None:
                    _set_lost_state(nav, _only_abandoned(lost, nav.active_id))
        except MapFileError as exc:
            raise MapFileError(f"{self.path}: {exc}") from None
        return nav

    # writing -----------------------------------------------------------------------------------
    def writer(self, graph: NavigationGraph | None = None) -> MapWriter:
        """An incremental writer. With ``graph`` (one loaded from this map, or one being
        continued), what is already stored is not written again."""
        if self.readonly:
            raise MapFileError(f"{self.path}: opened read-only")
        return MapWriter(self, graph)

    def append_graph(self, graph: NavigationGraph, state: dict[str, Any] | None = None) -> None:
        """Write everything of ``graph`` that differs from the file, in one transaction."""
        MapWriter(self, None).sync(graph, state)


def _initialise(con: sqlite3.Connection, params: NavigatorParams) -> None:
    con.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    mode = con.execute("PRAGMA journal_mode = WAL").fetchone()[0]
    if mode != "wal":
        raise MapFileError(f"cannot use a WAL journal here (got {mode})")
    now = _now()
    con.execute("BEGIN IMMEDIATE")
    for stmt in SCHEMA_SQL.split(";"):
        if stmt.strip():
            con.execute(stmt)
    meta = {
        "magic": MAGIC,
        "schema": str(SCHEMA_VERSION),
        "predinav_version": _version(),
        "written_with": _version(),
        "created": now,
        "updated": now,
        "params": params_json.dumps(params),
        "python": sys.version.split()[0],
    }
    con.executemany("INSERT INTO meta (key, value) VALUES (?, ?)", meta.items())
    con.executemany(
        "INSERT INTO grid_modules (idx, size, spacing, orientation_deg, params) "
        "VALUES (?, ?, ?, ?, ?)",
        [
            (i, m.size, m.spacing, m.orientation_deg, params_json.dumps(m))
            for i, m in enumerate(params.grid_modules)
        ],
    )
    con.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
    con.execute("COMMIT")
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")


# ---------------------------------------------------------------------------------------------
# the navigator's state
# ---------------------------------------------------------------------------------------------
def navigator_state(nav: Navigator) -> dict[str, Any]:
    """The navigator's pose state, JSON-ready: active place cell, position and heading in its
    frame, the last movement it extrapolates, the step counter and whether the last view was
    matched there (``Navigator.measured``); once self-motion has been
    fused, also the filter's state (``filter``: the pose's covariance and the sensor's
    calibration, ``Navigator.filter_state``); once the lost-and-found search has anything to
    keep, its state (``lost``, ``Navigator.lost_state``)."""
    state: dict[str, Any] = {
        "active": nav.active_id,
        "position": [float(v) for v in nav.position],
        "heading": float(nav.heading),
        "velocity": [float(v) for v in nav.velocity],
        "omega": nav.omega,
        "step": nav.step_index,
        "measured": nav.measured,
    }
    fs = nav.filter_state
    if fs.calibrated:
        state["filter"] = {
            "covariance": None if fs.covariance is None else fs.covariance.tolist(),
            "sensor": [float(v) for v in fs.sensor],
            "sensor_covariance": fs.sensor_covariance.tolist(),
        }
        if fs.noise:
            state["filter"]["noise"] = list(fs.noise)
        if fs.chain:
            state["filter"]["chain"] = list(fs.chain)
    ls = nav.lost_state
    if not ls.fresh:
        state["lost"] = {
            "lost": ls.lost,
            "travel": ls.travel,
            "fragment": sorted(ls.fragment),
            "abandoned": sorted(ls.abandoned),
            "recent_quality": ls.recent_quality,
            "surprises": ls.surprises,
            "doubts": ls.doubts,
        }
    watch = nav.view_watch
    if watch is not None:
        state["watch"] = {
            "types": [int(t) for t in watch.types],
            "xy": watch.xy.tolist(),
            "heading": watch.heading,
            "position": list(watch.position),
            "cell": watch.cell,
            "lowest": watch.lowest,
            "pose": None if watch.pose is None else list(watch.pose),
        }
    return state


def restore_navigator_state(nav: Navigator, state: dict[str, Any]) -> None:
    """Put ``nav`` at a stored pose state (see ``navigator_state``).

    Everything goes through the model's public API: ``Navigator.set_pose`` for the pose, the
    last movement that the prediction repeats and the step counter, then ``set_filter_state``
    and ``set_lost_state`` for what self-motion and lost and found carry, so that an
    interrupted run continues exactly (``resume="last"``).
    """
    active = state.get("active")
    if active is None:
        return
    if active not in nav.graph:
        raise MapFileError(f"stored state names place cell {active}, which the map lacks")
    position = np.asarray(state.get("position", (0.0, 0.0)), float).reshape(2)
    velocity = np.asarray(state.get("velocity", (0.0, 0.0)), float).reshape(2)
    heading = float(state.get("heading", 0.0))
    omega = float(state.get("omega", 0.0))
    step = int(state.get("step", -1))
    finite = np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))
    if not (finite and math.isfinite(heading) and math.isfinite(omega)):
        raise MapFileError("stored navigator state is not finite")
    measured = bool(state.get("measured", False))  # absent: saved before the steady window
    nav.set_pose(
        int(active), position, heading, velocity=velocity, omega=omega, step=step,
        measured=measured,
    )  # fmt: skip
    fs = state.get("filter")
    if fs is not None:
        from predinav.model.fusion import FilterState

        cov = fs.get("covariance")
        nav.set_filter_state(
            FilterState(
                None if cov is None else np.asarray(cov, float),
                (float(fs["sensor"][0]), float(fs["sensor"][1])),
                np.asarray(fs["sensor_covariance"], float),
                tuple(float(v) for v in fs.get("noise", ())),
                tuple(float(v) for v in fs.get("chain", ())),
            )
        )
    lost = _stored_lost_state(state)
    if lost is not None:
        _set_lost_state(nav, lost)
    w = state.get("watch")
    if w is not None:
        from predinav.model.navigator import ViewWatch

        try:
            nav.set_view_watch(
                ViewWatch(
                    np.asarray(w["types"], dtype=np.int64).reshape(-1),
                    np.asarray(w["xy"], dtype=float).reshape(-1, 2),
                    float(w["heading"]), tuple(w["position"]), int(w["cell"]),
                    float(w["lowest"]), None if w.get("pose") is None else tuple(w["pose"]),
                )
            )  # fmt: skip
        except ContextError as exc:
            raise MapFileError(f"stored continuity watch: {exc}") from None


def _stored_lost_state(state: dict[str, Any] | None) -> LostState | None:
    """The lost-and-found state a stored pose state holds (``navigator_state``), or None."""
    ls = None if state is None else state.get("lost")
    if ls is None:
        return None
    from predinav.model.navigator import LostState

    q = ls["recent_quality"]
    try:
        return LostState(
            lost=bool(ls["lost"]),
            travel=float(ls["travel"]),
            fragment=frozenset(ls["fragment"]),
            abandoned=frozenset(ls["abandoned"]),
            recent_quality=None if q is None else float(q),
            surprises=int(ls["surprises"]),
            doubts=int(ls["doubts"]),
        )
    except ContextError as exc:
        raise MapFileError(f"stored lost state: {exc}") from None


def _set_lost_state(nav: Navigator, lost: LostState) -> None:
    try:
        nav.set_lost_state(lost)
    except ContextError as exc:
        raise MapFileError(f"stored lost state: {exc}") from None


def _only_abandoned(lost: LostState, active: int | None) -> LostState:
    """What a map run from another pose than the saved one keeps of its lost state: the place
    cells of fragments left, and a fragment it was lost in, are still not the map's."""
    from predinav.model.navigator import LostState

    return LostState(abandoned=frozenset((lost.abandoned | lost.fragment) - {active}))


def _install_graph(nav: Navigator, graph: NavigationGraph) -> None:
    """Give a fresh navigator a graph (Navigator keeps it in its public ``graph`` attribute)."""
    if nav.active_id is not None or len(nav.graph):
        raise MapFileError("a map can only be loaded into a fresh Navigator")
    nav.graph = graph


# ---------------------------------------------------------------------------------------------
# the incremental writer
# ---------------------------------------------------------------------------------------------
@dataclass
class _Written:
    cell_versions: dict[int, tuple[int, int]] = field(default_factory=dict)
    """id -> (PlaceCell.version, number of cues) last written."""
    edges: dict[tuple[int, int], tuple[float, float]] = field(default_factory=dict)
    frames: dict[tuple[int, int], tuple[int, float, bytes | None, int]] = field(
        default_factory=dict
    )
    poses: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    graph_version: int = -1


class MapWriter:
    """Writes a navigation graph into its map as it grows, one transaction per ``sync``.

    Call ``after_step(navigator, estimate)`` after each ``Navigator.step`` (or ``sync(graph)``
    with any NavigationGraph): new place cells, changed contexts (the context update of Sec. 4.4)
    and added or removed edges are committed together with the navigator's pose state. Steps
    that changed nothing cost a few comparisons and no transaction.
    """

    def __init__(self, store: MapStore, graph: NavigationGraph | None) -> None:
        self.store = store
        self._w = _Written()
        self._attach(graph)
        self.commits = 0
        self.owns_store = False
        """Whether ``close()`` closes the store too (writers from ``open_or_create_map``)."""

    def close(self, navigator: Navigator | None = None) -> None:
        """Commit what ``navigator`` (if given) still holds, with its final pose state; close
        the file if this writer owns it."""
        if navigator is not None:
            self.sync(navigator.graph, navigator_state(navigator))
            self.save_state(navigator)
        if self.owns_store:
            self.store.close()

    def __enter__(self) -> MapWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.owns_store:
            self.store.close()

    def _attach(self, graph: NavigationGraph | None) -> None:
        """Read what the file holds, so that it is not written again."""
        con = self.store.con
        stored = {int(r[0]): int(r[1]) for r in con.execute("SELECT id, n_cues FROM place_cells")}
        self._w.edges = {
            (int(a), int(b)): (float(dx), float(dy))
            for a, b, dx, dy in con.execute("SELECT a, b, dx, dy FROM edges")
        }
        self._w.frames = {
            k: (int(fwd), rot, None if info is None else _info_blob(info), int(closure))
            for k, (fwd, rot, info, closure) in self.store.edge_frames().items()
        }
        self._w.poses = {
            k: (float(p[0]), float(p[1]), float(p[2])) for k, p in self.store.cell_poses().items()
        }
        if graph is not None:
            for pc in graph.place_cells:
                if pc.id in stored and stored[pc.id] == len(pc):
                    self._w.cell_versions[pc.id] = (pc.version, len(pc))
        else:
            self._w.cell_versions = {cid: (-1, n) for cid, n in stored.items()}

    def after_step(self, navigator: Navigator, estimate: Estimate | None = None) -> SyncStats:
        """Commit what the last step changed (call after every ``Navigator.step``)."""
        return self.sync(
            navigator.graph,
            navigator_state(navigator),
            check_all=False,
            hint=None if estimate is None else estimate,
        )

    def sync(
        self,
        graph: NavigationGraph,
        state: dict[str, Any] | None = None,
        check_all: bool = True,
        hint: Estimate | None = None,
    ) -> SyncStats:
        """Commit every difference between ``graph`` and the file in one transaction.

        ``check_all=False`` with an Estimate ``hint`` looks for context changes only in the place
        cells that step touched (active, previous, linked), which is where they happen.
        """
        w = self._w
        graph_changed = graph.version != w.graph_version
        if check_all or hint is None or graph_changed:
            candidates = graph.ids
        else:
            candidates = tuple(
                c
                for c in {hint.place_cell, hint.previous_place_cell, hint.linked}
                if c is not None and c in graph
            )
        new: list[int] = []
        upd: list[int] = []
        for cid in candidates:
            pc = graph[cid]
            seen = w.cell_versions.get(cid)
            if seen is None:
                new.append(cid)
            elif seen[0] != pc.version or seen[1] != len(pc):
                if seen[0] == -1 and seen[1] == len(pc):  # attached from the file: compare once
                    if self._same_as_stored(pc):
                        w.cell_versions[cid] = (pc.version, len(pc))
                        continue
                upd.append(cid)
        add_e: list[tuple[int, int, float, float]] = []
        del_e: list[tuple[int, int]] = []
        add_f: list[tuple[int, int, int, float, bytes | None, int]] = []
        del_f: list[tuple[int, int]] = []
        add_p: list[tuple[int, float, float, float]] = []
        del_p: list[tuple[int]] = []
        if graph_changed:
            now_edges = {(a, b): (float(o[0]), float(o[1])) for a, b, o in graph.edges()}
            add_e = [(a, b, *o) for (a, b), o in now_edges.items() if w.edges.get((a, b)) != o]
            del_e = [k for k in w.edges if k not in now_edges]
            now_frames = _frames(graph)
            add_f = [(*k, *f) for k, f in now_frames.items() if w.frames.get(k) != f]
            del_f = [k for k in w.frames if k not in now_frames]
            now_poses = {
                k: (float(p[0]), float(p[1]), float(p[2])) for k, p in graph.poses().items()
            }
            add_p = [(k, *p) for k, p in now_poses.items() if w.poses.get(k) != p]
            del_p = [(k,) for k in w.poses if k not in now_poses]
        if not (new or upd or add_e or del_e or add_f or del_f or add_p or del_p):
            w.graph_version = graph.version
            return SyncStats()
        now = _now()
        con = self.store.con
        try:
            con.execute("BEGIN IMMEDIATE")
            for cid in new:
                pc = graph[cid]
                con.execute(
                    "INSERT INTO place_cells (id, n_cues, types, xy, counts, created, updated) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (cid, len(pc), *_blobs(pc.types, pc.xy), _counts_blob(pc), now, now),
                )
                con.executemany(
                    "INSERT INTO grid_cells (place_cell, module, i, j) VALUES (?, ?, ?, ?)",
                    [(cid, m, int(i), int(j)) for m, (i, j) in enumerate(pc.grid_cells)],
                )
            heads = [(cid, graph[cid].heading) for cid in new if graph[cid].heading is not None]
            if heads:
                con.execute(HEADINGS_SQL)
                con.executemany(
                    "INSERT OR REPLACE INTO cell_headings (place_cell, heading) VALUES (?, ?)",
                    heads,
                )
            for cid in upd:
                pc = graph[cid]
                con.execute(
                    "UPDATE place_cells SET n_cues = ?, types = ?, xy = ?, counts = ?, "
                    "updated = ? WHERE id = ?",
                    (len(pc), *_blobs(pc.types, pc.xy), _counts_blob(pc), now, cid),
                )
            con.executemany("DELETE FROM edges WHERE a = ? AND b = ?", del_e)
            con.executemany(
                "INSERT OR REPLACE INTO edges (a, b, dx, dy) VALUES (?, ?, ?, ?)", add_e
            )
            if add_f or del_f or add_p or del_p:
                for stmt in FRAMES_SQL.split(";"):
                    if stmt.strip():
                        con.execute(stmt)
                con.executemany("DELETE FROM edge_frames WHERE a = ? AND b = ?", del_f)
                con.executemany(
                    "INSERT OR REPLACE INTO edge_frames (a, b, forward, rotation, information, "
                    "closure) VALUES (?, ?, ?, ?, ?, ?)",
                    add_f,
                )
                con.executemany("DELETE FROM cell_poses WHERE place_cell = ?", del_p)
                con.executemany(
                    "INSERT OR REPLACE INTO cell_poses (place_cell, x, y, heading) "
                    "VALUES (?, ?, ?, ?)",
                    add_p,
                )
            meta = {"updated": now, "written_with": _version()}
            if state is not None:
                meta["state"] = json.dumps(state, allow_nan=False)
            con.executemany("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", meta.items())
            con.execute("COMMIT")
        except BaseException as exc:
            if con.in_transaction:
                con.execute("ROLLBACK")
            if isinstance(exc, sqlite3.Error):
                raise MapFileError(f"{self.store.path}: writing failed ({_one(exc)})") from None
            raise
        for cid in (*new, *upd):
            pc = graph[cid]
            w.cell_versions[cid] = (pc.version, len(pc))
        for a, b, dx, dy in add_e:
            w.edges[(a, b)] = (dx, dy)
        for k in del_e:
            w.edges.pop(k, None)
        for a, b, *f in add_f:
            w.frames[(a, b)] = tuple(f)  # type: ignore[assignment]
        for k in del_f:
            w.frames.pop(k, None)
        for c, *p in add_p:
            w.poses[c] = tuple(p)  # type: ignore[assignment]
        for (c,) in del_p:
            w.poses.pop(c, None)
        w.graph_version = graph.version
        self.commits += 1
        return SyncStats(tuple(new), tuple(upd), len(add_e), len(del_e), True)

    def save_state(self, navigator: Navigator) -> None:
        """Commit the navigator's pose state alone (e.g. at the end of a run)."""
        con = self.store.con
        con.execute("BEGIN IMMEDIATE")
        con.executemany(
            "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
            {"state": json.dumps(navigator_state(navigator)), "updated": _now()}.items(),
        )
        con.execute("COMMIT")

    def _same_as_stored(self, pc: Any) -> bool:
        row = self.store.con.execute(
            "SELECT types, xy, counts FROM place_cells WHERE id = ?", (pc.id,)
        ).fetchone()
        return row is not None and (*_blobs(pc.types, pc.xy), _counts_blob(pc)) == tuple(row)


def _info_blob(info: np.ndarray) -> bytes:
    return np.ascontiguousarray(info, dtype="<f8").reshape(9).tobytes()


def _frames(graph: NavigationGraph) -> dict[tuple[int, int], tuple[int, float, bytes | None, int]]:
    """Per edge (a < b) what the ``edges`` table does not hold: (linked from a to b, rotation,
    information blob, closure); the edges of the paper's aligned frames (rotation 0, not
    measured, not a closure, linked a to b) need no row."""
    out = {}
    for a, b, link in graph.links():
        if link.rotation == 0.0 and link.information is None and not link.closure and a < b:
            continue
        info = None if link.information is None else _info_blob(link.information)
        key = (a, b) if a < b else (b, a)
        out[key] = (int(a < b), float(link.rotation), info, int(link.closure))
    return out


def _counts_blob(pc: Any) -> bytes:
    return np.ascontiguousarray(pc.counts, dtype="<f8").tobytes()


def _blobs(types: np.ndarray, xy: np.ndarray) -> tuple[bytes, bytes]:
    return (
        np.ascontiguousarray(types, dtype="<i1").tobytes(),
        np.ascontiguousarray(xy, dtype="<f8").reshape(-1, 2).tobytes(),
    )


# ---------------------------------------------------------------------------------------------
# the one call for ``--map FILE``
# ---------------------------------------------------------------------------------------------
def open_or_create_map(
    path: str | os.PathLike,
    params: NavigatorParams | None = None,
    *,
    resume: Literal["origin", "last", "none"] = "origin",
    on_params_mismatch: Literal["error", "use_map"] = "error",
    **navigator_kwargs: Any,
) -> tuple[Navigator, MapWriter]:
    """``--map FILE``: load the map at ``path`` and keep adding to it, or create it.

    Returns (navigator, writer): call ``writer.after_step(navigator, estimate)`` after every
    ``navigator.step(...)`` and ``writer.close()`` at the end. An existing map brings its own
    NavigatorParams; if ``params`` is given and differs, MapFileError names the differing fields
    (``on_params_mismatch="use_map"`` takes the map's instead). See ``MapStore.load`` for
    ``resume``.
    """
    from predinav.model.navigator import Navigator

    p = Path(path)
    if os.path.lexists(p):  # False, not an OSError, for a name too long: create then says why
        store = MapStore.open(p)
        try:
            stored = store.params
            if params is not None and params != stored and on_params_mismatch == "error":
                diff = _param_diff(params_json.to_jsonable(stored), params_json.to_jsonable(params))
                more = f" and {len(diff) - 5} more" if len(diff) > 5 else ""
                raise MapFileError(
                    f"{p}: the map was built with other parameters ({', '.join(diff[:5])}{more}); "
                    "use the map's parameters or another map file"
                )
            nav = store.load(resume=resume, **navigator_kwargs)
            writer = store.writer(nav.graph)
        except BaseException:
            store.close()
            raise
    else:
        try:
            store = MapStore.create(p, params)
        except MapFileError:
            if not os.path.isfile(p):
                raise
            # another run created it meanwhile: open it (MapFileError naming the map if that run
            # still writes it)
            return open_or_create_map(
                p, params, resume=resume, on_params_mismatch=on_params_mismatch,
                **navigator_kwargs,
            )  # fmt: skip
        nav = Navigator(store.params, **navigator_kwargs)
        writer = store.writer(nav.graph)
    writer.owns_store = True
    return nav, writer


def _param_diff(a: Any, b: Any, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b)):
            out += _param_diff(a.get(k), b.get(k), f"{where}.{k}" if where else k)
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        out = []
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            out += _param_diff(x, y, f"{where}[{i}]")
        return out
    return [] if a == b else [f"{where}: map {_short(a)}, given {_short(b)}"]
