"""The fusion experiment's figure: vision alone, odometry alone and both, over the map and over
time, with the blind span shaded. Takes the experiment's run; returns ``(fig, (ax_map, ax_err))``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from predinav.plotting.drift import GROUND_TRUTH_COLOUR
from predinav.plotting.scene import plot_world

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from predinav.experiments.fusion import FusionRun
    from predinav.sim.world import World

MODE_COLOURS: dict[str, str] = {"vision": "#00b8d9", "odometry": "#d62728", "fused": "#1a9e1a"}
MODE_LABELS: dict[str, str] = {
    "vision": "vision only",
    "odometry": "odometry only (dead reckoning)",
    "fused": "fused",
}
BLIND_COLOUR = "#888888"


def plot_fusion(
    run: FusionRun, world: World | None = None, fig: Figure | None = None
) -> tuple[Figure, tuple]:
    """The three paths and the ground truth over the map (above), the position error of each
    over the views (below; the blind span shaded, the unblinded vision run dotted)."""
    import matplotlib.pyplot as plt

    fig = fig or plt.figure(figsize=(9, 9))
    grid = fig.add_gridspec(2, 1, height_ratios=[3, 1.3])
    ax_map = fig.add_subplot(grid[0])
    ax_err = fig.add_subplot(grid[1])
    if world is not None:
        plot_world(world, ax=ax_map)
    gt = run.modes["fused"].record.ground_truth
    ax_map.plot(gt[:, 0], gt[:, 1], color=GROUND_TRUTH_COLOUR, lw=2.5, label="ground truth")
    blind = run.blind
    for mode, drift in run.modes.items():
        est = drift.record.global_estimate
        ax_map.plot(est[:, 0], est[:, 1], color=MODE_COLOURS[mode], lw=1.1, label=MODE_LABELS[mode])
    if blind is not None:
        a, b = blind["start"], min(blind["start"] + blind["steps"], gt.shape[0])
        ax_map.plot(gt[a:b, 0], gt[a:b, 1], color=BLIND_COLOUR, lw=6, alpha=0.5, zorder=3,
                    label="blind stretch")  # fmt: skip
    ax_map.legend(loc="center", fontsize=8, framealpha=0.85)
    ax_map.set_title(f"{run.scenario}, seed {run.seed}: vision, odometry and both")
    steps = np.arange(gt.shape[0])
    peaks = {}
    for mode, err in run.errors.items():
        ax_err.plot(steps[: err.size], err, color=MODE_COLOURS[mode], lw=1.2,
                    label=MODE_LABELS[mode])  # fmt: skip
        peaks[mode] = float(np.nanmax(err)) if np.any(np.isfinite(err)) else 0.0
    if run.reference_error_bu is not None:
        ref = run.reference_error_bu
        ax_err.plot(np.arange(ref.size), ref, color=MODE_COLOURS["vision"], lw=0.9, ls=":",
                    label="vision only, no blind stretch")  # fmt: skip
        if np.any(np.isfinite(ref)):
            peaks["reference"] = float(np.nanmax(ref))
    # one mode far off (vision lost in the dark) would flatten the others: cut the axis at
    # three times the largest of the others and say where that mode went
    top = max(0.1, max(peaks.values(), default=0.1))
    for mode, peak in peaks.items():
        rest = max((v for m, v in peaks.items() if m != mode), default=0.0)
        if mode in run.modes and rest > 0 and peak > 3 * rest:
            top = 3 * rest
            ax_err.text(0.99, 0.95, f"{MODE_LABELS[mode]}: up to {peak:.1f} BU (off the axis)",
                        transform=ax_err.transAxes, ha="right", va="top", fontsize=8,
                        color=MODE_COLOURS[mode])  # fmt: skip
    if blind is not None:
        ax_err.axvspan(blind["start"] - 0.5, blind["start"] + blind["steps"] - 0.5,
                       color=BLIND_COLOUR, alpha=0.25, lw=0, label="blind")  # fmt: skip
    ax_err.set_xlim(0, max(1, steps[-1] if steps.size else 1))
    ax_err.set_ylim(0, top * 1.1)
    ax_err.set_xlabel("step")
    ax_err.set_ylabel("position error (BU)")
    ax_err.legend(loc="upper left", fontsize=7, framealpha=0.85, ncol=2)
    fig.tight_layout()
    return fig, (ax_map, ax_err)
