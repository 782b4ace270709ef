"""The results table: whole rows only, exact floats, resume, failed runs kept with their error."""

from __future__ import annotations

import io
import math
import textwrap

import numpy as np
import pandas as pd
import pytest

from predinav.errors import SweepError
from predinav.parallel import InlineExecutor
from predinav.sweep import ResultsTable, load_spec, run_point, run_sweep
from predinav.sweep.progress import Progress
from predinav.sweep.results import read_results, summarise
from predinav.sweep.table import columns

COLS = columns(("a.b",), ("x", "flag"))


def _row(point: str, x, flag=True, status="ok", error=None) -> dict:
    return {"experiment": "drift", "point": point, "scenario": "loop", "seed": 0, "a.b": 0.3,
            "status": status, "error": error, "x": x, "flag": flag, "seconds": 1.0,
            "cpu_seconds": 0.9, "worker": "w:1", "predinav_version": "0",
            "finished_at": "t"}  # fmt: skip


def test_rows_read_back_exactly_by_pandas(tmp_path) -> None:
    path = tmp_path / "r.csv"
    values = [0.1 + 0.2, 1 / 3, math.pi * 1e-9, None]
    with ResultsTable(path, COLS) as t:
        for k, v in enumerate(values):
            t.append(_row(f"p{k}", v, error="Boom: a, b\nsecond line" if v is None else None))
    df = pd.read_csv(path)
    assert list(df.columns) == list(COLS) and len(df) == len(values)
    assert df["x"].iloc[:3].tolist() == values[:3]  # repr round-trips every float
    assert np.isnan(df["x"].iloc[3])
    assert df["flag"].dtype == bool and df["flag"].all()
    assert df["error"].iloc[3] == "Boom: a, b | second line"
    assert path.read_text().count("\n") == 1 + len(values)  # one line per row


def test_an_incomplete_last_line_is_cut_off_and_its_point_is_missing(tmp_path) -> None:
    path = tmp_path / "r.csv"
    with ResultsTable(path, COLS) as t:
        t.append(_row("p0", 1.0))
        t.append(_row("p1", 2.0))
    whole = path.read_bytes()
    path.write_bytes(whole[:-7])  # the write of p1's row was interrupted
    with ResultsTable(path, COLS) as t:
        assert t.repaired > 0
        assert t.done() == {"p0"}
        t.append(_row("p1", 2.0))
    assert path.read_bytes() == whole


def test_a_table_of_another_sweep_is_refused(tmp_path) -> None:
    path = tmp_path / "r.csv"
    ResultsTable(path, COLS).close()
    with pytest.raises(SweepError, match="other columns"):
        ResultsTable(path, columns(("a.c",), ("x", "flag")))


SPEC = """
experiment = "drift"
scenarios = ["generate:nokind:4", "corridor"]
seeds = [0]
max_steps = 40
"""


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path) -> None:
    spec_path = tmp_path / "s.toml"
    spec_path.write_text(textwrap.dedent(SPEC))
    spec = load_spec(spec_path)
    out = tmp_path / "r.csv"
    stream = io.StringIO()
    report = run_sweep(spec, out, InlineExecutor(), stream=stream)
    assert (report.ok, report.failed) == (1, 1)
    rows = {r["scenario"]: r for r in read_results(out).rows}
    bad = rows["generate:nokind:4"]
    assert bad["status"] == "failed" and "ScenarioError" in bad["error"]
    assert bad["mean_error_bu"] == "" and rows["corridor"]["status"] == "ok"
    assert "failed generate:nokind:4 seed 0: ScenarioError" in stream.getvalue()
    # the same command again runs nothing; --retry-failed runs the failed point only
    assert run_sweep(spec, out, InlineExecutor(), stream=stream).ran == 0
    again = run_sweep(spec, out, InlineExecutor(), retry_failed=True, stream=stream)
    assert (again.ran, again.skipped) == (1, 1)
    assert sorted(r["scenario"] for r in read_results(out).rows) == sorted(rows)


def test_run_point_reports_the_experiments_figures(tmp_path) -> None:
    from dataclasses import replace

    from predinav.experiments.drift import DriftConfig, run_one
    from predinav.model.params import GridModuleParams, NavigatorParams

    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC.replace('"generate:nokind:4", ', "") +
                         '[grid]\n"grid_modules.0.spacing" = [0.2]\n')  # fmt: skip
    (point,) = load_spec(spec_path).points()
    row = run_point(point)
    params = replace(NavigatorParams(), grid_modules=(GridModuleParams(spacing=0.2),))
    ref = run_one(DriftConfig(scenario="corridor", runs=1, max_steps=40, params=params), 0)
    assert row["status"] == "ok" and row["steps"] == 40
    assert row["mean_error_bu"] == ref.mean_error_bu and row["place_cells"] == ref.place_cells


