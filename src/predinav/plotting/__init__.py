"""All of predinav's drawing (the only package that imports matplotlib, lazily inside functions).

``scene``: the paper's Figure 8 (top view, polar view, Cartesian context).
"""

from predinav.plotting.scene import (
    BLOCK_COLOURS,
    CUE_COLOURS,
    figure8_size,
    plot_context,
    plot_figure8,
    plot_polar_view,
    plot_top_view,
    plot_world,
)

__all__ = [
    "BLOCK_COLOURS",
    "CUE_COLOURS",
    "figure8_size",
    "plot_context",
    "plot_figure8",
    "plot_polar_view",
    "plot_top_view",
    "plot_world",
]
