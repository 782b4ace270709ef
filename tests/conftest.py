"""Test configuration: no screen, no interactive backend."""

import json
import os
import sqlite3

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


@pytest.fixture
def edit_map_state():
    """A map file's stored pose state, edited as a hand edit would: ``edit(path, change)``
    writes ``change(state)`` back (``state`` is None when the map has none)."""

    def edit(path, change) -> None:
        con = sqlite3.connect(path)
        row = con.execute("SELECT value FROM meta WHERE key = 'state'").fetchone()
        new = change(None if row is None else json.loads(row[0]))
        con.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('state', ?)",
                    (json.dumps(new),))  # fmt: skip
        con.commit()
        con.close()

    return edit
