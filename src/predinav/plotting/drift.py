"""Figures of the mapping experiments: Fig. 9 (grid spacing), Fig. 10 (drift), Fig. 11 (graph).

Functions take the experiments' records (plain arrays and the graph); each takes optional
``fig``/``ax`` and returns ``(fig, ax)``. Nothing here changes matplotlib's backend.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from predinav.plotting.scene import plot_world

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from predinav.experiments.common import ExplorationRecord
    from predinav.sim.world import World

GROUND_TRUTH_COLOUR = "#f2c200"  # Fig. 10: yellow
ESTIMATE_COLOUR = "#00b8d9"  # cyan
PLACE_CELL_COLOUR = "#1f3fff"  # blue


def _cell_world_positions(record: ExplorationRecord) -> dict[int, np.ndarray]:
    from predinav.evaluation.global_estimate import GlobalEstimator

    return GlobalEstimator(record.start_pose).world_cell_positions(record.graph)


def plot_drift_map(
    record: ExplorationRecord,
    world: World | None = None,
    fig: Figure | None = None,
    ax: Axes | None = None,
) -> tuple[Figure, Axes]:
    """Fig. 10 (top): ground truth (yellow) and estimate (cyan) over the map, place cells (blue)."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig = fig or plt.figure(figsize=(8, 6))
        ax = fig.add_subplot(1, 1, 1)
    fig = ax.figure
    if world is not None:
        plot_world(world, ax=ax)
    gt, est = record.ground_truth, record.global_estimate
    ax.plot(gt[:, 0], gt[:, 1], color=GROUND_TRUTH_COLOUR, lw=2.0, label="ground truth")
    ax.plot(est[:, 0], est[:, 1], color=ESTIMATE_COLOUR, lw=1.2, label="estimate")
    cells = _cell_world_positions(record)
    if cells:
        xy = np.array(list(cells.values()))
        ax.scatter(xy[:, 0], xy[:, 1], s=14, color=PLACE_CELL_COLOUR, zorder=4, label="place cells")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.85)
    ax.set_title(f"{record.scenario}, seed {record.seed}: tracking along the route")
    return fig, ax


