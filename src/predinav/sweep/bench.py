"""The throughput of a sweep on 1 and on N workers: runs per minute, and the speed-up.

Each worker count gets a fresh ``LocalCluster`` and a fresh table; every worker first runs a
three-step drift run (imports, the compiled kernels' cache, a scenario), so that the timed part
is the sweep alone. The load average of the machine is recorded before and after: on a shared
machine the figures depend on what else runs.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from predinav.sweep.runner import SweepReport, run_sweep
from predinav.sweep.spec import Point, SweepSpec
from predinav.sweep.table import TAIL


def warm_up() -> int:
    """Load what a first run loads (predinav, the compiled kernels' cache, a scenario) by a
    three-step drift run; returns the process id."""
    from predinav.sweep.runner import run_point

    run_point(Point("drift", "corridor", 0, (), max_steps=3))
    return os.getpid()


@dataclass(frozen=True)
class BenchRun:
    workers: int
    startup_s: float
    """Starting the cluster and warming up the workers (not in the throughput)."""
    report: SweepReport


@dataclass(frozen=True)
class BenchResult:
    spec: str
    runs: list[BenchRun]
    """Every timed sweep, in the order run (the worker counts alternate, ``repeat`` rounds)."""
    identical: bool
    """Whether every run's figures were the same in every sweep."""
    load_before: tuple[float, float, float]
    load_after: tuple[float, float, float]
    cpus: int

    @property
    def workers(self) -> list[int]:
        return list(dict.fromkeys(b.workers for b in self.runs))

    def best(self, workers: int) -> BenchRun:
        """The fastest sweep on ``workers`` workers (the least disturbed by other work)."""
        return max(
            (b for b in self.runs if b.workers == workers), key=lambda b: b.report.runs_per_minute
        )

    @property
    def speedup(self) -> float:
        """Best runs per minute on the last worker count over the best on the first."""
        first, last = self.workers[0], self.workers[-1]
        return self.best(last).report.runs_per_minute / self.best(first).report.runs_per_minute

    def text(self) -> str:
        lines = [f"sweep bench: {self.spec}, {self.runs[0].report.points} runs per sweep"]
        lines.append(
            f"{'workers':>7} {'wall s':>8} {'runs/min':>9} {'CPU s/run':>9} {'CPUs had':>8} "
            f"{'startup s':>9}"
        )
        for b in self.runs:
            r = b.report
            lines.append(
                f"{b.workers:>7} {r.wall_s:>8.1f} {r.runs_per_minute:>9.1f} "
                f"{r.cpu_s / r.ran:>9.2f} {r.cpu_s / r.wall_s:>8.2f} {b.startup_s:>9.1f}"
            )
        w0, w1 = self.workers[0], self.workers[-1]
        lines.append(
            f"speed-up {w1} vs {w0} workers (best of each): {self.speedup:.2f} x; figures "
            f"identical: {self.identical}; {self.cpus} CPUs, load average "
            f"{self.load_before[0]:.2f} before, {self.load_after[0]:.2f} after (1 min). "
            "CPUs had: the runs' CPU time over the wall time (below the worker count, other "
            "work on the machine took the rest)."
        )
        return "\n".join(lines)


def _figures(path: Path) -> dict[str, tuple[str, ...]]:
    from predinav.sweep.results import read_results

    res = read_results(path)
    keep = [c for c in res.figures if c not in TAIL]
    return {r["point"]: tuple(r[c] for c in (*keep, "status", "error")) for r in res.rows}


def measure_throughput(
    spec: SweepSpec,
    folder: str | Path,
    workers: tuple[int, ...] = (1, 2),
    repeat: int = 1,
    stream: TextIO | None = None,
) -> BenchResult:
    """Run the whole of ``spec`` once per worker count, ``repeat`` rounds with the counts
    alternating (so that a change in the machine's load falls on both), into fresh tables
    ``folder/bench-Nw-R.csv``, and compare the throughputs and the figures."""
    from predinav.parallel import DaskExecutor

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    runs, tables = [], []
    for r in range(repeat):
        for n in workers:
            table = folder / f"bench-{n}w-{r}.csv"
            table.unlink(missing_ok=True)
            t0 = time.perf_counter()
            with DaskExecutor(workers=n, retries=spec.retries) as ex:
                ex.client.run(warm_up)
                startup = time.perf_counter() - t0
                report = run_sweep(spec, table, ex, stream=stream)
            runs.append(BenchRun(n, startup, report))
            tables.append(_figures(table))
    identical = all(t == tables[0] for t in tables[1:])
    return BenchResult(spec.source, runs, identical, load_before, os.getloadavg(), os.cpu_count())
