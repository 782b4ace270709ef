"""Drawing the viewer's panels with pygame from a DisplayData snapshot (no model access here).

Colours follow the paper: blocks and face cues in their colours; inner corners yellow, outer
corners cyan, colour changes magenta (Fig. 8); the true path yellow and the estimated one cyan,
place cells blue points (Fig. 10); firing place cells pink and the active one in a green circle
(Fig. 2). pygame is passed in (imported lazily by the caller).
"""

from __future__ import annotations

import importlib
import math
from types import ModuleType

import numpy as np

from predinav.context import CueType
from predinav.plotting.scene import AGENT_COLOUR, BLOCK_COLOURS, CUE_COLOURS
from predinav.viewer.layout import TITLE_H, Layout, Rect
from predinav.viewer.state import DisplayData

RGB = tuple[int, int, int]


def hex_rgb(colour: str) -> RGB:
    """'#rrggbb' -> (r, g, b)."""
    c = colour.lstrip("#")
    return (int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16))


BACKGROUND: RGB = (20, 22, 27)
PANEL: RGB = (32, 35, 42)
PANEL_EDGE: RGB = (60, 64, 75)
TEXT: RGB = (228, 231, 238)
MUTED: RGB = (148, 154, 168)
FLOOR: RGB = (46, 50, 58)
FLOOR_LINE: RGB = (54, 58, 67)
TRUE_PATH: RGB = (255, 214, 0)
"""Ground truth: yellow (Fig. 10)."""
ESTIMATE: RGB = (0, 229, 255)
"""The estimated position: cyan (Fig. 10)."""
PLACE_CELL: RGB = (78, 128, 255)
"""Place cells: blue points (Fig. 10), the inactive ones of Fig. 2."""
FIRING: RGB = (255, 92, 190)
"""Place cells with firing activity: pink (Fig. 2)."""
ACTIVE: RGB = (60, 225, 95)
"""The active place cell: a green circle (Fig. 2)."""
SELECTED: RGB = (255, 255, 255)
AGENT: RGB = hex_rgb(AGENT_COLOUR)
FOV: RGB = (110, 168, 255)
EDGE: RGB = (120, 140, 190)
BLOCKS: dict[int, RGB] = {k: hex_rgb(v) for k, v in BLOCK_COLOURS.items()}
CUES: dict[int, RGB] = {k: hex_rgb(v) for k, v in CUE_COLOURS.items()}
PUNCTUAL = (int(CueType.INNER_CORNER), int(CueType.OUTER_CORNER), int(CueType.COLOUR_CHANGE))
FIRING_THRESHOLD = 0.3
"""A place cell whose activity exceeds this is drawn as firing (display only)."""

_VIRIDIS = np.array(
    [
        [68, 1, 84],
        [72, 40, 120],
        [62, 74, 137],
        [49, 104, 142],
        [38, 130, 142],
        [31, 158, 137],
        [53, 183, 121],
        [109, 205, 89],
        [180, 222, 44],
        [253, 231, 37],
    ],
    dtype=float,
)


def colormap(values: np.ndarray) -> np.ndarray:
    """Viridis-like colours (..., 3) uint8 of values in [0, 1]."""
    v = np.clip(np.nan_to_num(np.asarray(values, float)), 0.0, 1.0) * (len(_VIRIDIS) - 1)
    lo = np.floor(v).astype(int)
    hi = np.minimum(lo + 1, len(_VIRIDIS) - 1)
    t = (v - lo)[..., None]
    return np.round(_VIRIDIS[lo] * (1 - t) + _VIRIDIS[hi] * t).astype(np.uint8)