def test_summary_means_and_spreads_over_seeds(tmp_path) -> None:
    path = tmp_path / "r.csv"
    with ResultsTable(path, COLS) as t:
        for k, (ab, x) in enumerate([(0.3, 1.0), (0.3, 3.0), (0.1, 5.0), (0.1, 9.0)]):
            t.append({**_row(f"p{k}", x), "a.b": ab, "seed": k})
        t.append({**_row("bad", None, status="failed", error="E"), "a.b": 0.1})
    s = summarise(read_results(path), "a.b", "x")
    assert s.x_values == ["0.1", "0.3"]
    assert s.mean[0].tolist() == [7.0, 2.0] and s.std[0].tolist() == [2.0, 1.0]
    assert s.n[0].tolist() == [2, 2] and s.left_out == 1
    assert summarise(read_results(path), "a.b", "flag").mean[0].tolist() == [1.0, 1.0]
    with pytest.raises(SweepError, match="--y 'nope' is not a column"):
        summarise(read_results(path), "a.b", "nope")


def test_progress_counts_and_plain_lines_off_a_terminal() -> None:
    stream = io.StringIO()
    p = Progress(3, skipped=2, stream=stream, every=1e9)
    p.start()
    p.update(True)
    p.update(False, "ValueError: x", "loop seed 1")
    p.update(True)
    p.close()
    lines = stream.getvalue().splitlines()
    assert lines[0] == "sweep: 0 done, 0 failed, 3 left, ETA ? (2 already in the table)"
    assert lines[1] == "sweep: failed loop seed 1: ValueError: x"
    assert lines[2].startswith("sweep: 1 done, 1 failed, 1 left, ETA ")
    assert lines[-1].startswith("sweep: 2 done, 1 failed, 0 left, ETA 0s")
    assert len(lines) == 4  # throttled: nothing between failures and the end


def test_the_plots_draw_the_summary(tmp_path) -> None:
    from predinav.cli import main
    from predinav.plotting.sweep import plot_sweep, plot_sweep_heatmap

    path = tmp_path / "r.csv"
    with ResultsTable(path, columns(("a.b", "c"), ("x",))) as t:
        k = 0
        for ab in (0.1, 0.3):
            for c in ("p", "q"):
                for seed, x in enumerate((1.0, 2.0 + 10 * ab)):
                    row = {**_row(f"p{k}", x), "a.b": ab, "c": c, "seed": seed}
                    row.pop("flag")
                    t.append(row)
                    k += 1
    s = summarise(read_results(path), "a.b", "x", hue="c")
    fig, ax = plot_sweep(s)
    (line_p, line_q) = ax.get_lines()
    assert line_p.get_xdata().tolist() == [0.1, 0.3]
    assert line_p.get_ydata().tolist() == pytest.approx([2.0, 3.0])
    assert line_q.get_label() == "c = q"
    fig, ax = plot_sweep_heatmap(s)
    assert np.array_equal(ax.get_images()[0].get_array(), s.mean)
    png = tmp_path / "h.png"
    assert main(["sweep", "plot", str(path), "--x", "a.b", "--y", "x", "--hue", "c",
                 "--heatmap", "--out", str(png)]) == 0  # fmt: skip
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    two = tmp_path / "two.png"
    assert main(["sweep", "plot", str(path), "--x", "a.b", "--y", "x,seconds", "--log-y",
                 "--out", str(two)]) == 0  # fmt: skip
    width = int.from_bytes(two.read_bytes()[16:20], "big")  # the PNG header's width
    assert width == 2 * 7 * 120  # two 7-inch panels at 120 dpi
    assert main(["sweep", "plot", str(path), "--x", "nope", "--y", "x"]) == 1


def test_progress_redraws_one_line_on_a_terminal() -> None:
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream = Terminal()
    p = Progress(4, stream=stream, width=8)
    p.start()
    p.update(True)
    p.update(True)
    p.close()
    frames = stream.getvalue().split("\r\033[K")
    assert frames[-1].startswith("sweep [####....] 2 done, 0 failed, 2 left, ETA ")
    assert stream.getvalue().count("\n") == 1  # one line redrawn, ended once


def test_the_bench_compares_the_best_sweep_of_each_worker_count() -> None:
    from predinav.sweep.bench import BenchResult, BenchRun
    from predinav.sweep.runner import SweepReport

    def run(workers: int, wall: float) -> BenchRun:
        return BenchRun(workers, 1.0, SweepReport(8, 0, 8, 0, wall, 8.0, 7.5, workers))

    # the first 1-worker sweep was disturbed (40 s); the best 1-worker sweep took 20 s
    runs = [run(1, 40.0), run(2, 12.0), run(1, 20.0), run(2, 11.0)]
    result = BenchResult("s.toml", runs, True, (1.0, 1.0, 1.0), (2.0, 1.0, 1.0), 2)
    assert result.workers == [1, 2]
    assert result.best(1).report.wall_s == 20.0 and result.best(2).report.wall_s == 11.0
    assert result.speedup == pytest.approx(20.0 / 11.0)
    assert runs[0].report.runs_per_minute == pytest.approx(12.0)
    assert "speed-up 2 vs 1 workers (best of each): 1.82 x" in result.text()
