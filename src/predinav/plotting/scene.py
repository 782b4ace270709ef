"""Figure 8 of the paper: (a) top view, (b) polar view, (c) Cartesian context.

Colours follow the paper: blocks and face cues in their colours, inner corners yellow, outer
corners cyan, colour changes magenta, the agent blue. Every function takes optional ``fig``/``ax``
and returns ``(fig, ax)``; nothing here changes matplotlib's backend.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from predinav.context import Context, CueType

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from predinav.sim.agent import Pose
    from predinav.sim.vision import Observation, VisionParams
    from predinav.sim.world import World

BLOCK_COLOURS: dict[int, str] = {
    int(CueType.GREEN): "#2e9e3e",
    int(CueType.RED): "#d62728",
    int(CueType.BLUE): "#1f5fd6",
    int(CueType.YELLOW): "#e6c200",
}
"""Display colour of each block colour (CueType GREEN..YELLOW)."""

CUE_COLOURS: dict[int, str] = {
    **BLOCK_COLOURS,
    int(CueType.INNER_CORNER): "#ffe600",
    int(CueType.OUTER_CORNER): "#00e5ff",
    int(CueType.COLOUR_CHANGE): "#ff00ff",
    int(CueType.HIT): "#7f7f7f",
}
"""Display colour of every cue type (Figure 8: inner yellow, outer cyan, colour change magenta)."""

AGENT_COLOUR = "#1f3fff"
FREE_COLOUR = "#f4f4f0"
_PUNCTUAL = (int(CueType.INNER_CORNER), int(CueType.OUTER_CORNER), int(CueType.COLOUR_CHANGE))


def _axes(fig: Figure | None, ax: Axes | None, **subplot_kw) -> tuple[Figure, Axes]:
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax.figure, ax
    if fig is None:
        fig = plt.figure(figsize=(6, 5))
    return fig, fig.add_subplot(1, 1, 1, **subplot_kw)


def _ray_colours(colours: np.ndarray) -> list[str]:
    return [BLOCK_COLOURS.get(int(c), "#ffffff") for c in colours]


def plot_world(
    world: World, fig: Figure | None = None, ax: Axes | None = None
) -> tuple[Figure, Axes]:
    """The block grid seen from above (x east, y north, BU)."""
    from matplotlib.colors import ListedColormap

    fig, ax = _axes(fig, ax)
    cmap = ListedColormap([FREE_COLOUR] + [BLOCK_COLOURS[k] for k in range(4)])
    ax.imshow(
        world.grid, origin="lower", extent=(0, world.width, 0, world.height), cmap=cmap,
        vmin=-0.5, vmax=4.5, interpolation="nearest",
    )  # fmt: skip
    ax.set_xlim(0, world.width)
    ax.set_ylim(0, world.height)
    ax.set_aspect("equal")
    ax.set_xlabel("x (BU)")
    ax.set_ylabel("y (BU)")
    return fig, ax


def draw_agent(
    ax: Axes, x: float, y: float, heading: float, size: float = 0.6, colour: str = AGENT_COLOUR
) -> None:
    """The agent as a triangle pointing along ``heading`` (radians)."""
    from matplotlib.patches import Polygon

    c, s = math.cos(heading), math.sin(heading)
    pts = np.array([[1.0, 0.0], [-0.6, 0.55], [-0.6, -0.55]]) * size
    rot = np.array([[c, -s], [s, c]])
    ax.add_patch(Polygon(pts @ rot.T + (x, y), closed=True, color=colour, zorder=5))


def plot_top_view(
    world: World,
    pose: Pose,
    observation: Observation | None = None,
    vision: VisionParams | None = None,
    route: np.ndarray | None = None,
    fig: Figure | None = None,
    ax: Axes | None = None,
) -> tuple[Figure, Axes]:
    """Figure 8a: the world, the agent and its field of view (the area its rays reach)."""
    from matplotlib.patches import Polygon, Wedge

    fig, ax = plot_world(world, fig=fig, ax=ax)
    if route is not None and len(route):
        r = np.asarray(route)
        ax.plot(r[:, 0], r[:, 1], ":", color="#555555", lw=1.0, zorder=2)
    if observation is not None:
        scan = observation.scan
        far = vision.max_range if vision is not None else 50.0
        ang = pose.heading + scan.angles
        rng = np.where(np.isfinite(scan.ranges), scan.ranges, far)
        pts = np.stack([pose.x + rng * np.cos(ang), pose.y + rng * np.sin(ang)], axis=1)
        poly = np.vstack([[pose.x, pose.y], pts])
        ax.add_patch(Polygon(poly, closed=True, color="#6fa8ff", alpha=0.35, lw=0, zorder=3))
        hit = scan.hit
        ax.scatter(pts[hit, 0], pts[hit, 1], s=3, color="#1f3fff", zorder=4, lw=0)
    elif vision is not None:
        half = vision.fov_deg / 2
        h = math.degrees(pose.heading)
        ax.add_patch(Wedge((pose.x, pose.y), 3.0, h - half, h + half, alpha=0.3, zorder=3))
    draw_agent(ax, pose.x, pose.y, pose.heading)
    ax.set_title("(a) top view")
    return fig, ax


def plot_polar_view(
    observation: Observation,
    vision: VisionParams,
    fig: Figure | None = None,
    ax: Axes | None = None,
) -> tuple[Figure, Axes]:
    """Figure 8b: the 180 degree visual field in polar form, radius = perceived d' = tanh depth.

    Each ray is drawn as a coloured wedge at its depth (the nearer, the closer to the centre);
    the detected corners and colour changes are circles at their perceived (bearing, d').
    Straight ahead is up, left is left.
    """
    from matplotlib.patches import Wedge

    from predinav.perception.depth import encode_depth

    fig, ax = _axes(fig, ax)
    scan = observation.scan
    step = math.degrees(float(np.median(np.diff(scan.angles)))) if len(scan) > 1 else 1.0
    depth = observation.polar_depth
    for a, d, col in zip(scan.angles, depth, scan.colours, strict=True):
        theta = math.degrees(a) + 90.0  # ahead is up
        if col < 0:
            continue
        colour = BLOCK_COLOURS.get(int(col), "#999999")
        ax.add_patch(
            Wedge((0, 0), 1.0, theta - step / 2, theta + step / 2, width=1.0 - d, color=colour,
                  lw=0, alpha=0.85)
        )  # fmt: skip
        ax.add_patch(Wedge((0, 0), d, theta - step / 2, theta + step / 2, color=FREE_COLOUR, lw=0))
    ctx = observation.context
    bearing, dist = ctx.polar()
    dq = encode_depth(dist, vision.depth_scale, vision.depth_levels)
    px, py = -dq * np.sin(bearing), dq * np.cos(bearing)
    for t in _PUNCTUAL:
        m = ctx.types == t
        ax.scatter(
            px[m], py[m], s=36, facecolor="none", edgecolor=CUE_COLOURS[t], lw=1.8, zorder=6,
            label=CueType(t).name.lower().replace("_", " "),
        )  # fmt: skip
    half = math.radians(vision.fov_deg / 2)
    for r in (0.25, 0.5, 0.75, 1.0):
        th = np.linspace(-half, half, 60)
        ax.plot(-r * np.sin(th), r * np.cos(th), color="#bbbbbb", lw=0.5, zorder=1)
    for t in (-half, half):
        ax.plot([0, -math.sin(t)], [0, math.cos(t)], color="#bbbbbb", lw=0.5, zorder=1)
    draw_agent(ax, 0.0, 0.0, math.pi / 2, size=0.05)
    for label, t in (("ahead", 0.0), ("left", half), ("right", -half)):
        ax.annotate(label, (-1.08 * math.sin(t), 1.08 * math.cos(t) - 0.06), ha="center",
                    fontsize=8, color="#555555")  # fmt: skip
    ax.set_xlim(-1.2, 1.2)
    ax.set_ylim(-0.12 if vision.fov_deg <= 180 else -1.12, 1.12)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"(b) polar view: {len(scan)} rays, radius = tanh(d / {vision.depth_scale:g})")
    return fig, ax


def plot_context(
    context: Context,
    extent: float | None = None,
    fig: Figure | None = None,
    ax: Axes | None = None,
    title: str = "(c) context, egocentric",
) -> tuple[Figure, Axes]:
    """Figure 8c: the cues in the egocentric Cartesian frame, straight ahead up, left left.

    Face cues are squares in their block's colour; inner corners yellow, outer corners cyan and
    colour changes magenta circles; range hits grey dots.
    """
    fig, ax = _axes(fig, ax)
    px, py = -context.xy[:, 1], context.xy[:, 0]
    for t in (int(CueType.GREEN), int(CueType.RED), int(CueType.BLUE), int(CueType.YELLOW)):
        m = context.types == t
        if m.any():
            ax.scatter(px[m], py[m], s=14, marker="s", color=CUE_COLOURS[t], zorder=4,
                       label=f"{CueType(t).name.lower()} face")  # fmt: skip
    m = context.types == int(CueType.HIT)
    if m.any():
        ax.scatter(px[m], py[m], s=6, color=CUE_COLOURS[int(CueType.HIT)], zorder=3, label="hit")
    for t in _PUNCTUAL:
        m = context.types == t
        ax.scatter(
            px[m], py[m], s=40, facecolor="none", edgecolor=CUE_COLOURS[t], lw=1.8, zorder=5,
            label=CueType(t).name.lower().replace("_", " "),
        )  # fmt: skip
    if extent is None:
        extent = float(np.max(np.abs(context.xy))) + 1.0 if len(context) else 5.0
    if len(context):
        # the cues' bounding box with the agent, padded, at most ``extent`` from the agent
        x0 = max(min(float(px.min()), 0.0) - 1.5, -extent)
        x1 = min(max(float(px.max()), 0.0) + 1.5, extent)
        y0 = max(min(float(py.min()), 0.0) - 1.5, -extent)
        y1 = min(max(float(py.max()), 0.0) + 1.5, extent)
    else:
        x0, x1, y0, y1 = -extent, extent, -0.2 * extent, extent
    if x1 - x0 < 1.2 * (y1 - y0):  # not too narrow a panel
        grow = 0.5 * (1.2 * (y1 - y0) - (x1 - x0))
        x0, x1 = x0 - grow, x1 + grow
    draw_agent(ax, 0.0, 0.0, math.pi / 2, size=max(x1 - x0, y1 - y0) / 40)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_facecolor("#202020")
    ax.set_xlabel("right (BU)")
    ax.set_ylabel("ahead (BU)")
    ax.set_title(title)
    return fig, ax


def figure8_size(world: World) -> tuple[float, float]:
    """A figure size (inches) for ``plot_figure8`` of this world."""
    return (14.0, 9.5) if world.width / max(world.height, 1) > 2.2 else (19.0, 5.2)


def plot_figure8(
    world: World,
    pose: Pose,
    observation: Observation,
    vision: VisionParams,
    route: np.ndarray | None = None,
    title: str | None = None,
    fig: Figure | None = None,
) -> tuple[Figure, np.ndarray]:
    """The three panels of Figure 8; returns (fig, axes (3,)).

    Side by side, or for long thin worlds (width over 2.2 times the height) the top view above
    the other two. ``figure8_size(world)`` is the figure size that suits the world.
    """
    import matplotlib.pyplot as plt

    if fig is None:
        fig = plt.figure(figsize=figure8_size(world))
    aspect = world.width / max(world.height, 1)
    if aspect > 2.2:
        grid = fig.add_gridspec(2, 2, height_ratios=[1.0, 1.4])
        axes = np.array(
            [fig.add_subplot(grid[0, :]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
        )
    else:
        widths = [aspect, 1.75, 1.6]
        axes = np.array(fig.subplots(1, 3, gridspec_kw={"width_ratios": widths}))
    plot_top_view(world, pose, observation, vision, route=route, ax=axes[0])
    plot_polar_view(observation, vision, ax=axes[1])
    ctx = observation.context
    ext = min(float(np.max(np.abs(ctx.xy))) + 1.0, vision.max_range) if len(ctx) else 5.0
    plot_context(ctx, extent=ext, ax=axes[2])
    handles, labels = axes[2].get_legend_handles_labels()
    if handles:
        axes[2].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    if title:
        fig.suptitle(title)
        fig.tight_layout(rect=(0, 0, 1, 0.95))
    else:
        fig.tight_layout()
    return fig, axes
