"""Where each panel goes in the window, and the top view's world <-> screen transform.

Plain geometry (no pygame), so tests can find each panel's pixels and clicks can be mapped back
to the world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predinav.errors import PredinavError

Rect = tuple[int, int, int, int]
"""x, y, width, height in pixels (y down)."""

TITLE_H = 24
"""Height of a panel's title bar."""

LEGEND_H = 44
"""Height of the top view's legend (two lines)."""


@dataclass(frozen=True)
class Layout:
    """The window: the top view on the left; the polar view, the grid module, the head direction
    ring and the place cells' activities on the right; the status line along the bottom."""

    width: int
    height: int
    top: Rect
    polar: Rect
    grid: Rect
    head_direction: Rect
    places: Rect
    status: Rect
    map_area: Rect
    """The part of the top view where the world and its legend are drawn (inside its title)."""
    world_size: tuple[int, int]
    """The world's width and height in BU."""

    @classmethod
    def for_world(
        cls, world_width: int, world_height: int, width: int = 1280, height: int = 768
    ) -> Layout:
        """The layout of a ``width`` x ``height`` window for a world of the given size (BU)."""
        if width < 960 or height < 600:
            raise PredinavError(
                f"the viewer window must be at least 960 x 600, got {width}x{height}"
            )
        if world_width < 1 or world_height < 1:
            raise PredinavError(f"world size must be positive, got {world_width}x{world_height}")
        m = 8
        status_h = 30
        right_w = 500
        body_h = height - status_h - 3 * m
        top = (m, m, width - right_w - 3 * m, body_h)
        rx = top[0] + top[2] + m
        polar_h = int(body_h * 0.34)
        square = (right_w - m) // 2
        mid_h = min(square, int(body_h * 0.36))
        polar = (rx, m, right_w, polar_h)
        grid = (rx, m + polar_h + m, square, mid_h)
        hd = (rx + square + m, grid[1], right_w - square - m, mid_h)
        py = grid[1] + mid_h + m
        places = (rx, py, right_w, m + body_h - py)
        status = (m, m + body_h + m, width - 2 * m, status_h)
        map_area = (top[0] + 6, top[1] + TITLE_H + 6, top[2] - 12, top[3] - TITLE_H - 12)
        return cls(
            width,
            height,
            top,
            polar,
            grid,
            hd,
            places,
            status,
            map_area,
            (int(world_width), int(world_height)),
        )

    # the top view's transform ---
    @property
    def scale(self) -> float:
        """Pixels per BU in the top view."""
        _, _, w, h = self.map_area
        return min(w / self.world_size[0], (h - LEGEND_H) / self.world_size[1])

    @property
    def map_rect(self) -> Rect:
        """The pixels the world occupies: centred in ``map_area`` with the legend below it."""
        x, y, w, h = self.map_area
        s = self.scale
        ww, wh = self.world_size[0] * s, self.world_size[1] * s
        y0 = y + (h - wh - LEGEND_H) / 2
        return (int(round(x + (w - ww) / 2)), int(round(y0)), int(ww), int(wh))

    @property
    def legend_y(self) -> int:
        """Top of the top view's legend (just below the map)."""
        _, y, _, h = self.map_rect
        return int(y + self.world_size[1] * self.scale + 8)

    def to_screen(self, xy: np.ndarray) -> np.ndarray:
        """World points (..., 2) in BU -> screen pixels (..., 2) (y down)."""
        x0, y0, _, _ = self.map_rect
        xy = np.asarray(xy, float)
        s = self.scale
        h = self.world_size[1] * s
        return np.stack([x0 + xy[..., 0] * s, y0 + h - xy[..., 1] * s], axis=-1)

    def to_world(self, px: tuple[float, float]) -> np.ndarray | None:
        """A screen pixel -> the world point (BU) under it, or None outside the map."""
        x0, y0, _, _ = self.map_rect
        s = self.scale
        w, h = self.world_size[0] * s, self.world_size[1] * s
        if not (x0 <= px[0] <= x0 + w and y0 <= px[1] <= y0 + h):
            return None
        return np.array([(px[0] - x0) / s, (y0 + h - px[1]) / s])

    def panels(self) -> dict[str, Rect]:
        """Every panel by name."""
        return {
            "top": self.top,
            "polar": self.polar,
            "grid": self.grid,
            "head_direction": self.head_direction,
            "places": self.places,
            "status": self.status,
        }
