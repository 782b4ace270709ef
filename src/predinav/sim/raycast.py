"""Exact ray casting on the block grid: per ray the first block face hit (Sec. 5.1).

Two implementations of one specification:

- ``cast_rays_reference``: brute force, plainly the specification. Every exposed block face is a
  closed unit segment; a ray returns the nearest intersection over all faces.
- ``cast_rays``: grid traversal (Amanatides & Woo DDA) compiled with numba (cache=True); the one
  the simulator uses. Tests hold it to the reference.

Rules at the grid's singular places (blocks are closed squares, so touching is hitting):

- A ray that passes exactly through a grid vertex stops there if any block has that vertex as a
  corner on the far side of it. In particular **no ray passes between two diagonally touching
  blocks**: it stops at their shared corner (and a ray that merely grazes a block's corner stops).
  The face reported is then, in order of preference, the face of the block across the x line,
  the block across the y line, then the diagonal block's face across the x line.
- A ray that runs exactly along a grid line hits the first block that touches the line.
- Outside the grid there is nothing: a ray that leaves it, or goes beyond ``max_range``, hits
  nothing (colour -1, range inf).

Faces: side 0 east (+x), 1 north (+y), 2 west (-x), 3 south (-y); ``face_id = (row * W + col)
* 4 + side``. ``face_u`` in [0, 1] is the hit's position along the face in the direction of the
block's counter-clockwise outline (tangent = outward normal rotated by +90 degrees), so that a
face's centre is ``hit + (0.5 - u) * tangent`` (a camera sees the block's outline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from predinav.sim.world import World

NORMALS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
"""Outward normal of each face side (east, north, west, south)."""

_EPS = 1e-12


@dataclass(frozen=True, eq=False)
class RayScan:
    """Per-ray results of one cast, n rays.

    angles (n,) rad, egocentric (CCW, 0 = straight ahead); ranges (n,) BU (inf: nothing hit);
    colours (n,) int8 CueType of the block hit or -1; face_ids (n,) int64 or -1; face_u (n,);
    hit_xy (n, 2) world-frame hit points (nan: none); normals (n, 2) world-frame outward normals
    of the faces hit (0: none).
    """

    angles: np.ndarray
    ranges: np.ndarray
    colours: np.ndarray
    face_ids: np.ndarray
    face_u: np.ndarray
    hit_xy: np.ndarray
    normals: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """Mask (n,) of the rays that hit a block."""
        return self.colours >= 0

    def __len__(self) -> int:
        return int(self.angles.shape[0])


@numba.njit(cache=True, nogil=True)
def _face_u(side: int, col: int, row: int, hx: float, hy: float) -> float:
    if side == 0:
        u = hy - row
    elif side == 1:
        u = (col + 1) - hx
    elif side == 2:
        u = (row + 1) - hy
    else:
        u = hx - col
    return min(1.0, max(0.0, u))


@numba.njit(cache=True, nogil=True)
def _cast_one(grid, ox, oy, dx, dy, max_range):
    """One ray: returns (t, code, col, row, side, hx, hy); code 0 when nothing is hit."""
    h, w = grid.shape
    cx = int(math.floor(ox))
    cy = int(math.floor(oy))
    if abs(dx) < 1e-15:
        dx = 0.0
    if abs(dy) < 1e-15:
        dy = 0.0
    if 0 <= cx < w and 0 <= cy < h and grid[cy, cx] != 0:
        return 0.0, grid[cy, cx], cx, cy, -1, ox, oy
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    inf = math.inf
    if dx != 0.0:
        t_max_x = ((cx + 1 - ox) / dx) if dx > 0 else ((cx - ox) / dx)
        t_dx = 1.0 / abs(dx)
    else:
        t_max_x = inf
        t_dx = inf
    if dy != 0.0:
        t_max_y = ((cy + 1 - oy) / dy) if dy > 0 else ((cy - oy) / dy)
        t_dy = 1.0 / abs(dy)
    else:
        t_max_y = inf
        t_dy = inf
    # a ray exactly along a grid line also meets the blocks on the line's other side
    on_line_y = dy == 0.0 and oy == math.floor(oy)
    on_line_x = dx == 0.0 and ox == math.floor(ox)
    while True:
        if t_max_x < t_max_y - _EPS:
            t = t_max_x
            if t > max_range:
                break
            cx += sx
            t_max_x += t_dx
            if not (0 <= cx < w):
                break
            side = 2 if sx > 0 else 0
            if 0 <= cy < h and grid[cy, cx] != 0:
                return t, grid[cy, cx], cx, cy, side, (cx if sx > 0 else cx + 1.0), oy + t * dy
            if on_line_y and 0 <= cy - 1 < h and grid[cy - 1, cx] != 0:
                return t, grid[cy - 1, cx], cx, cy - 1, side, (cx if sx > 0 else cx + 1.0), oy
        elif t_max_y < t_max_x - _EPS:
            t = t_max_y
            if t > max_range:
                break
            cy += sy
            t_max_y += t_dy
            if not (0 <= cy < h):
                break
            side = 3 if sy > 0 else 1
            if 0 <= cx < w and grid[cy, cx] != 0:
                return t, grid[cy, cx], cx, cy, side, ox + t * dx, (cy if sy > 0 else cy + 1.0)
            if on_line_x and 0 <= cx - 1 < w and grid[cy, cx - 1] != 0:
                return t, grid[cy, cx - 1], cx - 1, cy, side, ox, (cy if sy > 0 else cy + 1.0)
        else:
            # exactly through a grid vertex: closed blocks stop the ray at their corner
            t = t_max_x
            if t > max_range or t == inf:
                break
            vx = cx + 1.0 if sx > 0 else float(cx)
            vy = cy + 1.0 if sy > 0 else float(cy)
            nx_ = cx + sx
            ny_ = cy + sy
            side_x = 2 if sx > 0 else 0
            side_y = 3 if sy > 0 else 1
            if 0 <= nx_ < w and 0 <= cy < h and grid[cy, nx_] != 0:
                return t, grid[cy, nx_], nx_, cy, side_x, vx, vy
            if 0 <= cx < w and 0 <= ny_ < h and grid[ny_, cx] != 0:
                return t, grid[ny_, cx], cx, ny_, side_y, vx, vy
            if 0 <= nx_ < w and 0 <= ny_ < h and grid[ny_, nx_] != 0:
                return t, grid[ny_, nx_], nx_, ny_, side_x, vx, vy
            cx = nx_
            cy = ny_
            t_max_x += t_dx
            t_max_y += t_dy
            if not (0 <= cx < w and 0 <= cy < h):
                break
    return inf, 0, -1, -1, -1, math.nan, math.nan


@numba.njit(cache=True, nogil=True)
def _cast_rays_kernel(
    grid, ox, oy, heading, angles, max_range, ranges, colours, face_ids, face_u, hit_xy, normals
):
    h, w = grid.shape
    for i in range(angles.shape[0]):
        a = heading + angles[i]
        dx = math.cos(a)
        dy = math.sin(a)
        t, code, col, row, side, hx, hy = _cast_one(grid, ox, oy, dx, dy, max_range)
        if code == 0:
            ranges[i] = math.inf
            colours[i] = -1
            face_ids[i] = -1
            face_u[i] = math.nan
            hit_xy[i, 0] = math.nan
            hit_xy[i, 1] = math.nan
            normals[i, 0] = 0.0
            normals[i, 1] = 0.0
            continue
        ranges[i] = t
        colours[i] = code - 1
        hit_xy[i, 0] = hx
        hit_xy[i, 1] = hy
        if side < 0:
            face_ids[i] = -1
            face_u[i] = math.nan
            normals[i, 0] = 0.0
            normals[i, 1] = 0.0
        else:
            face_ids[i] = (row * w + col) * 4 + side
            face_u[i] = _face_u(side, col, row, hx, hy)
            normals[i, 0] = NORMALS[side, 0]
            normals[i, 1] = NORMALS[side, 1]


def _empty_scan_arrays(n: int) -> tuple[np.ndarray, ...]:
    return (
        np.empty(n),
        np.empty(n, np.int8),
        np.empty(n, np.int64),
        np.empty(n),
        np.empty((n, 2)),
        np.empty((n, 2)),
    )


def cast_rays(
    world: World, x: float, y: float, heading: float, angles: np.ndarray, max_range: float
) -> RayScan:
    """Cast rays from (x, y) at ``heading + angles`` (rad); the fast grid traversal."""
    angles = np.ascontiguousarray(angles, dtype=np.float64)
    ranges, colours, face_ids, face_u, hit_xy, normals = _empty_scan_arrays(angles.shape[0])
    _cast_rays_kernel(
        world.grid, float(x), float(y), float(heading), angles, float(max_range),
        ranges, colours, face_ids, face_u, hit_xy, normals,
    )  # fmt: skip
    return RayScan(angles, ranges, colours, face_ids, face_u, hit_xy, normals)


def exposed_faces(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every block face not covered by another block: cells (F, 2) as (col, row), sides (F,),
    segment end points (F, 2, 2) in counter-clockwise outline order, codes (F,)."""
    cells, sides, segs, codes = [], [], [], []
    g = world.grid
    for row, col in zip(*np.nonzero(g), strict=True):
        for side, (ddx, ddy) in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1))):
            if world.is_block(col + ddx, row + ddy):
                continue
            c, r = float(col), float(row)
            corners = {
                0: ((c + 1, r), (c + 1, r + 1)),
                1: ((c + 1, r + 1), (c, r + 1)),
                2: ((c, r + 1), (c, r)),
                3: ((c, r), (c + 1, r)),
            }[side]
            cells.append((col, row))
            sides.append(side)
            segs.append(corners)
            codes.append(int(g[row, col]))
    return (
        np.array(cells, dtype=np.int64).reshape(-1, 2),
        np.array(sides, dtype=np.int64),
        np.array(segs, dtype=np.float64).reshape(-1, 2, 2),
        np.array(codes, dtype=np.int64),
    )


