"""Figures of the navigation tasks: Fig. 12 (repeat), 13 (homing), 14 (robustness), 15 (shortcut).

Each takes the experiments' run objects (``TaskRunResult`` or plain ``TaskRun``s) and the world,
takes optional ``fig``/``ax`` and returns ``(fig, ax)``. Nothing here changes matplotlib's backend.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from predinav.plotting.scene import plot_world

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from predinav.sim.world import World
    from predinav.tasks import TaskRun

MANUAL_COLOUR = "#111111"  # Fig. 12: the manual trajectory in black
REPEAT_COLOUR = "#e0301e"  # the autonomous one in red
HOMING_COLOUR = "#1f5fff"  # Fig. 13: blue
MODIFIED_COLOUR = "#00b8d9"  # Fig. 14: cyan
NEW_CELL_COLOUR = "#ff9f1c"
PLACE_CELL_COLOUR = "#1f3fff"


def _axes(fig, ax):
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax.figure, ax
    fig = fig or plt.figure(figsize=(8, 6))
    return fig, fig.add_subplot(1, 1, 1)


def exploration_cells(exploration: TaskRun) -> np.ndarray:
    """World positions (N, 2) of the place cells created while exploring (true origins)."""
    pts = list(exploration.cell_true_origin.values())
    return np.array(pts) if pts else np.zeros((0, 2))


def plot_task_map(
    world: World,
    exploration: TaskRun,
    runs: list[tuple[TaskRun, str, str]],
    title: str = "",
    fig: Figure | None = None,
    ax: Axes | None = None,
) -> tuple[Figure, Axes]:
    """The world, the manual (exploration) trajectory, the place cells, and task trajectories
    given as (run, colour, label); new place cells of the runs in orange."""
    fig, ax = _axes(fig, ax)
    plot_world(world, fig=fig, ax=ax)
    gt = exploration.ground_truth
    ax.plot(gt[:, 0], gt[:, 1], "-", color=MANUAL_COLOUR, lw=1.2, label="manual (exploration)")
    cells = exploration_cells(exploration)
    if len(cells):
        ax.scatter(cells[:, 0], cells[:, 1], s=12, color=PLACE_CELL_COLOUR, zorder=4,
                   label="place cells")  # fmt: skip
    for run, colour, label in runs:
        g = run.ground_truth
        ax.plot(g[:, 0], g[:, 1], "-", color=colour, lw=1.6, label=f"{label} ({run.outcome})")
        ax.plot(g[0, 0], g[0, 1], "o", color=colour, ms=6)
        ax.plot(g[-1, 0], g[-1, 1], "s", color=colour, ms=6)
        new = np.array(list(run.cell_true_origin.values())) if run.cell_true_origin else None
        if new is not None and len(new):
            ax.scatter(new[:, 0], new[:, 1], s=14, color=NEW_CELL_COLOUR, zorder=4,
                       label=f"new place cells ({label})")  # fmt: skip
    ax.legend(loc="upper center", fontsize=7, ncol=3, bbox_to_anchor=(0.5, -0.1))
    ax.set_title(title)
    fig.tight_layout()
    return fig, ax


def plot_repeat(run, world: World, fig=None, ax=None):
    """Fig. 12: the autonomous trajectory (red) over the manual one (black)."""
    f = run.figures
    title = (f"Fig. 12 - repeat (forward), seed {run.seed}: mean deviation "
             f"{f['mean_deviation_bu']:.2f} BU, max {f['max_deviation_bu']:.2f} BU")  # fmt: skip
    return plot_task_map(world, run.exploration, [(run.task, REPEAT_COLOUR, "repeat")], title,
                         fig, ax)  # fmt: skip


def plot_homing(run, world: World, fig=None, ax=None):
    """Fig. 13: the way back (blue) by visual odometry, over the manual trajectory."""
    f = run.figures
    title = (f"Fig. 13 - homing (backward), seed {run.seed}: final error "
             f"{f['final_error_bu']:.2f} BU from the start")  # fmt: skip
    return plot_task_map(world, run.exploration, [(run.task, HOMING_COLOUR, "homing")], title,
                         fig, ax)  # fmt: skip


def plot_shortcut(run, world: World, fig=None, ax=None):
    """Fig. 15: the shortcut (red) from the third place cell to the last, new cells in orange."""
    f = run.figures
    title = (f"Fig. 15 - shortcut, seed {run.seed}: path {f['path_length_bu']:.1f} BU, graph "
             f"route {f['graph_route_length_bu']:.1f} BU, linked {f['linked']}")  # fmt: skip
    return plot_task_map(world, run.exploration, [(run.task, REPEAT_COLOUR, "shortcut")], title,
                         fig, ax)  # fmt: skip


def plot_cells_at(probe: dict, title: str, ax_grid, ax_hd) -> None:
    """Fig. 14 (b, c): the grid module's activity (square) and the head direction cells'
    activity (circle) at one point."""
    grid = np.asarray(probe["grid"])
    n, s = grid.shape[0], float(probe["spacing"])
    ext = (n // 2 + 0.5) * s
    ax_grid.imshow(grid.T, origin="lower", extent=(-ext, ext, -ext, ext), cmap="viridis")
    ax_grid.set_title(f"{title}: grid cells", fontsize=9)
    ax_grid.set_xlabel("offset (BU)")
    hd = np.asarray(probe["head_direction"])
    ang = np.linspace(0, 2 * np.pi, len(hd), endpoint=False)
    top = max(float(np.max(hd)), 1e-9)
    ax_hd.plot(np.append(ang, ang[0]), np.append(hd, hd[0]) / top, color="#7a1fa2")
    ax_hd.set_title(f"{title}: head direction (max {top:.2f})", fontsize=9)
    ax_hd.set_yticklabels([])


def plot_robustness(run, world: World, fig=None):
    """Fig. 14: (a) the repeat in the modified world (cyan) and in the initial one (red), the
    probe point circled; (b, c) grid and head direction activities there, initial and modified."""
    import matplotlib.pyplot as plt

    fig = fig or plt.figure(figsize=(12, 7))
    gs = fig.add_gridspec(2, 4, height_ratios=(2.2, 1))
    ax = fig.add_subplot(gs[0, :])
    ref, mod = run.reference, run.task
    f = run.figures
    title = (f"Fig. 14 - robustness, seed {run.seed}: mean deviation "
             f"{f['mean_deviation_bu']:.2f} BU from the repeat in the initial world")  # fmt: skip
    plot_task_map(world, run.exploration, [(ref, REPEAT_COLOUR, "initial world"),
                                           (mod, MODIFIED_COLOUR, "modified world")],
                  title, fig, ax)  # fmt: skip
    axes = [ax]
    for k, (r, label) in enumerate(((ref, "(b) initial"), (mod, "(c) modified"))):
        ag = fig.add_subplot(gs[1, 2 * k])
        ah = fig.add_subplot(gs[1, 2 * k + 1], projection="polar")
        axes += [ag, ah]
        if r is not None and r.probe is not None:
            plot_cells_at(r.probe, label, ag, ah)
            x, y = r.probe["true_pose"][:2]
            ax.plot(x, y, "o", mfc="none", mec="#7a1fa2", ms=14, mew=2)
        else:
            ag.set_title(f"{label}: the point was not passed", fontsize=9)
    fig.tight_layout()
    return fig, axes