class Renderer:
    """Draws every panel of a frame onto a pygame Surface of the layout's size."""

    def __init__(self, layout: Layout, pygame: ModuleType) -> None:
        self.layout = layout
        self.pg = pygame
        self.gfx = importlib.import_module("pygame.gfxdraw")
        pygame.font.init()
        self.font = _font(pygame, 15)
        self.small = _font(pygame, 12)
        self.title_font = _font(pygame, 15, bold=True)
        self._world_surface = None
        self._world_id: int | None = None
        self.bars: list[tuple[tuple[int, int, int, int], int]] = []
        """The place cell bars of the last frame: (x, y, w, h) of the bar's column, cell id."""

    # the frame ---
    def draw(self, surface, data: DisplayData) -> None:
        """The whole frame."""
        surface.fill(BACKGROUND)
        lay = self.layout
        self.top_view(surface, lay.top, data)
        self.polar_view(surface, lay.polar, data)
        self.grid_panel(surface, lay.grid, data)
        self.head_direction_panel(surface, lay.head_direction, data)
        self.place_panel(surface, lay.places, data)
        self.status_line(surface, lay.status, data)

    # helpers ---
    def _panel(self, surface, rect: Rect, title: str, note: str = "") -> Rect:
        pg = self.pg
        pg.draw.rect(surface, PANEL, rect, border_radius=6)
        pg.draw.rect(surface, PANEL_EDGE, rect, width=1, border_radius=6)
        x, y, w, _ = rect
        self._text(surface, title, (x + 10, y + 5), self.title_font, TEXT)
        if note:
            img = self.small.render(note, True, MUTED)
            surface.blit(img, (x + w - img.get_width() - 10, y + 7))
        pg.draw.line(surface, PANEL_EDGE, (x + 1, y + TITLE_H), (x + w - 2, y + TITLE_H))
        return (x, y + TITLE_H, w, rect[3] - TITLE_H)

    def _text(
        self,
        surface,
        text: str,
        pos: tuple[float, float],
        font=None,
        colour: RGB = TEXT,
        anchor: str = "topleft",
    ) -> None:
        img = (font or self.font).render(text, True, colour)
        r = img.get_rect(**{anchor: (int(pos[0]), int(pos[1]))})
        surface.blit(img, r)

    def _circle(self, surface, colour: RGB, centre, radius: float, width: int = 0) -> None:
        gfx = self.gfx
        # plain floats: rounding NumPy scalars one by one is what made hundreds of circles slow
        cx, cy = float(centre[0]), float(centre[1])
        x, y, r = round(cx), round(cy), max(1, round(float(radius)))
        if width == 0:
            gfx.filled_circle(surface, x, y, r, colour)
            gfx.aacircle(surface, x, y, r, colour)
        else:
            for k in range(width):
                gfx.aacircle(surface, x, y, r - k, colour)

    def _polyline(self, surface, colour: RGB, points: np.ndarray, width: int) -> None:
        """Lines through the points, broken where a point is nan."""
        ok = np.all(np.isfinite(points), axis=1)
        if not np.any(ok):
            return
        breaks = np.flatnonzero(np.diff(ok.astype(int)) != 0) + 1
        for seg, good in zip(np.split(points, breaks), np.split(ok, breaks), strict=True):
            if good[0] and seg.shape[0] >= 2:
                self.pg.draw.lines(surface, colour, False, seg.tolist(), width)

    # top view (Fig. 2, 8a, 10) ---
    def _world_layer(self, data: DisplayData):
        """The blocks, drawn once per world."""
        pg = self.pg
        lay = self.layout
        if self._world_surface is not None and self._world_id == id(data.world):
            return self._world_surface
        _, _, w, h = lay.map_rect
        layer = pg.Surface((w, h))
        layer.fill(FLOOR)
        s = lay.scale
        grid = data.world.grid
        for col in range(1, data.world.width):
            pg.draw.line(layer, FLOOR_LINE, (col * s, 0), (col * s, h))
        for row in range(1, data.world.height):
            pg.draw.line(layer, FLOOR_LINE, (0, row * s), (w, row * s))
        for row, col in zip(*np.nonzero(grid), strict=True):
            colour = BLOCKS[int(grid[row, col]) - 1]
            x0 = int(math.floor(col * s))
            y0 = int(math.floor(h - (row + 1) * s))
            x1 = int(math.floor((col + 1) * s))
            y1 = int(math.floor(h - row * s))
            pg.draw.rect(layer, colour, (x0, y0, x1 - x0, y1 - y0))
            darker = tuple(int(c * 0.72) for c in colour)
            pg.draw.rect(layer, darker, (x0, y0, x1 - x0, y1 - y0), width=1)
        self._world_surface = layer
        self._world_id = id(data.world)
        return layer

    def top_view(self, surface, rect: Rect, data: DisplayData) -> None:
        pg = self.pg
        lay = self.layout
        w, h = data.world.width, data.world.height
        self._panel(surface, rect, f"Top view: {data.label}", f"{w} x {h} BU")
        mx, my, mw, mh = lay.map_rect
        surface.blit(self._world_layer(data), (mx, my))
        clip = surface.get_clip()
        surface.set_clip(pg.Rect(lay.map_rect))

        # the field of view: the polygon of the rays, translucent
        pose = data.true_pose
        far = float(np.hypot(w, h))
        ang = pose[2] + data.ray_angles
        hits = np.where(
            np.isfinite(data.ray_hits),
            data.ray_hits,
            pose[:2] + far * np.stack([np.cos(ang), np.sin(ang)], axis=1),
        )
        poly = lay.to_screen(np.vstack([pose[:2], hits]))
        overlay = pg.Surface((mw, mh), pg.SRCALPHA)
        pg.draw.polygon(overlay, (*FOV, 52), (poly - (mx, my)).tolist())
        surface.blit(overlay, (mx, my))

        # the active grid module's cells (Fig. 10 repeats the module on the floor)
        if np.any(np.isfinite(data.grid_lattice)):
            pts = lay.to_screen(data.grid_lattice)
            n = data.grid_activity.shape[0]
            act = data.grid_activity.reshape(-1)
            top = float(np.max(act)) if act.size else 0.0
            norm = act / top if top > 0 else np.zeros_like(act)
            cols = colormap(norm).astype(int).tolist()
            norm_l = norm.tolist()
            for k, (px, py) in enumerate(pts.tolist()):
                i, j = divmod(k, n)
                border = max(abs(i - n // 2), abs(j - n // 2)) == n // 2
                if norm_l[k] < 0.25:  # a quiet cell: a faint lattice point
                    colour, r = (96, 102, 118) if border else (78, 84, 98), 1.4
                else:
                    colour, r = tuple(cols[k][:3]), 1.6 + 1.6 * norm_l[k]
                self._circle(surface, colour, (px, py), r)

        # graph edges and place cells (Fig. 2, 10)
        for a, b in lay.to_screen(data.edges).tolist():
            pg.draw.aaline(surface, EDGE, a, b)
        self._polyline(surface, TRUE_PATH, lay.to_screen(data.true_trail), 3)
        self._polyline(surface, ESTIMATE, lay.to_screen(data.estimate_trail), 1)
        cell_px = lay.to_screen(data.cell_xy)
        shown = np.all(np.isfinite(cell_px), axis=1).tolist()
        acts = data.place_activity.tolist() if data.place_activity.size else None
        for k, (cid, p) in enumerate(zip(data.cell_ids.tolist(), cell_px.tolist(), strict=True)):
            if not shown[k]:
                continue
            act = acts[k] if acts is not None else 0.0
            colour = FIRING if act > FIRING_THRESHOLD else PLACE_CELL
            self._circle(surface, colour, p, 4.5 if act > FIRING_THRESHOLD else 3.5)
            if cid == data.active_cell:
                self._circle(surface, ACTIVE, p, 9, width=2)
            if cid == data.selected_cell:
                self._circle(surface, SELECTED, p, 12, width=2)
                self._text(surface, f"goal {cid}", (p[0] + 13, p[1] - 18), self.small, SELECTED)

        # the estimated pose (cyan) and the true agent (blue disc, white nose)
        est = data.global_estimate
        if np.all(np.isfinite(est)):
            self._arrow(surface, lay.to_screen(est[:2]), est[2], ESTIMATE, 0.55 * lay.scale + 6)
        c = lay.to_screen(pose[:2])
        radius = max(5.0, 0.2 * lay.scale)
        self._circle(surface, AGENT, c, radius)
        self._circle(surface, (255, 255, 255), c, radius, width=1)
        nose = c + (radius + 5) * np.array([math.cos(pose[2]), -math.sin(pose[2])])
        pg.draw.line(surface, (255, 255, 255), c.tolist(), nose.tolist(), 2)
        surface.set_clip(clip)
        self._legend(surface, rect)

    def _arrow(self, surface, at: np.ndarray, heading: float, colour: RGB, size: float) -> None:
        u = np.array([math.cos(heading), -math.sin(heading)])
        v = np.array([-u[1], u[0]])
        tip = at + u * size
        left = at - u * size * 0.45 + v * size * 0.5
        right = at - u * size * 0.45 - v * size * 0.5
        pts = [tip.tolist(), left.tolist(), (at - u * size * 0.15).tolist(), right.tolist()]
        self.pg.draw.polygon(surface, colour, pts, width=2)

    def _legend(self, surface, rect: Rect) -> None:
        x, y, w, h = rect
        ly = self.layout.legend_y
        items = [
            ("line", TRUE_PATH, "true path"),
            ("line", ESTIMATE, "estimated path and pose"),
            ("dot", AGENT, "agent"),
            ("dot", PLACE_CELL, "place cell"),
            ("dot", FIRING, "firing"),
            ("ring", ACTIVE, "active"),
            ("line", EDGE, "graph edge"),
        ]
        cx = x + 12
        for kind, colour, label in items:
            cy = ly + 8
            if kind == "line":
                self.pg.draw.line(surface, colour, (cx, cy), (cx + 16, cy), 3)
                cx += 20
            elif kind == "dot":
                self._circle(surface, colour, (cx + 5, cy), 5)
                cx += 14
            else:
                self._circle(surface, colour, (cx + 6, cy), 7, width=2)
                cx += 17
            img = self.small.render(label, True, TEXT)
            surface.blit(img, (cx, cy - img.get_height() // 2))
            cx += img.get_width() + 14
        keys = (
            "arrows drive   F route   R repeat   H homing   click + S shortcut   "
            "U update   space pause   +/- speed   Ctrl+S save   P screenshot   Esc quit"
        )
        self._text(surface, keys, (x + 12, ly + 22), self.small, MUTED)

    # polar view (Fig. 8b) ---
    def polar_view(self, surface, rect: Rect, data: DisplayData) -> None:
        pg = self.pg
        inner = self._panel(
            surface, rect, "Polar view", f"180 deg, d' = tanh(d / {data.depth_scale:g})"
        )
        x, y, w, h = inner
        radius = min(w / 2 - 16, h - 26)
        cx, cy = x + w / 2, y + h - 12

        def at(theta: np.ndarray, r: np.ndarray) -> np.ndarray:
            return np.stack([cx - radius * r * np.sin(theta), cy - radius * r * np.cos(theta)], -1)

        angles = data.ray_angles
        if angles.size:
            step = float(np.median(np.diff(angles))) if angles.size > 1 else math.pi
            lo, hi = angles - step / 2, angles + step / 2
            depth = np.clip(data.polar_depth, 0.0, 1.0)
            near = at(lo, depth), at(hi, depth)
            far = at(lo, np.ones_like(depth)), at(hi, np.ones_like(depth))
            centre = [cx, cy]
            n0, n1 = near[0].tolist(), near[1].tolist()
            f0, f1 = far[0].tolist(), far[1].tolist()
            ray_colours = np.asarray(data.ray_colours).astype(int).tolist()
            for k in range(angles.size):
                pg.draw.polygon(surface, FLOOR, [centre, n0[k], n1[k]])
                colour = BLOCKS.get(ray_colours[k])
                if colour is not None:
                    pg.draw.polygon(surface, colour, [n0[k], n1[k], f1[k], f0[k]])
        # depth rings and bearing spokes
        for d in (2.0, 5.0, 10.0, 20.0):
            r = math.tanh(d / data.depth_scale)
            rr = radius * r
            box = pg.Rect(int(cx - rr), int(cy - rr), int(2 * rr), int(2 * rr))
            pg.draw.arc(surface, (200, 204, 214), box, 0.0, math.pi, 1)
            label = f"{d:g} BU" if d == 20.0 else f"{d:g}"
            self._text(surface, label, (cx + rr + 2, cy + 1), self.small, MUTED)
        for deg in (-90, -45, 0, 45, 90):
            end = at(np.array(math.radians(deg)), np.array(1.02))
            pg.draw.aaline(surface, (110, 114, 126), (cx, cy), end.tolist())
        # the agent at the centre, in blue (Fig. 8b)
        pg.draw.polygon(surface, AGENT, [(cx, cy - 11), (cx - 7, cy + 1), (cx + 7, cy + 1)])
        # cues: face cues as small dots, punctual cues as rings in the paper's colours
        if data.cue_types.size:
            bearings = np.arctan2(data.cue_xy[:, 1], data.cue_xy[:, 0])
            pts = at(bearings, data.cue_depth)
            for t, p in zip(data.cue_types, pts, strict=True):
                t = int(t)
                if t in PUNCTUAL:
                    self._circle(surface, CUES[t], p, 6, width=2)
                else:
                    self._circle(surface, (255, 255, 255), p, 2)
        # legend
        ly = y + 6
        for t, label in (
            (CueType.INNER_CORNER, "inner corner"),
            (CueType.OUTER_CORNER, "outer corner"),
            (CueType.COLOUR_CHANGE, "colour change"),
        ):
            self._circle(surface, CUES[int(t)], (x + 16, ly + 7), 5, width=2)
            self._text(surface, label, (x + 26, ly), self.small, TEXT)
            ly += 16
        self._circle(surface, (255, 255, 255), (x + 16, ly + 7), 2)
        self._text(surface, "face cue", (x + 26, ly), self.small, TEXT)
        self._text(
            surface,
            f"{data.cue_types.size} cues",
            (x + w - 10, y + 6),
            self.small,
            MUTED,
            anchor="topright",
        )

    # grid module (Fig. 9, 14) ---
    def grid_panel(self, surface, rect: Rect, data: DisplayData) -> None:
        pg = self.pg
        act = data.grid_activity
        n = act.shape[0]
        top = float(np.max(act)) if act.size else 0.0
        inner = self._panel(surface, rect, f"Grid module {n} x {n}", f"max {top:.1f}")
        x, y, w, h = inner
        side = min(w - 20, h - 24)
        cell = side / n
        x0, y0 = x + (w - side) / 2, y + 8
        cols = colormap(act / top if top > 0 else np.zeros_like(act))
        for i in range(n):
            for j in range(n):
                px = x0 + i * cell
                py = y0 + (n - 1 - j) * cell
                r = pg.Rect(int(px), int(py), int(math.ceil(cell)), int(math.ceil(cell)))
                pg.draw.rect(surface, tuple(int(c) for c in cols[i, j]), r)
        # the border ring (Sec. 4.5) and the most active cell
        pg.draw.rect(surface, (235, 235, 240), (int(x0), int(y0), int(side), int(side)), 1)
        pg.draw.rect(
            surface,
            (150, 150, 160),
            (int(x0 + cell), int(y0 + cell), int(side - 2 * cell), int(side - 2 * cell)),
            1,
        )
        if data.grid_best is not None:
            i, j = data.grid_best
            r = (int(x0 + i * cell), int(y0 + (n - 1 - j) * cell), int(cell) + 1, int(cell) + 1)
            pg.draw.rect(surface, (255, 255, 255), r, 2)
        self._text(
            surface,
            "border ring: new place cell",
            (x + w / 2, y0 + side + 4),
            self.small,
            MUTED,
            anchor="midtop",
        )

    # head direction cells (Sec. 4.2) ---
    def head_direction_panel(self, surface, rect: Rect, data: DisplayData) -> None:
        pg = self.pg
        act = data.hd_activity
        inner = self._panel(surface, rect, "Head direction cells", f"N = {act.size}")
        x, y, w, h = inner
        cx, cy = x + w / 2, y + h / 2 + 2
        big = min(w, h) / 2 - 24
        small = big * 0.5
        top = float(np.max(act)) if act.size else 0.0
        norm = act / top if top > 0 else np.zeros_like(act)
        self._circle(surface, (70, 74, 86), (cx, cy), small, width=1)
        self._circle(surface, (70, 74, 86), (cx, cy), big, width=1)
        cols = colormap(norm).astype(int).tolist()
        n = max(act.size, 1)
        a = data.hd_origin + 2 * math.pi * np.arange(act.size) / n  # each cell's world direction
        ux, uy = np.cos(a), -np.sin(a)
        r1 = small + norm * (big - small)
        p0 = np.stack([cx + small * ux, cy + small * uy], axis=1).tolist()
        p1 = np.stack([cx + r1 * ux, cy + r1 * uy], axis=1).tolist()
        for k in range(act.size):
            pg.draw.line(surface, cols[k], p0[k], p1[k], 2)
        # the estimate: a cyan hand to the ring; the truth: a yellow pointer outside it
        a = data.hd_origin + data.hd_estimate
        u = (math.cos(a), -math.sin(a))
        pg.draw.line(surface, ESTIMATE, (cx, cy), (cx + big * u[0], cy + big * u[1]), 2)
        a = data.hd_origin + data.hd_true
        u = np.array([math.cos(a), -math.sin(a)])
        v = np.array([-u[1], u[0]])
        c = np.array([cx, cy])
        tip = c + (big + 2) * u
        pointer = [tip, c + (big + 13) * u + 6 * v, c + (big + 13) * u - 6 * v]
        pg.draw.polygon(surface, TRUE_PATH, [p.tolist() for p in pointer])
        self._text(surface, "E", (cx + big + 16, cy), self.small, MUTED, anchor="midleft")
        self._text(surface, "N", (cx, cy - big - 15), self.small, MUTED, anchor="midbottom")
        est = math.degrees(data.hd_origin + data.hd_estimate) % 360  # world headings
        tru = math.degrees(data.hd_origin + data.hd_true) % 360
        self._text(surface, f"est {est:5.1f}", (cx, cy - 8), self.small, ESTIMATE, anchor="center")
        self._text(
            surface, f"true {tru:5.1f}", (cx, cy + 8), self.small, TRUE_PATH, anchor="center"
        )

    # place cells (Eq. 1) ---
    def place_panel(self, surface, rect: Rect, data: DisplayData) -> None:
        pg = self.pg
        ids, act = data.cell_ids, data.place_activity
        x, y, w, h = rect
        max_bars = max(1, (w - 56) // 4)
        shown = np.arange(ids.size)
        note = f"{ids.size} place cells"
        if ids.size > max_bars:
            keep = np.argsort(-act, kind="stable")[:max_bars]
            if data.active_cell is not None:
                ak = np.flatnonzero(ids == data.active_cell)
                if ak.size and ak[0] not in keep:
                    keep[-1] = ak[0]
            shown = np.sort(keep)
            note = f"the {max_bars} most active of {ids.size}"
        x, y, w, h = self._panel(surface, rect, "Place cells' activity (Eq. 1)", note)
        left, right = x + 40, x + w - 12
        top_y, bottom_y = y + 12, y + h - 24
        zero = (top_y + bottom_y) / 2
        half = (bottom_y - top_y) / 2
        for v in (1.0, 0.5, 0.0, -0.5, -1.0):
            yy = zero - v * half
            pg.draw.line(surface, (58, 62, 72) if v else (120, 124, 136), (left, yy), (right, yy))
            self._text(
                surface,
                f"{v:+.1f}" if v else "0",
                (left - 6, yy),
                self.small,
                MUTED,
                anchor="midright",
            )
        if shown.size == 0:
            self._text(
                surface,
                "no place cell yet",
                ((left + right) / 2, zero),
                self.font,
                MUTED,
                anchor="center",
            )
            return
        self.bars = []
        bw = min((right - left) / shown.size, 36.0)
        x_start = left + ((right - left) - bw * shown.size) / 2
        label_every = max(1, int(math.ceil(28 / bw)))
        active_n = next((n for n, k in enumerate(shown) if ids[k] == data.active_cell), -99)
        for n, k in enumerate(shown):
            v = float(np.clip(act[k], -1.0, 1.0))
            bx = x_start + n * bw
            colour = FIRING if v > 0 else PLACE_CELL
            y0, y1 = sorted((zero, zero - v * half))
            r = pg.Rect(int(bx + 0.15 * bw), int(y0), max(1, int(0.7 * bw)), max(1, int(y1 - y0)))
            pg.draw.rect(surface, colour, r)
            cid = int(ids[k])
            self.bars.append(((int(bx), int(top_y), max(1, int(bw)), int(bottom_y - top_y)), cid))
            if cid == data.active_cell:
                pg.draw.rect(surface, ACTIVE, r.inflate(4, 4), 2)
            if cid == data.selected_cell:
                pg.draw.rect(surface, SELECTED, r.inflate(8, 8), 1)
            regular = n % label_every == 0 and abs(n - active_n) >= label_every
            if regular or cid == data.active_cell:
                colour = ACTIVE if cid == data.active_cell else MUTED
                self._text(
                    surface,
                    str(cid),
                    (bx + bw / 2, bottom_y + 4),
                    self.small,
                    colour,
                    anchor="midtop",
                )

    # status line ---
    def status_line(self, surface, rect: Rect, data: DisplayData) -> None:
        pg = self.pg
        pg.draw.rect(surface, PANEL, rect, border_radius=6)
        pg.draw.rect(surface, PANEL_EDGE, rect, width=1, border_radius=6)
        x, y, w, h = rect
        le = data.local_estimate
        cell = "-" if data.active_cell is None else str(data.active_cell)
        ge = data.global_estimate
        if np.all(np.isfinite(ge)):
            glob = f"({ge[0]:.2f}, {ge[1]:.2f}) BU {math.degrees(ge[2]) % 360:.1f} deg"
            err = f"error {data.error_bu:.2f} BU {data.error_deg:.1f} deg"
        else:
            glob, err = "not connected", "error -"
        mode = data.mode.value + (" (paused)" if data.paused else "")
        parts = [
            f"step {data.step}",
            f"{mode} x{data.steps_per_frame}",
            f"estimate {glob} [cell {cell}: ({le[0]:+.2f}, {le[1]:+.2f})]",
            err,
            f"{data.fps:.0f} fps",
            f"update {'on' if data.context_update else 'off'}",
        ]
        cx = x + 10
        for k, part in enumerate(parts):
            colour = ESTIMATE if part.startswith("estimate") else TEXT
            if part.startswith("error"):
                colour = TRUE_PATH
            img = self.font.render(part, True, colour)
            surface.blit(img, (cx, y + (h - img.get_height()) // 2))
            cx += img.get_width() + (18 if k < len(parts) - 1 else 0)
        if data.message:
            img = self.font.render(data.message, True, MUTED)
            surface.blit(
                img, (max(cx + 18, x + w - img.get_width() - 10), y + (h - img.get_height()) // 2)
            )


def _font(pygame: ModuleType, size: int, bold: bool = False):
    """DejaVu Sans where fontconfig finds it, else pygame's bundled font."""
    path = pygame.font.match_font("dejavusans", bold=bold)
    if path:
        return pygame.font.Font(path, size)
    return pygame.font.Font(None, size + 4)
