"""``predinav bench --quick --json`` in-process: every key is there, the fast search agrees with
the reference, the RatInABox anchor is measured beside the step. No timing is asserted (machines
are noisy)."""

import json
import math
import sys

import numpy as np
import pytest

from predinav.bench import BenchConfig, bench_step, format_table
from predinav.bench.peers import RATINABOX_MISSING, ratinabox_rate, ratio_to_peer
from predinav.cli import main
from predinav.errors import PredinavError


def test_bench_quick_json_has_every_key(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "speedup" in table and "recall@1" in table
    data = json.loads(out.read_text())
    kernel = data["kernel"]
    for key in ("reference_ms", "fast_ms", "speedup", "max_score_diff"):
        assert isinstance(kernel[key], float) and math.isfinite(kernel[key]) and kernel[key] >= 0
    assert kernel["argmax_agrees"] is True
    assert kernel["speedup"] == kernel["reference_ms"] / kernel["fast_ms"]
    assert data["step"]["steps_per_s"] > 0 and 0 < data["step"]["model_share"] <= 1
    # the RatInABox anchor, measured in the same run (the test extras install RatInABox)
    peer = data["peers"]["ratinabox_steps_per_s"]
    assert peer > 0 and data["peers"]["ratinabox_updates"] == BenchConfig.quick().ratinabox_updates
    assert data["step"]["ratio_to_ratinabox"] == data["step"]["steps_per_s"] / peer
    assert "ratio to ratinabox" in table and "ratinabox updates per s" in table
    assert set(data["recognition"]) == {"100", "1000", "10000"}
    for n, rec in data["recognition"].items():
        assert rec["query_ms"] > 0, n
        assert 0.0 <= rec["recall_at_1"] <= 1.0
    assert data["memory"]["bytes_per_place_cell"] > 0
    assert data["memory"]["peak_traced_bytes_10000"] > 0
    assert data["cache"]["second_process_ms"] > 0
    relax = data["relaxation"]
    assert {"1000", "10000"} <= set(relax) and "relaxation per closure" in table
    for n in ("1000", "10000"):
        assert relax[n]["scipy_per_closure_s"] > 0
        assert relax[n]["gtsam_per_closure_s"] is None  # quick: GTSAM not timed
    for key in ("cpu", "cores", "python", "numpy", "numba"):
        assert data["machine"][key]
    # each compiled path beside its reference, on the same inputs, with the same output
    for name in ("place_cell_activity", "shortest_paths", "scan_cues"):
        fp = data["fast_paths"][name]
        assert fp["equal"] is True, name
        assert fp["reference_ms"] > 0 and fp["fast_ms"] > 0, name
        assert fp["speedup"] == fp["reference_ms"] / fp["fast_ms"]
    assert "fast paths" in table and "gate, 1,000 place cells" in table


def test_tiny_step_and_ratinabox_anchor_give_a_positive_ratio():
    cfg = BenchConfig(steps=3, ratinabox_updates=20)
    step = bench_step(cfg)
    assert step["warm_up_s"] > 0 and step["place_cells"] >= 1  # an untimed pass came first
    before = np.random.get_state()  # noqa: NPY002 - RatInABox's generator must be given back
    peers = ratinabox_rate(cfg.ratinabox_updates, cfg.seed)
    after = np.random.get_state()  # noqa: NPY002
    assert before[0] == after[0] and np.array_equal(before[1], after[1]) and before[2:] == after[2:]
    assert peers["ratinabox_steps_per_s"] > 0 and peers["ratinabox_updates"] == 20
    ratio = ratio_to_peer(step["steps_per_s"], peers["ratinabox_steps_per_s"])
    assert ratio > 0 and ratio == step["steps_per_s"] / peers["ratinabox_steps_per_s"]


def test_without_ratinabox_the_anchor_is_null_with_a_note(monkeypatch):
    monkeypatch.setitem(sys.modules, "ratinabox", None)  # import ratinabox now raises
    peers = ratinabox_rate(10, 0)
    assert peers["ratinabox_steps_per_s"] is None and peers["note"] == RATINABOX_MISSING
    assert ratio_to_peer(500.0, peers["ratinabox_steps_per_s"]) is None
    assert ratio_to_peer(500.0, 250.0) == 2.0


def test_the_table_says_n_a_without_a_peer():
    kernel = dict.fromkeys(
        ("reference_ms", "fast_ms", "fast_full_ms", "fast_first_call_ms", "speedup",
         "max_score_diff"), 1.0)  # fmt: skip
    kernel["argmax_agrees"] = True
    result = {
        "machine": dict.fromkeys(("cpu", "cores", "load_average", "python", "numpy", "numba"), "x"),
        "kernel": kernel,
        "step": {"steps_per_s": 500.0, "model_share": 0.9, "ratio_to_ratinabox": None,
                 "warm_up_s": 1.0},
        "peers": {"ratinabox_steps_per_s": None, "note": RATINABOX_MISSING},
        "recognition": {},
        "memory": {"bytes_per_place_cell": 1.0, "peak_traced_bytes_10000": 1.0},
        "cache": {},
    }
    table = format_table(result)
    assert table.count("n/a") == 2 and RATINABOX_MISSING in table


def test_bench_config_rejects_non_positive_counts():
    with pytest.raises(PredinavError, match="ratinabox_updates"):
        BenchConfig(ratinabox_updates=0)
    with pytest.raises(PredinavError, match="steps"):
        BenchConfig(steps=-1)
