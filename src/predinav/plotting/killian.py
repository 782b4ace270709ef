"""The Killian Court figure: reference, odometry and the model's estimate (and, with a fused run,
the model fed with the odometry too) over the floor plan (the scans' hits placed with the
reference poses), with the place cells.

Takes optional ``fig``/``ax`` and returns ``(fig, ax)``; nothing here changes the backend.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from predinav.experiments.killian import KillianResult
    from predinav.sensors.killian import KillianLog

REFERENCE_COLOUR = "#222222"
ODOMETRY_COLOUR = "#e07b00"
ESTIMATE_COLOUR = "#00a0c8"
FUSED_COLOUR = "#c8008c"
PLACE_CELL_COLOUR = "#7b3fbf"
CLOSURE_TRUE_COLOUR = "#2ca02c"
CLOSURE_FALSE_COLOUR = "#d62728"


def floor_plan_points(log: KillianLog, every: int = 3, max_range: float = 15.0) -> np.ndarray:
    """World points (P, 2) of the hits of every ``every``-th scan, placed by the reference."""
    pts = []
    angles = log.angles
    for k in range(0, len(log), every):
        r = log.ranges[k]
        ok = np.isfinite(r) & (r < min(max_range, log.max_range))
        x, y, th = log.reference.poses[k]
        a = angles[ok] + th
        pts.append(np.column_stack([x + r[ok] * np.cos(a), y + r[ok] * np.sin(a)]))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def plot_killian(
    result: KillianResult,
    fig: Figure | None = None,
    ax: Axes | None = None,
    show_online: bool = False,
) -> tuple[Figure, Axes]:
    """Reference (black), odometry (orange), the model (cyan), the fused model when there is one
    (magenta), the scans-only model's place cells (purple) and loop closures (green true, red
    false) over the floor plan (grey)."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(10, 9)) if fig is None else (fig, fig.add_subplot())
    elif fig is None:
        fig = ax.figure
    log = result.log
    plan = floor_plan_points(log)
    ax.scatter(
        plan[:, 0],
        plan[:, 1],
        s=0.05,
        c="#b0b0b0",
        linewidths=0,
        rasterized=True,
        label="floor plan (scans at the reference)",
    )
    ax.plot(*log.reference.xy.T, color=REFERENCE_COLOUR, lw=1.0, label="reference")
    ax.plot(*log.odometry.xy.T, color=ODOMETRY_COLOUR, lw=0.9, label="log odometry")
    if show_online and len(result.estimate_online):
        ax.plot(
            *result.estimate_online.xy.T,
            color=ESTIMATE_COLOUR,
            lw=0.6,
            ls=":",
            label="model (online)",
        )
    if len(result.estimate):
        ax.plot(
            *result.estimate.xy.T, color=ESTIMATE_COLOUR, lw=1.0, zorder=3,
            label="model (scans only)",
        )
    fused = result.fused
    if fused is not None and len(fused.estimate):
        ax.plot(
            *fused.estimate.xy.T, color=FUSED_COLOUR, lw=1.0, zorder=3,
            label="model (scans and odometry)",
        )
    if result.place_cells:
        cells = np.array(list(result.place_cells.values()))
        ax.scatter(
            cells[:, 0],
            cells[:, 1],
            s=6 if len(cells) < 300 else 1.0,  # thousands of cells must not hide the track
            c=PLACE_CELL_COLOUR,
            linewidths=0,
            zorder=2,
            label=f"place cells ({len(cells)})",
        )
    if result.closures.shape[0]:
        ref = log.reference.xy
        for truth, colour in ((True, CLOSURE_TRUE_COLOUR), (False, CLOSURE_FALSE_COLOUR)):
            sel = result.closures[result.closure_true == truth]
            if sel.shape[0]:
                ax.scatter(
                    *ref[sel[:, 1]].T,
                    s=14,
                    marker="x",
                    c=colour,
                    zorder=4,
                    label=f"{'true' if truth else 'false'} loop closures ({sel.shape[0]})",
                )
    s = result.summary()

    def fmt(v: float | None, spec: str) -> str:
        return "n/a" if v is None else format(v, spec)

    m, o = s["model"], s["odometry"]
    fused_text = ""
    if "fused" in s:
        f = s["fused"]
        fused_text = (
            f"; fused {fmt(f['rpe_trans_pct'], '.2f')} %, {fmt(f['ate_rmse_m'], '.1f')} m"
        )
    ax.set_title(
        f"MIT Killian Court, {s['scans']} scans: model RPE {fmt(m['rpe_trans_pct'], '.2f')} % "
        f"/ 10 m, ATE {fmt(m['ate_rmse_m'], '.1f')} m{fused_text}; odometry "
        f"{fmt(o['rpe_trans_pct'], '.2f')} %, {fmt(o['ate_rmse_m'], '.1f')} m",
        fontsize=9,
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=7, markerscale=2)
    return fig, ax
