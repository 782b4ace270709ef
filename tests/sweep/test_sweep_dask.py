"""Sweeps on a Dask LocalCluster of 2 worker processes: the same figures as the runs done one by
one, every row exactly once when a worker is killed mid-sweep, and resume after an interrupt."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from predinav.experiments.drift import DriftConfig, run_one
from predinav.model.params import GridModuleParams, NavigatorParams
from predinav.parallel import DaskExecutor
from predinav.sweep import load_spec, run_sweep
from predinav.sweep.experiments import DRIFT_FIGURES
from predinav.sweep.results import read_results

SMOKE = Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "smoke.toml"


@pytest.fixture(scope="module")
def executor():
    with DaskExecutor(workers=2, retries=1) as ex:
        yield ex


@pytest.fixture(scope="module")
def reference() -> dict[tuple[float, int], dict]:
    """The smoke sweep's runs one by one, in this process, through the experiment itself."""
    out = {}
    for spacing in (0.2, 0.3):
        params = replace(NavigatorParams(), grid_modules=(GridModuleParams(spacing=spacing),))
        for seed in (0, 1):
            config = DriftConfig(scenario="corridor", runs=1, max_steps=300, params=params)
            out[(spacing, seed)] = run_one(config, seed).to_json()
    return out


def _check_against(path: Path, reference: dict) -> None:
    rows = read_results(path).rows
    assert len(rows) == len(reference) == len({r["point"] for r in rows})
    for row in rows:
        assert row["status"] == "ok", row["error"]
        ref = reference[(float(row["grid_modules.0.spacing"]), int(row["seed"]))]
        for name in DRIFT_FIGURES:
            want = ref[name]
            got = row[name]
            if isinstance(want, bool):
                assert got == str(want), name
            elif want is None:
                assert got == "", name
            else:
                assert type(want)(got) == want, name  # exactly: floats are written by repr


def test_sweep_on_two_workers_gives_the_runs_one_by_one(executor, reference, tmp_path) -> None:
    out = tmp_path / "smoke.csv"
    report = run_sweep(load_spec(SMOKE), out, executor)
    assert (report.ok, report.failed, report.workers) == (4, 0, 2)
    _check_against(out, reference)
    assert len({r["worker"] for r in read_results(out).rows}) == 2  # both workers ran


def test_a_worker_killed_mid_sweep_loses_no_row_and_doubles_none(
    executor, reference, tmp_path
) -> None:
    client = executor.client
    killed: dict[str, object] = {}

    def kill_a_busy_worker(row: dict) -> None:
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "no worker was running a point when the first row came"
        pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.update(worker=busy[0], pid=pid, rows=len(read_results(out).rows))

    out = tmp_path / "killed.csv"
    report = run_sweep(load_spec(SMOKE), out, executor, on_row=kill_a_busy_worker)
    assert killed and report.failed == 0 and report.ok == 4
    _check_against(out, reference)
    # every row after the kill, the killed process's point among them, came from another one
    later = read_results(out).rows[killed["rows"] :]
    assert len(later) == 4 - killed["rows"] >= 1
    assert all(not r["worker"].endswith(f":{killed['pid']}") for r in later)


def test_an_interrupted_sweep_resumes_with_the_missing_points_only(
    executor, reference, tmp_path
) -> None:
    out = tmp_path / "resume.csv"
    spec = load_spec(SMOKE)

    def interrupt_after_two(row: dict) -> None:
        if len(read_results(out).rows) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, executor, on_row=interrupt_after_two)
    before = out.read_bytes()
    assert before.count(b"\n") == 3  # the header and two whole rows
    report = run_sweep(spec, out, executor)
    assert (report.skipped, report.ran) == (2, 2)
    assert out.read_bytes().startswith(before)  # the finished rows are kept as they were
    _check_against(out, reference)


def test_ctrl_c_on_the_command_leaves_whole_rows(executor, tmp_path) -> None:
    spec = tmp_path / "longer.toml"
    # runs long enough (2,000 steps, about a second each) that the interrupt, sent once the
    # first row is written, lands well before the last one, on a loaded machine too
    text = SMOKE.read_text().replace("seeds = [0, 1]", 'seeds = "0-3"')
    spec.write_text(text.replace("max_steps = 300", "max_steps = 2000"))
    out = tmp_path / "ctrl-c.csv"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    # A test runner started in the background by a shell without job control (`cmd &` in a
    # script) ignores SIGINT, and so would the command it starts: as a terminal's Ctrl-C
    # reaches a command in the foreground, the command here starts with Python's own handler.
    interactive = (
        "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
        "sys.argv[0] = 'predinav'; runpy.run_module('predinav', run_name='__main__')"
    )
    # one worker: the cheapest cluster the command can be interrupted on
    proc = subprocess.Popen(
        [sys.executable, "-c", interactive, "sweep", str(spec), "--out", str(out),
         "--workers", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and out.read_bytes().count(b"\n") >= 2:  # the first row is written
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    with open(out, newline="") as f:
        lines = list(csv.reader(f))
    assert out.read_bytes().endswith(b"\n")
    assert all(len(line) == len(lines[0]) for line in lines)
    done = len(lines) - 1
    assert 1 <= done < 8
    report = run_sweep(load_spec(spec), out, executor)
    assert (report.skipped, report.ran) == (done, 8 - done)
    rows = read_results(out).rows
    assert len(rows) == 8 == len({r["point"] for r in rows})
