"""Run a sweep: every point not yet in the results table, on an executor, one row as each ends.

Nothing lost, nothing twice: a row is written (and synced) as soon as its run has finished, the
points already in the table are skipped, a run that raises is recorded as failed with its error
and the sweep goes on, and a worker that dies has its run moved elsewhere by the executor.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TextIO

from predinav import __version__
from predinav.parallel import Executor
from predinav.sweep.experiments import EXPERIMENTS
from predinav.sweep.progress import Progress
from predinav.sweep.spec import Point, SweepSpec
from predinav.sweep.table import ResultsTable, columns


def _one_line(exc: BaseException) -> str:
    text = " | ".join(str(exc).splitlines()) or "(no message)"
    return f"{type(exc).__name__}: {text}"


def run_point(point: Point) -> dict:
    """One run, where it is sent: its status, error, figures, seconds and worker. A run that
    raises is reported as failed with its error, not raised: the sweep goes on."""
    exp = EXPERIMENTS[point.experiment]
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        figures = exp.run(exp.build(point), point)
        status, error = "ok", None
    except Exception as exc:  # recorded in the table with the run, never dropped
        figures, status, error = dict.fromkeys(exp.figures), "failed", _one_line(exc)
    return {
        "status": status,
        "error": error,
        **figures,
        "seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - c0,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def _label(point: Point) -> str:
    values = ", ".join(f"{p}={v!r}" for p, v in point.values)
    motion = f" ({point.motion})" if point.motion else ""
    return f"{point.scenario}{motion} seed {point.seed}" + (f" ({values})" if values else "")


@dataclass(frozen=True)
class SweepReport:
    """What a session of a sweep did."""

    points: int
    """Points of the spec."""
    skipped: int
    """Already in the table when the session started."""
    ok: int
    failed: int
    wall_s: float
    """Wall time from the first submission to the last row."""
    run_s: float
    """Sum of the runs' own (wall) times."""
    cpu_s: float
    """Sum of the runs' CPU times: on a machine shared with other work, the runs get less CPU
    than wall time, and ``cpu_s / wall_s`` is how many CPUs the sweep had in effect."""
    workers: int

    @property
    def ran(self) -> int:
        return self.ok + self.failed

    @property
    def runs_per_minute(self) -> float:
        return 60.0 * self.ran / self.wall_s if self.wall_s > 0 else float("nan")

    def text(self) -> str:
        rate = f", {self.runs_per_minute:.1f} runs/min" if self.ran else ""
        busy = (
            f"; runs busy {self.run_s / self.wall_s:.2f} x the wall time, on a CPU "
            f"{self.cpu_s / self.wall_s:.2f} x"
            if self.ran
            else ""
        )
        return (
            f"sweep: {self.ran} runs ({self.ok} ok, {self.failed} failed) in {self.wall_s:.1f} s "
            f"on {self.workers} workers{rate}{busy}; {self.skipped} of {self.points} points "
            "were already in the table"
        )


def sweep_columns(spec: SweepSpec) -> tuple[str, ...]:
    return columns(spec.parameters, spec.figures)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    executor: Executor,
    *,
    retry_failed: bool = False,
    stream: TextIO | None = None,
    on_row: Callable[[dict], None] | None = None,
) -> SweepReport:
    """Run the points of ``spec`` missing from the table at ``out`` on ``executor``.

    ``retry_failed``: run the failed points again (their old rows are removed first).
    ``on_row(row)`` is called after each row is written. Ctrl-C stops the sweep between two
    rows' writes at the latest; the table then holds every finished row.
    """
    points = spec.points()
    with ResultsTable(out, sweep_columns(spec)) as table:
        if retry_failed:
            table.drop(table.done() - table.done(failed_too=False))
        done = table.done()
        todo = [p for p in points if p.id not in done]
        progress = Progress(len(todo), len(points) - len(todo), stream)
        progress.start()
        ok = failed = 0
        run_s = cpu_s = 0.0
        t0 = time.perf_counter()
        try:
            for outcome in executor.as_completed(run_point, todo):
                point = todo[outcome.index]
                if outcome.error is not None:  # the worker died too often, or Dask failed
                    result = {
                        "status": "failed",
                        "error": _one_line(outcome.error),
                        **dict.fromkeys(spec.figures),
                        "seconds": None,
                        "cpu_seconds": None,
                        "worker": None,
                    }
                else:
                    result = outcome.value
                row = {
                    "experiment": point.experiment,
                    "point": point.id,
                    "scenario": point.scenario,
                    "seed": point.seed,
                    **({"motion": point.motion} if point.motion is not None else {}),
                    **dict(point.values),
                    **result,
                    "predinav_version": __version__,
                    "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
                }
                table.append(row)
                is_ok = row["status"] == "ok"
                ok, failed = ok + is_ok, failed + (not is_ok)
                run_s += row["seconds"] or 0.0
                cpu_s += row["cpu_seconds"] or 0.0
                progress.update(is_ok, row["error"], _label(point))
                if on_row is not None:
                    on_row(row)
        finally:
            progress.close()
        return SweepReport(
            len(points), len(points) - len(todo), ok, failed, time.perf_counter() - t0, run_s,
            cpu_s, executor.workers,
        )  # fmt: skip
