"""The figure of a sweep: a figure's mean and spread over the seeds against one parameter (one
line per value of a second), or a heat map of its mean over two parameters.

Takes a :class:`predinav.sweep.results.Summary`; optional ``fig``/``ax``; returns ``(fig, ax)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from predinav.sweep.results import Summary


def _axes(fig, ax, size):
    import matplotlib.pyplot as plt

    if ax is None:
        fig = fig or plt.figure(figsize=size)
        ax = fig.add_subplot(1, 1, 1)
    return ax.figure, ax


def _runs_text(summary: Summary) -> str:
    lo, hi = int(summary.n.min()), int(summary.n.max())
    runs = f"{lo} run" if lo == hi == 1 else f"{lo} runs" if lo == hi else f"{lo}-{hi} runs"
    failed = f"; {summary.left_out} failed runs left out" if summary.left_out else ""
    return f"{runs} per point{failed}"


def plot_sweep(
    summary: Summary, log_y: bool = False, fig: Figure | None = None, ax: Axes | None = None
) -> tuple[Figure, Axes]:
    """Mean (line) and one standard deviation (band) of ``summary.y`` against ``summary.x``,
    the runs as dots; one line per value of ``summary.hue``. ``log_y``: a logarithmic y axis
    (figures that span decades); the band then stops at the lowest run, not below zero."""
    fig, ax = _axes(fig, ax, (7, 4.5))
    numeric = summary.numeric_x
    xs = (
        np.array([float(v) for v in summary.x_values])
        if numeric
        else np.arange(len(summary.x_values), dtype=float)
    )
    colours = [f"C{k % 10}" for k in range(len(summary.hue_values))]
    for h, hv in enumerate(summary.hue_values):
        label = f"{summary.hue} = {hv}" if summary.hue else "mean"
        m, s = summary.mean[h], summary.std[h]
        ok = np.isfinite(m)
        low = m - s
        if log_y:
            lowest = np.array([v.min() if v.size else np.nan for v in
                               (summary.samples[(h, i)] for i in range(len(xs)))])  # fmt: skip
            low = np.where(low > 0, low, lowest)
        ax.plot(xs[ok], m[ok], "o-", color=colours[h], lw=1.6, label=label, zorder=3)
        ax.fill_between(xs[ok], low[ok], (m + s)[ok], color=colours[h], alpha=0.18, lw=0)
        for i in range(len(xs)):
            vals = summary.samples[(h, i)]
            ax.scatter(np.full(vals.size, xs[i]), vals, s=9, color=colours[h], alpha=0.45,
                       lw=0, zorder=2)  # fmt: skip
    if not numeric:
        ax.set_xticks(xs, summary.x_values)
    if log_y:
        ax.set_yscale("log")
    ax.set_xlabel(summary.x)
    ax.set_ylabel(summary.y)
    ax.set_title(f"{summary.y}: mean and standard deviation ({_runs_text(summary)})", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, framealpha=0.85)
    fig.tight_layout()
    return fig, ax


def plot_sweep_heatmap(
    summary: Summary, fig: Figure | None = None, ax: Axes | None = None
) -> tuple[Figure, Axes]:
    """The mean of ``summary.y`` over ``summary.x`` (columns) and ``summary.hue`` (rows), each
    cell written with its mean and standard deviation."""
    if summary.hue is None:
        raise ValueError("a heat map needs two parameters (x and hue)")
    fig, ax = _axes(
        fig, ax, (1.2 + 1.1 * len(summary.x_values), 1.4 + 0.6 * len(summary.hue_values))
    )
    im = ax.imshow(summary.mean, origin="lower", aspect="auto", cmap="viridis")
    for h in range(len(summary.hue_values)):
        for i in range(len(summary.x_values)):
            m, s = summary.mean[h, i], summary.std[h, i]
            if np.isfinite(m):
                shade = im.norm(m) if np.isfinite(im.norm(m)) else 0.0
                ax.text(i, h, f"{m:.3g}\n±{s:.2g}", ha="center", va="center", fontsize=7,
                        color="white" if shade < 0.5 else "black")  # fmt: skip
    ax.set_xticks(range(len(summary.x_values)), summary.x_values)
    ax.set_yticks(range(len(summary.hue_values)), summary.hue_values)
    ax.set_xlabel(summary.x)
    ax.set_ylabel(summary.hue)
    fig.colorbar(im, ax=ax, label=f"mean {summary.y}")
    ax.set_title(f"{summary.y} ({_runs_text(summary)})", fontsize=10)
    fig.tight_layout()
    return fig, ax
