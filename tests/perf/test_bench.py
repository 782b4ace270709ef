"""``predinav bench --quick --json`` in-process: every key of issue 5 is there, the fast search
agrees with the reference. No timing is asserted (machines are noisy)."""

import json
import math

from predinav.cli import main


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
    assert set(data["recognition"]) == {"100", "1000", "10000"}
    for n, rec in data["recognition"].items():
        assert rec["query_ms"] > 0, n
        assert 0.0 <= rec["recall_at_1"] <= 1.0
    assert data["memory"]["bytes_per_place_cell"] > 0
    assert data["memory"]["peak_traced_bytes_10000"] > 0
    assert data["cache"]["second_process_ms"] > 0
    for key in ("cpu", "cores", "python", "numpy", "numba"):
        assert data["machine"][key]
