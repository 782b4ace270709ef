"""The drift run's rate over time and memory per place cell (large worlds are judged by them)."""

import dataclasses

import numpy as np
import pytest

from predinav.experiments.common import explore
from predinav.experiments.drift import summarise_run


def test_rates_by_tenth_from_known_step_times_and_context_bytes():
    rec = explore("corridor", seed=0, max_steps=301)
    # steps every 10 ms for the first half, every 20 ms for the second
    t = np.concatenate([np.arange(151) * 0.01, 1.5 + np.arange(1, 151) * 0.02])
    rates = dataclasses.replace(rec, step_times=t).rates_by_tenth()
    assert len(rates) == 10
    np.testing.assert_allclose(rates[:5], 100.0, rtol=1e-9)
    np.testing.assert_allclose(rates[5:], 50.0, rtol=1e-9)
    run = summarise_run(rec)
    assert len(run.steps_per_s_by_tenth) == 10 and all(r > 0 for r in run.steps_per_s_by_tenth)
    # the stored contexts: int8 types, float64 positions and counts per cue
    cues = sum(len(rec.graph[c]) for c in rec.graph.ids)
    assert run.context_bytes_per_place_cell == round(cues * (1 + 16 + 8) / len(rec.graph), 1)
    assert set(run.to_json()) >= {"steps_per_s_by_tenth", "context_bytes_per_place_cell"}


def test_errors_are_over_the_steps_with_a_global_estimate_and_the_share_is_reported():
    rec = explore("corridor", seed=0, max_steps=200)
    run = summarise_run(rec)
    assert run.global_estimate_pct == 100.0
    est = rec.global_estimate.copy()
    est[50:200] = np.nan  # the last 150 of 200 steps in a fragment the map frame cannot place
    lost = summarise_run(dataclasses.replace(rec, global_estimate=est))
    assert lost.global_estimate_pct == 25.0
    err = np.hypot(*(rec.global_estimate[:50, :2] - rec.ground_truth[:50, :2]).T)
    assert lost.mean_error_bu == pytest.approx(float(np.mean(err)), rel=1e-12)
    assert lost.to_json()["global_estimate_pct"] == 25.0
