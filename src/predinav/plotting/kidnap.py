"""The kidnap experiment's figure: where the agent was put down and what the model made of it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from predinav.plotting.scene import plot_world

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from predinav.experiments.kidnap import KidnapResult


def plot_kidnap(result: KidnapResult, world, max_runs: int = 2) -> Figure:
    """Per run (up to ``max_runs``): the explored route (grey), every kidnap's pose, green when
    relocalised at the right place, red at a wrong one, black when never; and the drive after
    the kidnaps (true blue, estimated orange where the model knows it). Right: steps to lost and
    to relocalised per kidnap (a cross: never relocalised)."""
    import matplotlib.pyplot as plt

    runs = sorted({k.run_seed for k in result.kidnaps})[:max_runs]
    fig, axes = plt.subplots(1, len(runs) + 1, figsize=(5.2 * (len(runs) + 1), 4.8))
    axes = np.atleast_1d(axes)
    for ax, seed in zip(axes[:-1], runs, strict=False):
        plot_world(world, fig, ax)
        trace = result.traces[result.config.seeds.index(seed)]
        ax.plot(*trace["explored_truth"].T, color="0.55", lw=0.8, label="explored route")
        ax.plot(*trace["truth"].T, color="tab:blue", lw=0.6, alpha=0.7, label="true, after")
        ax.plot(*trace["estimate"].T, color="tab:orange", lw=0.6, alpha=0.8, label="estimated")
        for k in (k for k in result.kidnaps if k.run_seed == seed):
            colour = "black" if k.right_place is None else ("green" if k.right_place else "red")
            x, y, h = k.pose
            ax.plot(x, y, "o", color=colour, ms=6, mec="white")
            ax.annotate("", (x + 0.8 * np.cos(h), y + 0.8 * np.sin(h)), (x, y),
                        arrowprops={"arrowstyle": "->", "color": colour})  # fmt: skip
            ax.text(x + 0.3, y + 0.3, str(k.index), fontsize=7)
        ax.set_title(f"seed {seed}: kidnaps (green right, red wrong, black never)", fontsize=9)
        # below the map: inside it, the legend hides kidnaps in a corridor along the border
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=7)
    ax = axes[-1]
    idx = np.arange(len(result.kidnaps))
    lost = [np.nan if k.steps_to_lost is None else k.steps_to_lost for k in result.kidnaps]
    found = [
        np.nan if k.steps_to_relocalised is None else k.steps_to_relocalised
        for k in result.kidnaps
    ]
    ax.bar(idx - 0.2, lost, 0.4, label="steps to lost", color="tab:purple")
    ax.bar(idx + 0.2, found, 0.4, label="steps to relocalised", color="tab:green")
    never = [i for i, k in enumerate(result.kidnaps) if k.steps_to_relocalised is None]
    if never:
        ax.plot(never, np.zeros(len(never)), "x", color="black", ms=6,
                label="never relocalised")  # fmt: skip
    ax.axhline(200, color="0.4", ls="--", lw=0.8)
    ax.set_xlabel("kidnap (all runs)")
    ax.set_ylabel("steps")
    s = result.summary()
    ax.set_title(
        f"{s['relocalised_within_200_steps']}/{s['kidnaps']} relocalised within 200 steps "
        f"({s['relocalised']} in all), {s['wrong_relocalisations']} wrong",
        fontsize=9,
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
