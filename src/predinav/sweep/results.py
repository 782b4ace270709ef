"""Reading a results table back: which columns are parameters and figures, and the mean and
spread of a figure over the seeds (and scenarios) of each parameter value.

Plain ``csv`` and NumPy, so that plotting needs nothing more; for anything else,
``pandas.read_csv(RESULTS)`` reads the same table.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from predinav.errors import SweepError
from predinav.sweep.table import HEAD, STATUS, TAIL


@dataclass(frozen=True)
class Results:
    path: Path
    columns: tuple[str, ...]
    rows: list[dict[str, str]]

    @property
    def parameters(self) -> tuple[str, ...]:
        """The parameter columns (between the seed and the status), and scenario and seed."""
        i, j = self.columns.index(HEAD[-1]), self.columns.index(STATUS[0])
        return ("scenario", "seed", *self.columns[i + 1 : j])

    @property
    def figures(self) -> tuple[str, ...]:
        """The experiment's figure columns, then the run's times."""
        i, j = self.columns.index(STATUS[-1]), self.columns.index(TAIL[0])
        times = tuple(c for c in ("seconds", "cpu_seconds") if c in self.columns)
        return (*self.columns[i + 1 : j], *times)

    @property
    def ok(self) -> list[dict[str, str]]:
        return [r for r in self.rows if r["status"] == "ok"]


def read_results(path: str | Path) -> Results:
    """A results table (an incomplete last line, from an interrupted write, is left out)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"{path}: cannot read the results table: {exc.strerror}") from None
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    lines = list(csv.reader(text.splitlines()))
    if not lines or not {*HEAD, *STATUS, TAIL[0]} <= set(lines[0]):
        raise SweepError(f"{path}: not a predinav sweep results table")
    cols = tuple(lines[0])
    return Results(path, cols, [dict(zip(cols, v, strict=True)) for v in lines[1:]])


def _number(text: str) -> float:
    """A figure cell as a number: booleans count 1 and 0 (a rate), empty is NaN."""
    if text in ("True", "False"):
        return float(text == "True")
    if text == "":
        return math.nan
    try:
        return float(text)
    except ValueError:
        return math.nan


def _sorted_values(values: list[str]) -> list[str]:
    unique = list(dict.fromkeys(values))
    try:
        return sorted(unique, key=float)
    except ValueError:
        return sorted(unique)


@dataclass(frozen=True)
class Summary:
    """A figure's mean, standard deviation and count over the runs of each (hue, x) value."""

    x: str
    y: str
    hue: str | None
    x_values: list[str]
    hue_values: list[str]
    mean: np.ndarray
    """(H, X)"""
    std: np.ndarray
    """(H, X), over the runs (0 for one run)"""
    n: np.ndarray
    """(H, X) runs with a value"""
    samples: dict[tuple[int, int], np.ndarray]
    """The runs' values per (hue, x) index."""
    left_out: int
    """Failed runs, not counted."""

    @property
    def numeric_x(self) -> bool:
        try:
            [float(v) for v in self.x_values]
        except ValueError:
            return False
        return True


def summarise(results: Results, x: str, y: str, hue: str | None = None) -> Summary:
    """Group the finished runs by ``x`` (and ``hue``) and summarise ``y`` over each group."""
    for name, allowed, what in ((x, results.parameters, "--x"), (y, results.figures, "--y")):
        if name not in allowed:
            raise SweepError(
                f"{results.path}: {what} {name!r} is not a column of the table "
                f"(one of: {', '.join(allowed)})"
            )
    if hue is not None and hue not in results.parameters:
        raise SweepError(
            f"{results.path}: --hue {hue!r} is not a parameter column "
            f"(one of: {', '.join(results.parameters)})"
        )
    rows = results.ok
    if not rows:
        raise SweepError(f"{results.path}: no finished run to plot")
    xs = _sorted_values([r[x] for r in rows])
    hs = _sorted_values([r[hue] for r in rows]) if hue else [""]
    shape = (len(hs), len(xs))
    mean, std, n = np.full(shape, np.nan), np.full(shape, np.nan), np.zeros(shape, dtype=int)
    samples = {}
    for h, hv in enumerate(hs):
        for i, xv in enumerate(xs):
            vals = np.array(
                [_number(r[y]) for r in rows if r[x] == xv and (hue is None or r[hue] == hv)]
            )
            vals = vals[np.isfinite(vals)]
            samples[(h, i)] = vals
            n[h, i] = vals.size
            if vals.size:
                mean[h, i] = float(np.mean(vals))
                std[h, i] = float(np.std(vals))
    return Summary(x, y, hue, xs, hs, mean, std, n, samples, len(results.rows) - len(rows))
