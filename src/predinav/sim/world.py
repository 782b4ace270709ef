"""The block world of Sec. 5.1: unit blocks of a few colours on a grid, free space between them.

A world is a grid of cell codes, ``grid[row, col]`` with row 0 the southern row: cell (col, row)
spans x in [col, col + 1], y in [row, row + 1] (block units, BU). Code 0 is free space; a block's
code is its colour, and ``code - 1`` is its CueType (GREEN, RED, BLUE, YELLOW). Blocks are closed
squares: touching a block counts as meeting it (for rays and for the agent's disc).
Outside the grid there is nothing to see, and the agent may not go there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from predinav.context import CueType
from predinav.errors import ScenarioError

FREE: int = 0
"""The cell code of free space."""

LAYOUT_CODES: dict[str, int] = {".": 0, " ": 0, "#": 1, "R": 2, "B": 3, "Y": 4}
"""Layout characters of the scenario format and their cell codes ('#' green, 'R' red, ...)."""

CODE_CUE_TYPES: dict[int, CueType] = {
    1: CueType.GREEN,
    2: CueType.RED,
    3: CueType.BLUE,
    4: CueType.YELLOW,
}
"""The cue type (colour) of each block code."""

N_BLOCK_CODES: int = 5


@dataclass(frozen=True, eq=False)
class World:
    """A block grid (H, W) of int8 codes, read-only. ``width`` = W and ``height`` = H in BU."""

    grid: np.ndarray

    def __post_init__(self) -> None:
        grid = np.asarray(self.grid)
        if grid.ndim != 2 or grid.shape[0] < 1 or grid.shape[1] < 1:
            raise ScenarioError(f"a world grid must be a non-empty 2-D array, got {grid.shape}")
        if grid.size and (grid.min() < 0 or grid.max() >= N_BLOCK_CODES):
            raise ScenarioError(f"world cell codes must lie in 0..{N_BLOCK_CODES - 1}")
        grid = np.ascontiguousarray(grid, dtype=np.int8)
        grid.flags.writeable = False
        object.__setattr__(self, "grid", grid)

    @classmethod
    def from_rows(cls, rows: list[str]) -> World:
        """Build from layout rows given north first (as written in a scenario file)."""
        codes = [[LAYOUT_CODES[ch] for ch in row] for row in rows]
        return cls(np.array(codes[::-1], dtype=np.int8))

    @property
    def width(self) -> int:
        """Width in BU (number of columns)."""
        return int(self.grid.shape[1])

    @property
    def height(self) -> int:
        """Height in BU (number of rows)."""
        return int(self.grid.shape[0])

    @property
    def n_blocks(self) -> int:
        """How many cells hold a block."""
        return int(np.count_nonzero(self.grid))

    def code(self, col: int, row: int) -> int:
        """The cell code at (col, row); 0 (free) outside the grid."""
        if 0 <= col < self.width and 0 <= row < self.height:
            return int(self.grid[row, col])
        return FREE

    def is_block(self, col: int, row: int) -> bool:
        """Whether cell (col, row) holds a block (False outside the grid)."""
        return self.code(col, row) != FREE

    def cue_type(self, col: int, row: int) -> CueType | None:
        """The colour (CueType) of the block at (col, row), or None for free space."""
        return CODE_CUE_TYPES.get(self.code(col, row))

    def clearance(self, x: float, y: float) -> float:
        """Distance from (x, y) to the nearest block or to the grid's border (BU).

        Only blocks within 2 BU are examined; the result is capped at 2.0.
        """
        best = min(2.0, x, y, self.width - x, self.height - y)
        if best <= 0.0:
            return 0.0
        c0, c1 = int(np.floor(x - 2.0)), int(np.floor(x + 2.0))
        r0, r1 = int(np.floor(y - 2.0)), int(np.floor(y + 2.0))
        for row in range(max(r0, 0), min(r1, self.height - 1) + 1):
            for col in range(max(c0, 0), min(c1, self.width - 1) + 1):
                if self.grid[row, col] == FREE:
                    continue
                dx = max(col - x, 0.0, x - (col + 1))
                dy = max(row - y, 0.0, y - (row + 1))
                d = float(np.hypot(dx, dy))
                if d < best:
                    best = d
        return best

    def is_free(self, x: float, y: float, radius: float = 0.0) -> bool:
        """Whether a disc of ``radius`` at (x, y) lies in the grid and overlaps no block.

        Touching (distance exactly ``radius``) is allowed; overlapping is not. With radius 0 a
        point on a block's boundary is not free (blocks are closed).
        """
        if not (np.isfinite(x) and np.isfinite(y)):
            return False
        if radius <= 0.0:
            if not (0.0 <= x <= self.width and 0.0 <= y <= self.height):
                return False
            # a point is blocked by every closed cell that contains it
            cols = {int(np.floor(x)), int(np.ceil(x)) - 1}
            rows = {int(np.floor(y)), int(np.ceil(y)) - 1}
            return not any(self.is_block(c, r) for c in cols for r in rows)
        if x - radius < 0.0 or y - radius < 0.0:
            return False
        if x + radius > self.width or y + radius > self.height:
            return False
        grid = self.grid
        for row in range(int(math.floor(y - radius)), min(int(y + radius), self.height - 1) + 1):
            for col in range(int(math.floor(x - radius)), min(int(x + radius), self.width - 1) + 1):
                if grid[row, col] == FREE:
                    continue
                dx = max(col - x, 0.0, x - (col + 1))
                dy = max(row - y, 0.0, y - (row + 1))
                if dx * dx + dy * dy < radius * radius:
                    return False
        return True

    def segment_is_free(
        self, x0: float, y0: float, x1: float, y1: float, radius: float, step: float = 0.02
    ) -> tuple[bool, tuple[float, float] | None]:
        """Whether a disc can slide from (x0, y0) to (x1, y1); else the first blocked point.

        The disc is tested at n + 1 evenly spaced points (n = ceil(length / step)), each as
        ``is_free`` does, all points at once (long routes are checked when a scenario loads).
        """
        length = float(np.hypot(x1 - x0, y1 - y0))
        n = max(1, int(np.ceil(length / step)))
        if radius <= 0.0 or not all(map(math.isfinite, (x0, y0, x1, y1))):
            for k in range(n + 1):
                t = k / n
                x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
                if not self.is_free(x, y, radius):
                    return False, (x, y)
            return True, None
        t = np.arange(n + 1) / n  # (P,)
        xs, ys = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        bad = (xs - radius < 0.0) | (ys - radius < 0.0)
        bad |= (xs + radius > self.width) | (ys + radius > self.height)
        # the cells is_free examines: rows floor(y - r) .. min(floor(y + r), H - 1), same for
        # columns; at most ceil(2 r) + 1 of each
        span = int(math.ceil(2.0 * radius)) + 1
        r_lo = np.floor(ys - radius).astype(np.int64)
        c_lo = np.floor(xs - radius).astype(np.int64)
        r_hi = np.minimum(np.floor(ys + radius).astype(np.int64), self.height - 1)
        c_hi = np.minimum(np.floor(xs + radius).astype(np.int64), self.width - 1)
        r2 = radius * radius
        for dr in range(span):
            rows = r_lo + dr
            for dc in range(span):
                cols = c_lo + dc
                inside = (~bad) & (rows <= r_hi) & (cols <= c_hi)
                blocked = np.zeros_like(inside)
                blocked[inside] = self.grid[rows[inside], cols[inside]] != FREE
                dx = np.maximum(np.maximum(cols - xs, 0.0), xs - (cols + 1))
                dy = np.maximum(np.maximum(rows - ys, 0.0), ys - (rows + 1))
                bad |= blocked & (dx * dx + dy * dy < r2)
        if bad.any():
            k = int(np.argmax(bad))
            return False, (float(xs[k]), float(ys[k]))
        return True, None

    def free_cells(self) -> np.ndarray:
        """Centres (K, 2) of the free cells, in row-major order from the south-west."""
        rows, cols = np.nonzero(self.grid == FREE)
        return np.stack([cols + 0.5, rows + 0.5], axis=1).astype(np.float64)

    def layout_rows(self) -> list[str]:
        """The layout as scenario-file rows (north first)."""
        chars = {v: k for k, v in LAYOUT_CODES.items() if k != " "}
        return ["".join(chars[int(c)] for c in row) for row in self.grid[::-1]]