def plot_error_over_time(
    record: ExplorationRecord, fig: Figure | None = None, ax: Axes | None = None
) -> tuple[Figure, Axes]:
    """Fig. 10 (bottom): position error over time; the colour changes with the active place cell."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    if ax is None:
        fig = fig or plt.figure(figsize=(8, 2.5))
        ax = fig.add_subplot(1, 1, 1)
    fig = ax.figure
    err = record.errors.position_bu
    t = np.arange(err.shape[0])
    cells = record.place_cell
    change = np.concatenate([[0], np.cumsum(cells[1:] != cells[:-1])])  # segment index per step
    palette = plt.get_cmap("tab10").colors
    pts = np.stack([t, err], axis=1)
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    colours = [palette[k % len(palette)] for k in change[1:]]
    ax.add_collection(LineCollection(segs, colors=colours, linewidths=1.5))
    ax.set_xlim(0, max(1, t[-1] if t.size else 1))
    ax.set_ylim(0, max(0.1, float(np.nanmax(err)) * 1.1 if err.size else 1.0))
    for s in record.event_steps("recognised"):
        ax.axvline(s, color="k", ls="--", lw=0.8)
    ax.set_xlabel("step")
    ax.set_ylabel("position error (BU)")
    return fig, ax


def plot_drift(record: ExplorationRecord, world: World | None = None, fig: Figure | None = None):
    """Fig. 10: the map above, the error over time below. Returns (fig, (ax_map, ax_error))."""
    import matplotlib.pyplot as plt

    fig = fig or plt.figure(figsize=(8, 8.5))
    grid = fig.add_gridspec(2, 1, height_ratios=[3, 1])
    ax_map = fig.add_subplot(grid[0])
    ax_err = fig.add_subplot(grid[1])
    plot_drift_map(record, world, ax=ax_map)
    plot_error_over_time(record, ax=ax_err)
    e = record.errors
    ax_err.set_title(
        f"mean {e.mean_position:.2f} BU, max {e.max_position:.2f} BU, "
        f"{len(record.graph)} place cells (colour: active place cell; dashed: recognition)",
        fontsize=9,
    )
    fig.tight_layout()
    return fig, (ax_map, ax_err)


def plot_graph(
    record: ExplorationRecord,
    world: World | None = None,
    fig: Figure | None = None,
    ax: Axes | None = None,
) -> tuple[Figure, Axes]:
    """Fig. 11 (b): the navigation graph, nodes at their positions chained through the graph
    (grid-module space, which does not exactly match the world). Loop-closure edges in red."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig = fig or plt.figure(figsize=(8, 6))
        ax = fig.add_subplot(1, 1, 1)
    fig = ax.figure
    if world is not None:
        plot_world(world, ax=ax)
        for im in ax.get_images():
            im.set_alpha(0.35)
    cells = _cell_world_positions(record)
    closures = {
        (min(r.from_cell, r.to_cell), max(r.from_cell, r.to_cell)) for r in record.recognitions
    }
    for a, b, _ in record.graph.edges():
        if a in cells and b in cells:
            colour, lw = ("#d62728", 2.0) if (a, b) in closures else ("#444444", 1.0)
            ax.plot(*np.stack([cells[a], cells[b]]).T, color=colour, lw=lw, zorder=3)
    if cells:
        xy = np.array(list(cells.values()))
        ax.scatter(xy[:, 0], xy[:, 1], s=22, color=PLACE_CELL_COLOUR, zorder=4)
    if 0 in cells:
        ax.scatter(*cells[0], s=80, facecolors="none", edgecolors="#1a9e1a", lw=2, zorder=5)
    ax.set_aspect("equal")
    ax.set_title(
        f"navigation graph: {len(record.graph)} place cells, {len(record.graph.edges())} edges"
    )
    return fig, ax


def plot_graph_figure(record: ExplorationRecord, world: World | None = None, fig=None):
    """Fig. 11: (a) the environment, (b) the graph. Returns (fig, (ax_a, ax_b))."""
    import matplotlib.pyplot as plt

    fig = fig or plt.figure(figsize=(13, 5))
    ax_a = fig.add_subplot(1, 2, 1)
    ax_b = fig.add_subplot(1, 2, 2)
    if world is not None:
        plot_world(world, ax=ax_a)
    ax_a.set_title("(a) environment")
    plot_graph(record, world, ax=ax_b)
    ax_b.set_title("(b) " + ax_b.get_title())
    fig.tight_layout()
    return fig, (ax_a, ax_b)


def plot_grid_activities(
    activities: Sequence[np.ndarray],
    spacings: Sequence[float],
    fig: Figure | None = None,
    axes: Sequence[Axes] | None = None,
) -> tuple[Figure, Sequence[Axes]]:
    """Fig. 9: the activity of a grid module (N x N) for several spacings, side by side.

    Row i, column j of an activity is the cell of toric offset (i - N//2, j - N//2) along the
    module's first and second axes; drawn with the first axis to the right."""
    import matplotlib.pyplot as plt

    if axes is None:
        fig = fig or plt.figure(figsize=(4 * len(activities), 4))
        axes = [fig.add_subplot(1, len(activities), k + 1) for k in range(len(activities))]
    fig = axes[0].figure
    letters = "abcdefghij"
    for k, (act, s, ax) in enumerate(zip(activities, spacings, axes, strict=True)):
        n = act.shape[0]
        ext = (n // 2 + 0.5) * s
        im = ax.imshow(act.T, origin="lower", extent=(-ext, ext, -ext, ext), cmap="viridis")
        ax.set_title(f"({letters[k % 10]}) spacing {s:g} BU")
        ax.set_xlabel("offset (BU)")
        fig.colorbar(im, ax=ax, shrink=0.8)
    return fig, axes