def cast_rays_reference(
    world: World, x: float, y: float, heading: float, angles: np.ndarray, max_range: float
) -> RayScan:
    """Cast rays by brute force: the nearest intersection of each ray with every exposed face.

    The plain specification of ``cast_rays`` (slow; for tests). Rays that start inside a block
    are not supported here.
    """
    angles = np.asarray(angles, dtype=np.float64)
    n = angles.shape[0]
    cells, sides, segs, codes = exposed_faces(world)
    d = np.stack([np.cos(heading + angles), np.sin(heading + angles)], axis=1)  # (n, 2)
    a = segs[:, 0, :]  # (F, 2)
    e = segs[:, 1, :] - segs[:, 0, :]  # (F, 2)
    # solve o + t d = a + s e  for t >= 0, s in [0, 1]
    denom = d[:, None, 0] * (-e[None, :, 1]) - d[:, None, 1] * (-e[None, :, 0])  # (n, F)
    rx = a[None, :, 0] - x
    ry = a[None, :, 1] - y
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rx * (-e[None, :, 1]) - ry * (-e[None, :, 0])) / denom
        s = (d[:, None, 0] * ry - d[:, None, 1] * rx) / denom
    tol = 1e-12
    ok = (denom != 0) & (t >= 0) & (s >= -tol) & (s <= 1 + tol) & (t <= max_range)
    t = np.where(ok, t, np.inf)
    best = np.argmin(t, axis=1) if t.shape[1] else np.zeros(n, dtype=np.int64)
    ranges = t[np.arange(n), best] if t.shape[1] else np.full(n, np.inf)
    ranges, colours, face_ids, face_u, hit_xy, normals = (
        ranges.copy(), *_empty_scan_arrays(n)[1:]
    )  # fmt: skip
    w = world.width
    for i in range(n):
        if not np.isfinite(ranges[i]):
            colours[i], face_ids[i], face_u[i] = -1, -1, np.nan
            hit_xy[i] = np.nan
            normals[i] = 0.0
            continue
        f = best[i]
        col, row = cells[f]
        side = int(sides[f])
        hx, hy = x + ranges[i] * d[i, 0], y + ranges[i] * d[i, 1]
        if side in (0, 2):
            hx = float(segs[f, 0, 0])
        else:
            hy = float(segs[f, 0, 1])
        colours[i] = codes[f] - 1
        face_ids[i] = (row * w + col) * 4 + side
        face_u[i] = float(_face_u(side, int(col), int(row), hx, hy))
        hit_xy[i] = (hx, hy)
        normals[i] = NORMALS[side]
    return RayScan(angles, ranges, colours, face_ids, face_u, hit_xy, normals)
