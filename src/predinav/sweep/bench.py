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
    identical: bool
    """Whether every run's figures were the same on every worker count."""
    load_before: tuple[float, float, float]
    load_after: tuple[float, float, float]
    cpus: int

    @property
    def speedup(self) -> float:
        """Runs per minute on the last worker count over the first."""
        first, last = self.runs[0].report, self.runs[-1].report
        return last.runs_per_minute / first.runs_per_minute

    def text(self) -> str:
        lines = [f"sweep bench: {self.spec}, {self.runs[0].report.points} runs each"]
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
        w0, w1 = self.runs[0].workers, self.runs[-1].workers
        lines.append(
            f"speed-up {w1} vs {w0} workers: {self.speedup:.2f} x (CPUs had: the runs' CPU "
            "time over the wall time; below the worker count, other work took the rest); "
            "figures identical: "
            f"{self.identical}; {self.cpus} CPUs, load average {self.load_before[0]:.2f} before, "
            f"{self.load_after[0]:.2f} after (1 min)"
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
    stream: TextIO | None = None,
) -> BenchResult:
    """Run the whole of ``spec`` once per worker count (tables ``folder/bench-Nw.csv``, made
    afresh) and compare the throughputs and the figures."""
    from predinav.parallel import DaskExecutor

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    runs, tables = [], []
    for n in workers:
        table = folder / f"bench-{n}w.csv"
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
