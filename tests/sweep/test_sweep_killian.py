"""A killian point runs the Killian experiment on the first scans of the log, with its overrides."""

from __future__ import annotations

from functools import partial

import pytest

from predinav.experiments import killian
from predinav.sweep import parse_spec, run_point

N = 40


@pytest.fixture
def fast_log(monkeypatch, tmp_path):
    """The log loaded as the other Killian tests load it: a private cache, the Gauss-Newton
    reference (the default solver on the whole graph takes minutes)."""
    load = partial(killian.load_killian, cache_dir=tmp_path, method="gauss-newton")
    monkeypatch.setattr(killian, "load_killian", lambda scans, cache_dir=None: load(scans=scans))
    return load(scans=N)


def test_a_killian_point_is_the_experiment_on_its_scans(fast_log) -> None:
    spec = parse_spec(
        {"experiment": "killian", "scans": N, "params": {"graph": {"recognition": False}}}
    )
    (point,) = spec.points()
    assert (point.scenario, point.seed) == ("killian", None)
    row = run_point(point)
    assert row["status"] == "ok", row["error"]
    params = killian.building_params()
    from dataclasses import replace

    params = replace(params, graph=replace(params.graph, recognition=False))
    s = killian.run(killian.KillianConfig(scans=N, params=params), log=fast_log).summary()
    assert row["scans"] == N and row["place_cells"] == s["place_cells"]
    assert row["rpe_trans_pct"] == s["model"]["rpe_trans_pct"]
    assert row["ate_rmse_m"] == s["model"]["ate_rmse_m"]
    assert row["closures_found"] == s["model"]["loop_closures"]["found"] == 0  # recognition off
