"""Saved maps: the navigation graph in a versioned SQLite file, written as it grows.

- ``open_or_create_map(path, params)`` -> (Navigator, MapWriter): the one call behind ``--map``.
- ``MapStore.create(path, params)`` / ``MapStore.open(path)``: the file; ``load()`` a Navigator,
  ``load_graph()`` the graph, ``info()`` a summary, ``writer()`` the incremental writer.
- ``MapWriter.after_step(navigator, estimate)``: commit what a step changed (one transaction).
"""

from predinav.store.mapfile import (
    APPLICATION_ID,
    MAGIC,
    SCHEMA_VERSION,
    MapInfo,
    MapStore,
    MapWriter,
    StoredCell,
    SyncStats,
    navigator_state,
    open_or_create_map,
    restore_navigator_state,
)

__all__ = [
    "APPLICATION_ID",
    "MAGIC",
    "SCHEMA_VERSION",
    "MapInfo",
    "MapStore",
    "MapWriter",
    "StoredCell",
    "SyncStats",
    "navigator_state",
    "open_or_create_map",
    "restore_navigator_state",
]
