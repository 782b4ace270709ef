"""The generalisation figure: every world as a thumbnail with its true and estimated paths, the
worst first, and the distribution of the errors.

Takes the experiment's result (plain arrays and the worlds); nothing here changes matplotlib's
backend.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from predinav.plotting.drift import ESTIMATE_COLOUR, GROUND_TRUTH_COLOUR
from predinav.plotting.scene import plot_world

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from predinav.experiments.generalise import GeneraliseResult

KIND_COLOURS = {"rooms": "#1f77b4", "maze": "#d62728", "arena": "#2ca02c", "campus": "#9467bd"}


def plot_generalise(
    result: GeneraliseResult, columns: int | None = None, fig: Figure | None = None
) -> tuple[Figure, np.ndarray]:
    """Thumbnails sorted by mean error, worst first (title: kind, seed, mean / max error; red
    when the run was lost), above the empirical distribution of the mean (solid) and maximum
    (dashed) errors per kind. Returns (fig, thumbnail axes)."""
    import matplotlib.pyplot as plt

    runs = sorted(result.runs, key=lambda r: (-r.mean_error_bu, r.kind, r.world_seed))
    n = len(runs)
    cols = columns or min(n, max(4, math.ceil(math.sqrt(1.6 * n))))
    rows = math.ceil(n / cols)
    if fig is None:
        fig = plt.figure(figsize=(max(9.0, 2.3 * cols), 2.4 * rows + 3.4))
    grid = fig.add_gridspec(rows + 1, cols, height_ratios=[1.0] * rows + [1.35])
    axes = []
    for k, run in enumerate(runs):
        ax = fig.add_subplot(grid[k // cols, k % cols])
        plot_world(run.world, ax=ax)
        gt, est = run.record.ground_truth, run.record.global_estimate
        ax.plot(gt[:, 0], gt[:, 1], color=GROUND_TRUTH_COLOUR, lw=1.2)
        ax.plot(est[:, 0], est[:, 1], color=ESTIMATE_COLOUR, lw=0.7)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("")
        ax.set_ylabel("")
        colour = "#c00000" if run.lost else "black"
        ax.set_title(
            f"{run.kind} {run.world_seed}: {run.mean_error_bu:.2f} / {run.max_error_bu:.2f} BU",
            fontsize=7.5,
            color=colour,
        )
        axes.append(ax)
    ax = fig.add_subplot(grid[rows, :])
    for kind in result.config.kinds:
        sel = [r for r in result.runs if r.kind == kind]
        colour = KIND_COLOURS.get(kind, "black")
        for values, style in (
            ([r.mean_error_bu for r in sel], "-"),
            ([r.max_error_bu for r in sel], "--"),
        ):
            v = np.sort(np.asarray(values, dtype=float))
            frac = np.arange(1, v.size + 1) / v.size
            label = f"{kind}: {'mean' if style == '-' else 'max'} error"
            ax.step(v, frac, where="post", ls=style, color=colour, label=label)
    ax.set_xscale("log")
    ax.set_xlabel("position error of a run (BU, log scale)")
    ax.set_ylabel("share of worlds")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2, loc="lower right")
    s = result.summary
    ax.set_title(
        f"{n} worlds: mean error median {s['mean_error_bu']['median']:.2f}, "
        f"p90 {s['mean_error_bu']['p90']:.2f}, max {s['mean_error_bu']['max']:.2f} BU; "
        f"{s['wrong_closures']} wrong closures; {s['lost']} lost\n"
        f"(above, worst first: truth yellow, estimate cyan; mean / max error)",
        fontsize=9,
    )
    fig.tight_layout()
    return fig, np.array(axes)
