"""Scenario overviews: a world from above with its route (for generated worlds and the docs).

Every function takes optional ``fig``/``ax`` and returns ``(fig, ax)``; nothing here changes
matplotlib's backend.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from predinav.plotting.scene import draw_agent, plot_world

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from predinav.sim.scenario import Scenario

ROUTE_COLOUR = "#222222"


def plot_scenario_route(
    scenario: Scenario,
    title: str | None = None,
    fig: Figure | None = None,
    ax: Axes | None = None,
) -> tuple[Figure, Axes]:
    """The world from above, the route's legs (start to first waypoint, then waypoint to
    waypoint) as a thin line with dots at the waypoints, the agent at its start."""
    import matplotlib.pyplot as plt

    world = scenario.world
    if ax is None:
        if fig is None:
            aspect = world.height / max(world.width, 1)
            fig = plt.figure(figsize=(7.0, max(2.5, 7.0 * aspect) + 0.6))
        ax = fig.add_subplot(1, 1, 1)
    fig = ax.figure
    plot_world(world, ax=ax)
    s = scenario.start
    pts = np.vstack([[s.x, s.y], scenario.waypoints])  # (N + 1, 2)
    lw = 1.0 if len(pts) < 300 else 0.6
    ax.plot(pts[:, 0], pts[:, 1], "-", color=ROUTE_COLOUR, lw=lw, zorder=3, label="route")
    if len(pts) < 300:
        ax.scatter(pts[1:, 0], pts[1:, 1], s=6, color=ROUTE_COLOUR, zorder=4, lw=0)
    draw_agent(ax, s.x, s.y, s.heading, size=max(0.6, world.width / 60))
    length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
    ax.set_title(
        title or f"{scenario.label}: {world.width} x {world.height} BU, route {length:.0f} BU",
        fontsize=9,
    )
    return fig, ax
