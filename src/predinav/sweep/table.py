"""The results table: one CSV line per finished run, appended and synced as each run finishes.

Why CSV: a row is one ``write`` of one whole line to a file opened for appending, followed by
``fsync``, so a sweep stopped at any moment (Ctrl-C, a killed client, a lost machine) leaves
every finished row and at most one incomplete last line, which the next opening cuts off. pandas
reads it with ``pandas.read_csv`` and nothing else is needed (no pyarrow). A Parquet file cannot
be appended to (each run would need its own file, merged on reading), and SQLite, safe too, is
not a table every tool opens.

Columns: ``experiment``, ``point`` (the run's id), ``scenario``, ``seed``, track's ``motion``,
one per parameter path, ``status`` (``ok`` or ``failed``), ``error``, one per figure of the
experiment, ``seconds`` (wall), ``cpu_seconds`` (the worker process's CPU time), ``worker``,
``predinav_version``, ``finished_at`` (UTC, ISO 8601). Floats are written exactly (``repr``), so
a figure read back equals the one computed.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from predinav.errors import SweepError

HEAD = ("experiment", "point", "scenario", "seed")
STATUS = ("status", "error")
TAIL = ("seconds", "cpu_seconds", "worker", "predinav_version", "finished_at")


def columns(parameters: Sequence[str], figures: Sequence[str]) -> tuple[str, ...]:
    """The table's columns for a sweep's parameter paths and its experiment's figures."""
    return (*HEAD, *parameters, *STATUS, *figures, *TAIL)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, tuple | list):
        return repr(list(value))
    text = str(value)
    return " | ".join(text.splitlines()) if "\n" in text or "\r" in text else text


def _line(values: Iterable[Any]) -> bytes:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_cell(v) for v in values])
    return buf.getvalue().encode("utf-8")


class ResultsTable:
    """A results table opened for appending (created with its header if missing).

    Opening checks that the header is this sweep's, cuts off an incomplete last line (a run
    interrupted while its row was written) and reads which points are done.
    """

    def __init__(self, path: str | Path, cols: Sequence[str]):
        self.path = Path(path)
        self.columns = tuple(cols)
        self.rows: dict[str, dict[str, str]] = {}
        """The rows already in the table, by point id."""
        self.repaired = 0
        """Bytes of an incomplete last line cut off when the table was opened."""
        if self.path.exists() and self.path.stat().st_size > 0:
            self._read()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._write_all([])
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)

    def _read(self) -> None:
        raw = self.path.read_bytes()
        end = raw.rfind(b"\n") + 1
        if end < len(raw):  # an incomplete last line: cut it off
            self.repaired = len(raw) - end
            with open(self.path, "r+b") as f:
                f.truncate(end)
                f.flush()
                os.fsync(f.fileno())
            raw = raw[:end]
        try:
            lines = list(csv.reader(io.StringIO(raw.decode("utf-8"))))
        except (UnicodeDecodeError, csv.Error) as exc:
            raise SweepError(f"{self.path}: not a predinav results table ({exc})") from None
        if not lines:
            self._write_all([])
            return
        header = tuple(lines[0])
        if header != self.columns:
            raise SweepError(
                f"{self.path}: this results table has other columns than the sweep "
                f"(another experiment or other parameters: {', '.join(header[:8])}, ...); "
                "write to another --out"
            )
        for n, values in enumerate(lines[1:], 2):
            if len(values) != len(self.columns):
                raise SweepError(f"{self.path}, line {n}: {len(values)} cells, expected "
                                 f"{len(self.columns)}")  # fmt: skip
            row = dict(zip(self.columns, values, strict=True))
            if row["point"] in self.rows:
                raise SweepError(f"{self.path}, line {n}: point {row['point']} appears twice")
            self.rows[row["point"]] = row

    def _write_all(self, rows: list[dict[str, str]]) -> None:
        """Replace the file with the header and ``rows``, atomically (a new file renamed)."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "wb") as f:
            f.write(_line(self.columns))
            for row in rows:
                f.write(_line(row[c] for c in self.columns))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)

    def done(self, failed_too: bool = True) -> set[str]:
        """The ids of the points with a row (with ``failed_too=False``: only those that ran)."""
        return {p for p, r in self.rows.items() if failed_too or r["status"] == "ok"}

    def drop(self, ids: set[str]) -> None:
        """Remove the rows of ``ids`` (failed runs to be run again)."""
        if not ids & set(self.rows):
            return
        os.close(self._fd)
        self.rows = {p: r for p, r in self.rows.items() if p not in ids}
        self._write_all(list(self.rows.values()))
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)

    def append(self, row: dict[str, Any]) -> None:
        """Write one row as one whole line and sync it to disk."""
        missing = set(self.columns) - set(row)
        if missing:
            raise ValueError(f"row without {', '.join(sorted(missing))}")
        if row["point"] in self.rows:
            raise ValueError(f"point {row['point']} already has a row")
        data = _line(row[c] for c in self.columns)
        written = 0
        while written < len(data):
            written += os.write(self._fd, data[written:])
        os.fsync(self._fd)
        self.rows[row["point"]] = {c: _cell(row[c]) for c in self.columns}

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> ResultsTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
