"""The report of ``predinav bench``: a table for people and the JSON of every figure."""

from __future__ import annotations

import json
import math

import numpy as np


def format_table(result: dict) -> str:
    """The result as a table for people."""
    k, s, m, c = result["kernel"], result["step"], result["memory"], result["cache"]
    peers = result.get("peers", {})
    mach = result["machine"]
    lines = [
        f"machine   {mach['cpu']}, {mach['cores']} cores, load {mach['load_average']}, "
        f"python {mach['python']}, numpy {mach['numpy']}, numba {mach['numba']}",
        "",
        f"{'kernel (360 x 121)':<28}{'value':>14}",
        f"{'  reference ms':<28}{k['reference_ms']:>14.1f}",
        f"{'  fast ms (search, B&B)':<28}{k['fast_ms']:>14.3f}",
        f"{'  fast ms (full matrix)':<28}{k['fast_full_ms']:>14.3f}",
        f"{'  fast ms (first, builds)':<28}{k['fast_first_call_ms']:>14.3f}",
        f"{'  speedup':<28}{k['speedup']:>14.0f}",
        f"{'  max score difference':<28}{k['max_score_diff']:>14.2e}",
        f"{'  argmax agrees':<28}{k['argmax_agrees']!s:>14}",
        "",
    ]
    fp = result.get("fast_paths")
    if fp is not None:
        head = f"{'fast paths':<28}{'reference ms':>14}{'fast ms':>10}{'speedup':>9}{'equal':>7}"
        lines.append(head)
        for name, label in (("place_cell_activity", "Eq. 4, 360 headings"),
                            ("shortest_paths", "gate, 1,000 place cells"),
                            ("scan_cues", "a scan's cues")):  # fmt: skip
            r = fp[name]
            lines.append(f"{'  ' + label:<28}{r['reference_ms']:>14.3f}{r['fast_ms']:>10.3f}"
                         f"{r['speedup']:>9.1f}{r['equal']!s:>7}")  # fmt: skip
        lines.append("")
    lines += [
        f"{'step (loop, fast kernel)':<28}{'value':>14}",
        f"{'  steps per s':<28}{s['steps_per_s']:>14.0f}",
        f"{'  model share':<28}{s['model_share']:>14.2f}",
        f"{'  ratio to ratinabox':<28}{_or_na(s.get('ratio_to_ratinabox'), '.3f'):>14}",
        f"{'  untimed first pass s':<28}{_or_na(s.get('warm_up_s'), '.2f'):>14}",
        "",
        f"{'peers':<28}{'value':>14}",
        f"{'  ratinabox updates per s':<28}{_or_na(peers.get('ratinabox_steps_per_s'), '.0f'):>14}",
        "",
        f"{'recognition':<12}{'N':>8}{'query ms':>12}{'recall@1':>10}{'exhaustive ms':>15}",
    ]
    for n, r in result["recognition"].items():
        lines.append(
            f"{'':<12}{n:>8}{r['query_ms']:>12.2f}{r['recall_at_1']:>10.2f}"
            f"{r['exhaustive_ms']:>15.1f}"
        )
    relax = result.get("relaxation")
    if relax is not None:
        lines += ["", f"{'relaxation per closure':<12}{'N':>8}{'scipy s':>12}{'gtsam s':>10}"]
        for n, r in relax.items():
            if isinstance(r, dict):
                lines.append(
                    f"{'':<12}{n:>8}{r['scipy_per_closure_s']:>12.3f}"
                    f"{_or_na(r['gtsam_per_closure_s'], '.3f'):>10}"
                )
    lines += [
        "",
        f"{'memory':<28}{'value':>14}",
        f"{'  bytes per place cell':<28}{m['bytes_per_place_cell']:>14.0f}",
        f"{'  traced peak, N=10000':<28}{m['peak_traced_bytes_10000'] / 1e6:>11.1f} MB",
        "",
        f"{'numba cache':<28}{'value':>14}",
        f"{'  first process ms':<28}{c.get('first_process_ms', math.nan):>14.0f}",
        f"{'  second process ms':<28}{c.get('second_process_ms', math.nan):>14.0f}",
    ]
    if peers.get("ratinabox_steps_per_s") is None and peers.get("note"):
        lines += ["", f"peers: {peers['note']}"]
    return "\n".join(lines)


def _or_na(value: float | None, spec: str) -> str:
    """A figure, or "n/a" when it could not be measured (a peer that is not installed)."""
    return "n/a" if value is None else format(value, spec)


def write_json(result: dict, path: str) -> None:
    """Write the result as JSON (NaN becomes null)."""

    def clean(v):
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, np.generic):
            return clean(v.item())
        return v

    with open(path, "w", encoding="utf-8") as fh:
        json.dump(clean(result), fh, indent=2)
        fh.write("\n")
