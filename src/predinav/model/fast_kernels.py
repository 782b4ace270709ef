"""Compiled kernels of Eq. 4 and Eq. 5, held to the references of ``kernels.py`` by the tests.

Two kinds of kernel live here:

- **Exact** ones: Numba loops over cue pairs with the cut-off of f (a pair farther apart than alpha
  adds nothing), for Eq. 4 (:func:`place_cell_activity_fast`), Eq. 5 on a full (H, G) grid
  (:func:`grid_activity_fast`) and Eq. 5 on listed (heading, grid cell) pairs (the refinement).
  For Eq. 5 the stored cues of each type sit in buckets of side alpha', so an observed cue only
  meets the stored cues of the 3 x 3 buckets around it; when the grid cells searched are close
  together (a tracking window, a refinement) each observed cue's neighbours are gathered once
  per heading. They equal the references to rounding (1e-9 is tested).
- **Score fields** (correlative scan matching, Olson 2009): the place cell's cues of each type are
  rasterised once into a field F_t(x) = sum_j f2(|x - c_j|) on a lattice of step ``resolution``;
  Eq. 5 for (H, g) is then sum_i F_t(R(phi_H) p_i + m_g), one bilinear look-up per observed cue.
  When the grid cells form a lattice whose spacing is a multiple of the resolution (the 11 x 11
  module of Sec. 4.4), the field is stored as "phase planes", so that the 121 look-ups of one
  rotated cue are contiguous rows and compile to vector adds.

Error bound of a field look-up (derivation). F_t is a sum of cones f_j(x) = f2(|x - c_j|), so
the interpolation error of F_t on a cell is at most the sum of its cones' errors there:
- a cone whose support misses the cell (nearest point of the cell at d_min >= alpha') adds 0;
- any cone adds at most r / (sqrt(2) alpha'): f2 is (1/alpha')-Lipschitz, and the bilinear value
  at x is the convex combination sum_k w_k f(c_k) of the cell's corners, with
  sum_k w_k |x - c_k| <= r / sqrt(2) (its largest value, at the cell centre);
- a cone that is smooth on the whole cell (the cell inside its support, the apex outside the
  cell) adds at most (r^2 / 8)(max |f_xx| + max |f_yy|) <= r^2 / (4 alpha' d_min), since both
  second derivatives of 1 - d / alpha' are at most 1 / (alpha' d) (the tensor-product bilinear
  error bound).
The field keeps this per-cell bound E_t next to F_t, and every field score comes with the
rigorous bound |field(H, g) - exact(H, g)| <= sum_i E_t(cell of look-up i). At r = 0.02 BU and
alpha' = 0.4 BU a pair adds at most 0.035, and 0.0025 once the apex is 0.1 BU away.
The scorer then re-scores exactly every entry whose bound interval reaches the best lower bound,
so the returned matrix has the exact maximum at the exact argmax, and every other entry is within
its bound.
"""

from __future__ import annotations

import itertools
import math
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, TypeVar

import numba as nb
import numpy as np

from predinav.errors import PredinavError

__all__ = [
    "FastGridScorer",
    "FieldCache",
    "grid_activity_fast",
    "grid_activity_pairs",
    "place_cell_activity_fast",
    "place_cell_activity_gathered",
    "self_similarity_fast",
    "self_similarity_gathered",
]


_Item = TypeVar("_Item")


class KernelError(PredinavError, ValueError):
    """A fast kernel was given a bad parameter (the message names it)."""


# --------------------------------------------------------------------------------------------
# exact kernels: Eq. 4 and Eq. 5 with the cut-off of f1 / f2
# --------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def _place_activity_kernel(ot, ox, oy, pt, px, py, cos_h, sin_h, alpha):  # pragma: no cover
    # Eq. 4 for every heading: sum over pairs of id(e_i, e_j) * f1(|R p_i - c_j|)  (H,)
    n_h = cos_h.shape[0]
    out = np.zeros(n_h)
    a2 = alpha * alpha
    inv_a = 1.0 / alpha
    for h in range(n_h):
        c = cos_h[h]
        s = sin_h[h]
        acc = 0.0
        for i in range(ot.shape[0]):
            qx = c * ox[i] - s * oy[i]
            qy = s * ox[i] + c * oy[i]
            ti = ot[i]
            for j in range(pt.shape[0]):
                dx = qx - px[j]
                if dx >= alpha or dx <= -alpha:
                    continue
                dy = qy - py[j]
                if dy >= alpha or dy <= -alpha:
                    continue
                d2 = dx * dx + dy * dy
                if d2 >= a2:
                    continue
                v = 1.0 - math.sqrt(d2) * inv_a
                if ti == pt[j]:
                    acc += v
                else:
                    acc -= v
        out[h] = acc
    return out


def _split(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    return np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])


def place_cell_activity_fast(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    alpha: float,
) -> np.ndarray:
    """Eq. 4 before its max, for each rotation of the observed context: shape (H,).

    Same signature and values as ``kernels.place_cell_activity_reference`` (to rounding)."""
    headings = np.asarray(headings, np.float64).reshape(-1)
    ox, oy = _split(obs_xy)
    px, py = _split(pc_xy)
    return _place_activity_kernel(
        np.asarray(obs_types, np.int64).reshape(-1),
        ox,
        oy,
        np.asarray(pc_types, np.int64).reshape(-1),
        px,
        py,
        np.cos(headings),
        np.sin(headings),
        float(alpha),
    )


def self_similarity_fast(types: np.ndarray, xy: np.ndarray, alpha: float) -> float:
    """Eq. 4 of a context against itself at no rotation (the normaliser of Sec. 4.3)."""
    return float(place_cell_activity_fast(types, xy, types, xy, np.zeros(1), alpha)[0])


@nb.njit(cache=True)
def _reachable_pairs(ot, r_obs, pt, r_pc, alpha):  # pragma: no cover
    # the pairs (i, j) with | |p_i| - |c_j| | < alpha, in row-major order (np.nonzero's), and
    # their id(e_i, e_j) of Eq. 4
    n, m = r_obs.shape[0], r_pc.shape[0]
    k = 0
    for i in range(n):
        for j in range(m):
            if abs(r_obs[i] - r_pc[j]) < alpha:
                k += 1
    ii = np.empty(k, np.int64)
    jj = np.empty(k, np.int64)
    w = np.empty(k)
    k = 0
    for i in range(n):
        for j in range(m):
            if abs(r_obs[i] - r_pc[j]) < alpha:
                ii[k] = i
                jj[k] = j
                w[k] = 1.0 if ot[i] == pt[j] else -1.0
                k += 1
    return ii, jj, w


@nb.njit(cache=True)
def _pair_f1(px, py, cx, cy, cs, sn, alpha):  # pragma: no cover
    # f1(|R(h) p_k - c_k|) (h, K), each element by the same operations, in the same order, as
    # kernels.place_cell_activity_numpy's array expressions (so the same bits)
    n_h, n_k = cs.shape[0], px.shape[0]
    out = np.empty((n_h, n_k))
    for h in range(n_h):
        c = cs[h]
        s = sn[h]
        for k in range(n_k):
            dx = c * px[k] - s * py[k] - cx[k]
            dy = s * px[k] + c * py[k] - cy[k]
            v = 1.0 - math.sqrt(dx * dx + dy * dy) / alpha
            out[h, k] = v if v > 0.0 else 0.0
    return out


_GATHER_CHUNK_ELEMENTS = 2_000_000
"""Headings x pairs evaluated at once: the reference's chunks (``kernels._CHUNK_ELEMENTS``, held
equal by a test; the two kernel modules do not import each other), so that the matrix-vector
products (and their rounding) are the same."""


def place_cell_activity_gathered(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    alpha: float,
) -> np.ndarray:
    """Eq. 4 for each rotation of the observed context (H,), bit for bit
    ``kernels.place_cell_activity_numpy``: the pairs and their f1 compiled, the same
    matrix-vector product (so the same summation order) left to NumPy."""
    obs_xy = np.asarray(obs_xy, np.float64).reshape(-1, 2)
    pc_xy = np.asarray(pc_xy, np.float64).reshape(-1, 2)
    headings = np.asarray(headings, np.float64).reshape(-1)
    out = np.zeros(headings.shape[0])
    if obs_xy.shape[0] == 0 or pc_xy.shape[0] == 0:
        return out
    r_obs = np.hypot(obs_xy[:, 0], obs_xy[:, 1])
    r_pc = np.hypot(pc_xy[:, 0], pc_xy[:, 1])
    ii, jj, w = _reachable_pairs(
        np.asarray(obs_types, np.int64).reshape(-1), r_obs,
        np.asarray(pc_types, np.int64).reshape(-1), r_pc, float(alpha),
    )
    if ii.size == 0:
        return out
    px, py = obs_xy[ii, 0], obs_xy[ii, 1]
    cx, cy = pc_xy[jj, 0], pc_xy[jj, 1]
    step = max(1, _GATHER_CHUNK_ELEMENTS // max(1, ii.size))
    for start in range(0, headings.shape[0], step):
        h = headings[start : start + step]
        vals = _pair_f1(px, py, cx, cy, np.cos(h), np.sin(h), float(alpha))
        out[start : start + step] = vals @ w
    return out


@nb.njit(cache=True)
def _nearest_same_type(types, x, y, st, sx, sy):  # pragma: no cover
    n = types.shape[0]
    best = np.full(n, np.inf)
    arg = np.zeros(n, np.int64)
    for i in range(n):
        for j in range(st.shape[0]):
            if st[j] == types[i]:
                dx = x[i] - sx[j]
                dy = y[i] - sy[j]
                d2 = dx * dx + dy * dy
                if d2 < best[i]:
                    best[i] = d2
                    arg[i] = j
    return best, arg


def nearest_same_type(
    types: np.ndarray, xy: np.ndarray, stored_types: np.ndarray, stored_xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``kernels.nearest_same_type_reference`` (the same bits) in one compiled pass, without the
    (N, M) distance matrix: the context update runs it every step."""
    t = np.asarray(types, np.int64).reshape(-1)
    x, y = _split(xy)
    sx, sy = _split(stored_xy)
    return _nearest_same_type(t, x, y, np.asarray(stored_types, np.int64).reshape(-1), sx, sy)


@nb.njit(cache=True)
def _distinct_cues(types, x, y, candidates, room, radius2):  # pragma: no cover
    chosen = np.empty(min(room, candidates.shape[0]), np.int64)
    n = 0
    for i in candidates:
        if n >= room:
            break
        close = False
        for k in range(n):
            c = chosen[k]
            dx = x[c] - x[i]
            dy = y[c] - y[i]
            if types[c] == types[i] and dx * dx + dy * dy < radius2:
                close = True
                break
        if not close:
            chosen[n] = i
            n += 1
    return chosen[:n].copy()


def distinct_cues(
    types: np.ndarray, xy: np.ndarray, candidates: np.ndarray, room: int, radius2: float
) -> np.ndarray:
    """``kernels.distinct_cues_reference`` (the same indices), compiled."""
    x, y = _split(xy)
    return _distinct_cues(
        np.asarray(types, np.int64).reshape(-1), x, y,
        np.asarray(candidates, np.int64).reshape(-1), max(int(room), 0), float(radius2),
    )  # fmt: skip


def self_similarity_gathered(types: np.ndarray, xy: np.ndarray, alpha: float) -> float:
    """``kernels.self_similarity`` (the same bits), through :func:`place_cell_activity_gathered`."""
    return float(place_cell_activity_gathered(types, xy, types, xy, np.zeros(1), alpha)[0])


@nb.njit(cache=True)
def _grid_pairs_bucketed(
    ot,
    ox,
    oy,
    cos_h,
    sin_h,
    gx,
    gy,
    h_idx,
    g_idx,
    alpha_p,
    bx0,
    by0,
    bnx,
    bny,
    boff,
    cstart,
    sx,
    sy,
    inv_c,
    nearest,
):  # pragma: no cover
    # Eq. 5 at listed (h, g) pairs, each observed cue meeting only the stored cues of its type in
    # the 3 x 3 buckets (of side >= alpha') around it: the others are farther than alpha'.  (P,)
    # ``nearest``: each observed cue adds only its best pair (kernels.py, nearest pairing)
    n_p = h_idx.shape[0]
    out = np.zeros(n_p)
    a2 = alpha_p * alpha_p
    inv_a = 1.0 / alpha_p
    for k in range(n_p):
        h = h_idx[k]
        g = g_idx[k]
        c = cos_h[h]
        s = sin_h[h]
        mx = gx[g]
        my = gy[g]
        acc = 0.0
        for i in range(ot.shape[0]):
            t = ot[i]
            if t < 0:
                continue
            qx = c * ox[i] - s * oy[i] + mx
            qy = s * ox[i] + c * oy[i] + my
            fx = (qx - bx0[t]) * inv_c
            fy = (qy - by0[t]) * inv_c
            if fx < -1.0 or fy < -1.0 or fx >= bnx[t] + 1.0 or fy >= bny[t] + 1.0:
                continue
            cx = int(math.floor(fx))
            cy = int(math.floor(fy))
            best = a2
            for yy in range(max(0, cy - 1), min(bny[t], cy + 2)):
                row = boff[t] + yy * bnx[t]
                for xx in range(max(0, cx - 1), min(bnx[t], cx + 2)):
                    cell = row + xx
                    for j in range(cstart[cell], cstart[cell + 1]):
                        dx = qx - sx[j]
                        dy = qy - sy[j]
                        d2 = dx * dx + dy * dy
                        if d2 < a2:
                            if nearest:
                                best = min(best, d2)
                            else:
                                acc += 1.0 - math.sqrt(d2) * inv_a
            if nearest and best < a2:
                acc += 1.0 - math.sqrt(best) * inv_a
        out[k] = acc
    return out


@nb.njit(cache=True)
def _centred(offsets):  # pragma: no cover
    # the offsets (G, 2) about the centre of their bounding box, the centre, and half the box's
    # diagonal: one compiled pass instead of a handful of small NumPy calls per search
    n = offsets.shape[0]
    lo_x = hi_x = offsets[0, 0]
    lo_y = hi_y = offsets[0, 1]
    for g in range(1, n):
        lo_x = min(lo_x, offsets[g, 0])
        hi_x = max(hi_x, offsets[g, 0])
        lo_y = min(lo_y, offsets[g, 1])
        hi_y = max(hi_y, offsets[g, 1])
    cx = 0.5 * (lo_x + hi_x)
    cy = 0.5 * (lo_y + hi_y)
    gx = np.empty(n)
    gy = np.empty(n)
    for g in range(n):
        gx[g] = offsets[g, 0] - cx
        gy[g] = offsets[g, 1] - cy
    return gx, gy, cx, cy, 0.5 * math.hypot(hi_x - lo_x, hi_y - lo_y)


@nb.njit(cache=True)
def _grid_full_grouped(
    ot,
    ox,
    oy,
    cos_h,
    sin_h,
    gx,
    gy,
    mcx,
    mcy,
    reach,
    alpha_p,
    bx0,
    by0,
    bnx,
    bny,
    boff,
    cstart,
    sx,
    sy,
    inv_c,
    nearest,
):  # pragma: no cover
    # Eq. 5 on the full (H, G) grid when the offsets are close together (within ``reach`` -
    # alpha' of their centre (mcx, mcy)). For each observed cue, the stored cues of its type
    # that any heading's rotation could bring within reach are gathered once from the buckets
    # (the rotations span a short arc); each heading keeps those within reach of its own point,
    # in the same bucket order, and every offset meets only them
    n_h = cos_h.shape[0]
    n_g = gx.shape[0]
    out = np.zeros((n_h, n_g))
    a2 = alpha_p * alpha_p
    inv_a = 1.0 / alpha_p
    reach2 = reach * reach
    ring = int(math.ceil(reach * inv_c))
    arc_x = np.empty(sx.shape[0])
    arc_y = np.empty(sx.shape[0])
    cand_x = np.empty(sx.shape[0])
    cand_y = np.empty(sx.shape[0])
    px = np.empty(n_h)
    py = np.empty(n_h)
    acc = np.empty(n_g)
    for i in range(ot.shape[0]):
        t = ot[i]
        if t < 0:
            continue
        lo_x = lo_y = np.inf
        hi_x = hi_y = -np.inf
        for h in range(n_h):
            c = cos_h[h]
            s = sin_h[h]
            qx = c * ox[i] - s * oy[i]
            qy = s * ox[i] + c * oy[i]
            px[h] = qx + mcx
            py[h] = qy + mcy
            lo_x = min(lo_x, px[h])
            hi_x = max(hi_x, px[h])
            lo_y = min(lo_y, py[h])
            hi_y = max(hi_y, py[h])
        # buckets within ``ring`` of any heading's point: a stored cue within reach of a point
        # lies at most ``ring`` buckets from the point's own bucket
        x_lo = max(0, int(math.floor((lo_x - bx0[t]) * inv_c)) - ring)
        x_hi = min(bnx[t], int(math.floor((hi_x - bx0[t]) * inv_c)) + ring + 1)
        y_lo = max(0, int(math.floor((lo_y - by0[t]) * inv_c)) - ring)
        y_hi = min(bny[t], int(math.floor((hi_y - by0[t]) * inv_c)) + ring + 1)
        if x_lo >= x_hi or y_lo >= y_hi:
            continue
        n_a = 0
        for yy in range(y_lo, y_hi):
            row = boff[t] + yy * bnx[t]
            for xx in range(x_lo, x_hi):
                cell = row + xx
                for j in range(cstart[cell], cstart[cell + 1]):
                    arc_x[n_a] = sx[j]
                    arc_y[n_a] = sy[j]
                    n_a += 1
        if n_a == 0:
            continue
        for h in range(n_h):
            ph_x = px[h]
            ph_y = py[h]
            n_c = 0
            for j in range(n_a):
                dx = ph_x - arc_x[j]
                dy = ph_y - arc_y[j]
                if dx * dx + dy * dy < reach2:
                    cand_x[n_c] = arc_x[j] - ph_x
                    cand_y[n_c] = arc_y[j] - ph_y
                    n_c += 1
            if n_c == 0:
                continue
            # candidates outer, offsets inner and branch-free, so that the compiler runs the
            # offsets in SIMD lanes; each offset still sums its candidates in the same order
            if nearest:
                acc[:] = a2
                for j in range(n_c):
                    cx_j = cand_x[j]
                    cy_j = cand_y[j]
                    for g in range(n_g):
                        dx = gx[g] - cx_j
                        dy = gy[g] - cy_j
                        acc[g] = min(acc[g], dx * dx + dy * dy)
                for g in range(n_g):
                    if acc[g] < a2:
                        out[h, g] += 1.0 - math.sqrt(acc[g]) * inv_a
            else:
                acc[:] = 0.0
                for j in range(n_c):
                    cx_j = cand_x[j]
                    cy_j = cand_y[j]
                    for g in range(n_g):
                        dx = gx[g] - cx_j
                        dy = gy[g] - cy_j
                        d2 = dx * dx + dy * dy
                        acc[g] += (1.0 - math.sqrt(d2) * inv_a) if d2 < a2 else 0.0
                for g in range(n_g):
                    out[h, g] += acc[g]
    return out


class _Buckets:
    """Stored cues of each type in a uniform grid of buckets of side ``cell`` (>= alpha')."""

    def __init__(self, cues: _SortedCues, cell: float) -> None:
        self.inv_c = 1.0 / cell
        (self.bx0, self.by0, self.bnx, self.bny, self.boff, self.cstart, self.sx,
         self.sy) = _bucket_cues(cues.x, cues.y, cues.t_start, cues.t_end, float(cell))  # fmt: skip


@nb.njit(cache=True)
def _bucket_cues(x, y, t_start, t_end, cell):  # pragma: no cover
    # each type's cues (contiguous slices of x, y) in a row-major grid of buckets of side
    # ``cell`` from the type's lowest x and y: per type its origin, size and first bucket; per
    # bucket (all types in turn) its first cue; the cues bucket by bucket, in their own order
    # within a bucket (a stable counting sort), so that sums over them keep one order
    n_t = t_start.shape[0]
    bx0 = np.zeros(n_t)
    by0 = np.zeros(n_t)
    bnx = np.zeros(n_t, np.int64)
    bny = np.zeros(n_t, np.int64)
    boff = np.zeros(n_t, np.int64)
    n_cells = 0
    for t in range(n_t):
        lo_x = hi_x = x[t_start[t]]
        lo_y = hi_y = y[t_start[t]]
        for k in range(t_start[t] + 1, t_end[t]):
            lo_x = min(lo_x, x[k])
            hi_x = max(hi_x, x[k])
            lo_y = min(lo_y, y[k])
            hi_y = max(hi_y, y[k])
        bx0[t] = lo_x
        by0[t] = lo_y
        bnx[t] = int((hi_x - lo_x) / cell) + 1
        bny[t] = int((hi_y - lo_y) / cell) + 1
        boff[t] = n_cells
        n_cells += bnx[t] * bny[t]
    total = x.shape[0]
    cstart = np.zeros(n_cells + 1, np.int64)
    sx = np.empty(total)
    sy = np.empty(total)
    ids = np.empty(total, np.int64)
    for t in range(n_t):
        for k in range(t_start[t], t_end[t]):
            cx = min(int((x[k] - bx0[t]) / cell), bnx[t] - 1)
            cy = min(int((y[k] - by0[t]) / cell), bny[t] - 1)
            ids[k] = boff[t] + cy * bnx[t] + cx
            cstart[ids[k] + 1] += 1
    for c in range(n_cells):
        cstart[c + 1] += cstart[c]
    fill = cstart[:-1].copy()
    for k in range(total):
        j = fill[ids[k]]
        sx[j] = x[k]
        sy[j] = y[k]
        fill[ids[k]] += 1
    return bx0, by0, bnx, bny, boff, cstart, sx, sy


class _SortedCues:
    """Stored cues sorted by type, with each observed type mapped to its slice (-1: absent)."""

    def __init__(self, pc_types: np.ndarray, pc_xy: np.ndarray) -> None:
        types = np.asarray(pc_types, np.int64).reshape(-1)
        xy = np.asarray(pc_xy, np.float64).reshape(-1, 2)
        if xy.shape[0] != types.shape[0]:
            raise KernelError(
                f"pc_types has {types.shape[0]} cues but pc_xy has {xy.shape[0]}: they must match"
            )
        order = np.argsort(types, kind="stable")
        self.types = types[order]
        self.x = np.ascontiguousarray(xy[order, 0])
        self.y = np.ascontiguousarray(xy[order, 1])
        self.present = np.unique(self.types)  # the stored types, ascending
        self.t_start = np.searchsorted(self.types, self.present, side="left").astype(np.int64)
        self.t_end = np.searchsorted(self.types, self.present, side="right").astype(np.int64)
        self._lut = np.full(256, -1, np.int64)
        self._lut[self.present] = np.arange(self.present.shape[0])

    def buckets(self, cell: float) -> _Buckets:
        """The stored cues in buckets of side ``cell`` (built once per side)."""
        cache = self.__dict__.setdefault("_buckets", {})
        if cell not in cache:
            cache[cell] = _Buckets(self, cell)
        return cache[cell]

    def prepare(self, obs_types, obs_xy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(type indices, x, y) of an observation, memoised while the same read-only arrays (a
        Context's) come back: a module scores one observation several times per step."""
        last = self.__dict__.get("_last_obs")
        if last is not None and last[0] is obs_types and last[1] is obs_xy:
            return last[2]
        prepared = (self.index_of(obs_types), *_split(obs_xy))
        frozen = all(
            isinstance(a, np.ndarray) and not a.flags.writeable for a in (obs_types, obs_xy)
        )
        self._last_obs = (obs_types, obs_xy, prepared) if frozen else None
        return prepared

    def index_of(self, obs_types: np.ndarray) -> np.ndarray:
        """For each observed cue, the index of its type among the stored types, or -1."""
        t = np.asarray(obs_types, np.int64).reshape(-1)
        out = np.full(t.shape[0], -1, np.int64)
        ok = (t >= 0) & (t < 256)
        out[ok] = self._lut[t[ok]]
        return out


def grid_activity_pairs(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    offsets: np.ndarray,
    h_idx: np.ndarray,
    g_idx: np.ndarray,
    alpha_prime: float,
    nearest: bool = False,
) -> np.ndarray:
    """Exact Eq. 5 at the listed (heading index, grid-cell index) pairs: shape (P,).
    ``nearest``: the nearest pairing of ``kernels.py``."""
    cues = _SortedCues(pc_types, pc_xy)
    return _exact_pairs(
        cues, obs_types, obs_xy, headings, offsets, h_idx, g_idx, alpha_prime, nearest
    )


def _exact_pairs(cues, obs_types, obs_xy, headings, offsets, h_idx, g_idx, alpha_prime,
                 nearest=False):
    headings = np.asarray(headings, np.float64).reshape(-1)
    offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
    ot, ox, oy = cues.prepare(obs_types, obs_xy)
    h_idx = np.asarray(h_idx, np.int64).reshape(-1)
    g_idx = np.asarray(g_idx, np.int64).reshape(-1)
    if cues.present.shape[0] == 0:
        return np.zeros(h_idx.shape[0])
    b = cues.buckets(float(alpha_prime))
    return _grid_pairs_bucketed(
        ot, ox, oy, np.cos(headings), np.sin(headings), np.ascontiguousarray(offsets[:, 0]),
        np.ascontiguousarray(offsets[:, 1]), h_idx, g_idx, float(alpha_prime), b.bx0, b.by0,
        b.bnx, b.bny, b.boff, b.cstart, b.sx, b.sy, b.inv_c, bool(nearest),
    )  # fmt: skip


def grid_activity_fast(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    offsets: np.ndarray,
    alpha_prime: float,
    nearest: bool = False,
) -> np.ndarray:
    """Exact Eq. 5 for every (head direction, grid cell) pair: shape (H, G), as the reference."""
    n_h = np.asarray(headings).reshape(-1).shape[0]
    n_g = np.asarray(offsets).reshape(-1, 2).shape[0]
    hh, gg = np.divmod(np.arange(n_h * n_g), n_g)
    out = grid_activity_pairs(
        obs_types, obs_xy, pc_types, pc_xy, headings, offsets, hh, gg, alpha_prime, nearest
    )
    return out.reshape(n_h, n_g)


# --------------------------------------------------------------------------------------------
# score fields
# --------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def _rasterise(sx, sy, ix0, iy0, nx, ny, r, alpha_p):  # pragma: no cover
    # F[y, x] = sum_j f2(|node - c_j|) at the nodes, and E[y, x] = a bound of the bilinear
    # interpolation error of F over the cell whose lower-left node is (x, y) (module docstring)
    f = np.zeros((ny, nx), np.float32)
    e = np.zeros((ny, nx), np.float32)
    inv_a = 1.0 / alpha_p
    a2 = alpha_p * alpha_p
    lip = r * 0.7071067811865476 * inv_a
    span = int(math.ceil(alpha_p / r)) + 2
    for j in range(sx.shape[0]):
        cx = sx[j] / r - ix0
        cy = sy[j] / r - iy0
        x_lo = max(0, int(math.floor(cx)) - span)
        x_hi = min(nx - 1, int(math.floor(cx)) + span)
        y_lo = max(0, int(math.floor(cy)) - span)
        y_hi = min(ny - 1, int(math.floor(cy)) + span)
        for yy in range(y_lo, y_hi + 1):
            for xx in range(x_lo, x_hi + 1):
                dx = (xx + ix0) * r - sx[j]
                dy = (yy + iy0) * r - sy[j]
                d2 = dx * dx + dy * dy
                if d2 < a2:
                    f[yy, xx] += 1.0 - math.sqrt(d2) * inv_a
                # the cell [x, x + r] x [y, y + r]: nearest and farthest distance to the cue
                ex = max(0.0, max(dx, -(dx + r)))
                ey = max(0.0, max(dy, -(dy + r)))
                d_min = math.sqrt(ex * ex + ey * ey)
                if d_min >= alpha_p:
                    continue
                fx = max(abs(dx), abs(dx + r))
                fy = max(abs(dy), abs(dy + r))
                d_max = math.sqrt(fx * fx + fy * fy)
                if d_max <= alpha_p and d_min > 0.0:
                    # smooth on the cell: |f_xx|, |f_yy| <= 1 / (alpha' d), error <= r^2/8 * sum
                    e[yy, xx] += min(lip, r * r * 0.25 * inv_a / d_min)
                else:
                    e[yy, xx] += lip
    return f, e


def _raster_box(sx: np.ndarray, sy: np.ndarray, margin: float, r: float
                ) -> tuple[int, int, int, int]:
    """The raster covering cues (sx, sy) with ``margin`` around them, on nodes of step r: the
    index of its first node (ix0, iy0) and its size in nodes (nx, ny)."""
    ix0 = int(math.floor((sx.min() - margin) / r)) - 1
    iy0 = int(math.floor((sy.min() - margin) / r)) - 1
    ix1 = int(math.ceil((sx.max() + margin) / r)) + 1
    iy1 = int(math.ceil((sy.max() + margin) / r)) + 1
    return ix0, iy0, ix1 - ix0 + 1, iy1 - iy0 + 1


class ScoreField:
    """The score fields of one place cell: per stored type, F_t and its error bound E_t, stored as
    phase planes for a lattice step of ``step`` nodes (see the module docstring).

    ``planes`` holds, per type, [phase_y, phase_x, Y, X] flattened; node (x, y) of type t is at
    x = step * X + phase_x. Node (0, 0) of type t lies at (ix0[t] * r, iy0[t] * r).
    """

    def __init__(self, cues: _SortedCues, alpha_prime: float, resolution: float, step: int) -> None:
        r = float(resolution)
        self.resolution = r
        self.step = int(step)
        n_t = cues.present.shape[0]
        self.ix0 = np.zeros(n_t, np.int64)
        self.iy0 = np.zeros(n_t, np.int64)
        self.n_x = np.zeros(n_t, np.int64)  # X extent (in lattice steps)
        self.n_y = np.zeros(n_t, np.int64)
        self.start = np.zeros(n_t, np.int64)
        self.emax = np.zeros(n_t)
        """The largest error bound of any cell, per type (caps the bound of any look-up)."""
        f_parts: list[np.ndarray] = []
        k_parts: list[np.ndarray] = []
        pos = 0
        k = self.step
        margin = alpha_prime + 2.0 * r
        for t in range(n_t):
            sl = slice(cues.t_start[t], cues.t_end[t])
            sx, sy = cues.x[sl], cues.y[sl]
            ix0, iy0, nx, ny = _raster_box(sx, sy, margin, r)
            big_x = -(-nx // k)
            big_y = -(-ny // k)
            f, kc = _rasterise(sx, sy, ix0, iy0, big_x * k, big_y * k, r, float(alpha_prime))
            # (Y, py, X, px) -> (py, px, Y, X)
            f = f.reshape(big_y, k, big_x, k).transpose(1, 3, 0, 2).ravel()
            kc = kc.reshape(big_y, k, big_x, k).transpose(1, 3, 0, 2).ravel()
            self.ix0[t], self.iy0[t] = ix0, iy0
            self.n_x[t], self.n_y[t] = big_x, big_y
            self.start[t] = pos
            self.emax[t] = float(kc.max()) if kc.size else 0.0
            pos += f.size
            f_parts.append(f)
            k_parts.append(kc)
        self.planes = np.concatenate(f_parts) if f_parts else np.zeros(0, np.float32)
        self.errs = np.concatenate(k_parts) if k_parts else np.zeros(0, np.float32)

    def fine(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """F_t and E_t of type index t as (ny, nx) node arrays (undoing the phase planes)."""
        k = self.step
        big_x, big_y = int(self.n_x[t]), int(self.n_y[t])
        size = k * k * big_x * big_y
        sl = slice(int(self.start[t]), int(self.start[t]) + size)
        shape = (k, k, big_y, big_x)
        f = self.planes[sl].reshape(shape).transpose(2, 0, 3, 1).reshape(big_y * k, big_x * k)
        e = self.errs[sl].reshape(shape).transpose(2, 0, 3, 1).reshape(big_y * k, big_x * k)
        return f, e

    @property
    def nbytes(self) -> int:
        """Memory held by the fields."""
        return int(self.planes.nbytes + self.errs.nbytes)


@nb.njit(cache=True)
def _lattice_scores(
    ot,
    ox,
    oy,
    cos_h,
    sin_h,
    planes,
    errs,
    start,
    ix0,
    iy0,
    n_x,
    n_y,
    k,
    inv_r,
    lx0,
    ly0,
    ni,
    nj,
    with_bound,
):  # pragma: no cover
    # field scores (and, with_bound, error bounds) on an (nj x ni) lattice of grid cells
    # m = (lx0 + k i, ly0 + k j) r
    n_h = cos_h.shape[0]
    score = np.zeros(n_h * nj * ni, np.float32)
    bound = np.zeros(n_h * nj * ni, np.float32)
    for h in range(n_h):
        c = cos_h[h]
        s = sin_h[h]
        h_base = h * nj * ni
        for n in range(ot.shape[0]):
            t = ot[n]
            if t < 0:
                continue
            qx = (c * ox[n] - s * oy[n]) * inv_r + (lx0 - ix0[t])
            qy = (s * ox[n] + c * oy[n]) * inv_r + (ly0 - iy0[t])
            bx = int(math.floor(qx))
            by = int(math.floor(qy))
            fx = qx - bx
            fy = qy - by
            big_x = n_x[t]
            big_y = n_y[t]
            # the whole lattice window misses the field: nothing to add
            if bx // k >= big_x or by // k >= big_y:
                continue
            if (bx + 1) // k + ni <= 0 or (by + 1) // k + nj <= 0:
                continue
            plane_size = big_x * big_y
            # the two columns and rows of the bilinear corners: phase and lattice index
            xx0 = bx // k
            px0 = bx - xx0 * k
            yy0 = by // k
            py0 = by - yy0 * k
            for dy in range(2):
                if dy == 0:
                    py = py0
                    yy = yy0
                elif py0 == k - 1:
                    py = 0
                    yy = yy0 + 1
                else:
                    py = py0 + 1
                    yy = yy0
                j0 = max(0, -yy)
                j1 = min(nj, big_y - yy)
                wy = fy if dy == 1 else 1.0 - fy
                for dx in range(2):
                    if dx == 0:
                        px = px0
                        xx = xx0
                    elif px0 == k - 1:
                        px = 0
                        xx = xx0 + 1
                    else:
                        px = px0 + 1
                        xx = xx0
                    i0 = max(0, -xx)
                    i1 = min(ni, big_x - xx)
                    w = np.float32(wy * (fx if dx == 1 else 1.0 - fx))
                    base = start[t] + (py * k + px) * plane_size + xx
                    full11 = i0 == 0 and i1 == 11
                    for j in range(j0, j1):
                        row = base + (yy + j) * big_x
                        out = h_base + j * ni
                        if full11:
                            # the 11 x 11 module: a constant trip count the compiler vectorises
                            for i in range(11):
                                score[out + i] += w * planes[row + i]
                        else:
                            for i in range(i0, i1):
                                score[out + i] += w * planes[row + i]
                        if with_bound and dx == 0 and dy == 0:
                            if full11:
                                for i in range(11):
                                    bound[out + i] += errs[row + i]
                            else:
                                for i in range(i0, i1):
                                    bound[out + i] += errs[row + i]
    score = score.reshape((n_h, nj, ni))
    bound = bound.reshape((n_h, nj, ni))
    return score, bound


@nb.njit(cache=True)
def _entry_bounds(
    ot,
    ox,
    oy,
    cos_h,
    sin_h,
    errs,
    start,
    ix0,
    iy0,
    n_x,
    n_y,
    k,
    inv_r,
    lx0,
    ly0,
    gi,
    gj,
    h_idx,
    g_idx,
):  # pragma: no cover
    # the error bound of listed (h, g) entries of _lattice_scores, grid cell g at lattice (gi, gj)
    out = np.zeros(h_idx.shape[0])
    for e in range(h_idx.shape[0]):
        h = h_idx[e]
        g = g_idx[e]
        c = cos_h[h]
        s = sin_h[h]
        acc = 0.0
        for n in range(ot.shape[0]):
            t = ot[n]
            if t < 0:
                continue
            # the same arithmetic as _lattice_scores, so that the same cell is found
            cx = int(math.floor((c * ox[n] - s * oy[n]) * inv_r + (lx0 - ix0[t]))) + k * gi[g]
            cy = int(math.floor((s * ox[n] + c * oy[n]) * inv_r + (ly0 - iy0[t]))) + k * gj[g]
            if cx < 0 or cy < 0 or cx >= n_x[t] * k or cy >= n_y[t] * k:
                continue
            plane_size = n_x[t] * n_y[t]
            acc += errs[
                start[t] + ((cy % k) * k + cx % k) * plane_size + (cy // k) * n_x[t] + cx // k
            ]
        out[e] = acc
    return out


@nb.njit(cache=True)
def _general_scores(
    ot, ox, oy, cos_h, sin_h, planes, errs, start, ix0, iy0, n_x, n_y, k, inv_r, gx, gy
):  # pragma: no cover
    # field scores and error bounds at arbitrary grid-cell offsets (gx, gy) in BU  (H, G)
    n_h = cos_h.shape[0]
    n_g = gx.shape[0]
    score = np.zeros((n_h, n_g))
    bound = np.zeros((n_h, n_g))
    for h in range(n_h):
        c = cos_h[h]
        s = sin_h[h]
        for n in range(ot.shape[0]):
            t = ot[n]
            if t < 0:
                continue
            rx = c * ox[n] - s * oy[n]
            ry = s * ox[n] + c * oy[n]
            big_x = n_x[t]
            big_y = n_y[t]
            plane_size = big_x * big_y
            for g in range(n_g):
                qx = (rx + gx[g]) * inv_r - ix0[t]
                qy = (ry + gy[g]) * inv_r - iy0[t]
                bx = int(math.floor(qx))
                by = int(math.floor(qy))
                if bx < 0 or by < 0 or bx + 1 >= big_x * k or by + 1 >= big_y * k:
                    continue
                fx = qx - bx
                fy = qy - by
                acc = 0.0
                for dy in range(2):
                    cy = by + dy
                    wy = fy if dy == 1 else 1.0 - fy
                    for dx in range(2):
                        cx = bx + dx
                        w = wy * (fx if dx == 1 else 1.0 - fx)
                        idx = (
                            start[t]
                            + ((cy % k) * k + (cx % k)) * plane_size
                            + (cy // k) * big_x
                            + cx // k
                        )
                        acc += w * planes[idx]
                        if dx == 0 and dy == 0:
                            bound[h, g] += errs[idx]
                score[h, g] += acc
    return score, bound


@nb.njit(cache=True)
def _rasterise_max(sx, sy, ix0, iy0, nx, ny, r, alpha_p):  # pragma: no cover
    # M[y, x] = max_j f2(|node - c_j|): the nearest pairing's field at the nodes
    f = np.zeros((ny, nx), np.float32)
    inv_a = 1.0 / alpha_p
    a2 = alpha_p * alpha_p
    span = int(math.ceil(alpha_p / r)) + 1
    for j in range(sx.shape[0]):
        cx = sx[j] / r - ix0
        cy = sy[j] / r - iy0
        x_lo = max(0, int(math.floor(cx)) - span)
        x_hi = min(nx - 1, int(math.floor(cx)) + span)
        y_lo = max(0, int(math.floor(cy)) - span)
        y_hi = min(ny - 1, int(math.floor(cy)) + span)
        for yy in range(y_lo, y_hi + 1):
            dy = (yy + iy0) * r - sy[j]
            for xx in range(x_lo, x_hi + 1):
                dx = (xx + ix0) * r - sx[j]
                d2 = dx * dx + dy * dy
                if d2 < a2:
                    v = 1.0 - math.sqrt(d2) * inv_a
                    if v > f[yy, xx]:
                        f[yy, xx] = v
    return f


@nb.njit(cache=True)
def _max_field_scores(ot, ox, oy, cos_h, sin_h, gx, gy, planes, start, ix0, iy0, n_x, n_y,
                      inv_r):  # pragma: no cover
    # sum over observed cues of the bilinear look-up of their type's max field at R p_i + m_g
    n_h = cos_h.shape[0]
    n_g = gx.shape[0]
    out = np.zeros((n_h, n_g))
    for h in range(n_h):
        c = cos_h[h]
        s = sin_h[h]
        for i in range(ot.shape[0]):
            t = ot[i]
            if t < 0:
                continue
            qx = c * ox[i] - s * oy[i]
            qy = s * ox[i] + c * oy[i]
            nx = n_x[t]
            ny = n_y[t]
            base = start[t]
            for g in range(n_g):
                fx = (qx + gx[g]) * inv_r - ix0[t]
                fy = (qy + gy[g]) * inv_r - iy0[t]
                if fx < 0.0 or fy < 0.0 or fx >= nx - 1 or fy >= ny - 1:
                    continue
                x0 = int(fx)
                y0 = int(fy)
                wx = fx - x0
                wy = fy - y0
                k = base + y0 * nx + x0
                v0 = planes[k] + wx * (planes[k + 1] - planes[k])
                v1 = planes[k + nx] + wx * (planes[k + nx + 1] - planes[k + nx])
                out[h, g] += v0 + wy * (v1 - v0)
    return out


class MaxField:
    """The nearest pairing's score fields of one place cell: per stored type, M_t(x) = max_j
    f2(|x - c_j|) on a raster of step ``resolution``, read by bilinear interpolation.

    M_t is (1/alpha')-Lipschitz (a max of cones that are), so a look-up is within
    ``resolution / (sqrt(2) alpha')`` of the exact value (the bilinear value is a convex
    combination of the cell's corners, at most r / sqrt(2) away on average): ``bound_per_cue``.
    """

    def __init__(self, cues: _SortedCues, alpha_prime: float, resolution: float) -> None:
        r = float(resolution)
        self.resolution = r
        self.bound_per_cue = r / (math.sqrt(2.0) * alpha_prime)
        n_t = cues.present.shape[0]
        self.ix0 = np.zeros(n_t, np.int64)
        self.iy0 = np.zeros(n_t, np.int64)
        self.n_x = np.zeros(n_t, np.int64)
        self.n_y = np.zeros(n_t, np.int64)
        self.start = np.zeros(n_t, np.int64)
        parts: list[np.ndarray] = []
        pos = 0
        margin = alpha_prime + 2.0 * r
        for t in range(n_t):
            sl = slice(cues.t_start[t], cues.t_end[t])
            sx, sy = cues.x[sl], cues.y[sl]
            ix0, iy0, nx, ny = _raster_box(sx, sy, margin, r)
            f = _rasterise_max(sx, sy, ix0, iy0, nx, ny, r, float(alpha_prime))
            self.ix0[t], self.iy0[t], self.n_x[t], self.n_y[t] = ix0, iy0, nx, ny
            self.start[t] = pos
            pos += f.size
            parts.append(f.ravel())
        self.planes = np.concatenate(parts) if parts else np.zeros(0, np.float32)

    def scores(self, ot: np.ndarray, ox: np.ndarray, oy: np.ndarray, headings: np.ndarray,
               offsets: np.ndarray) -> np.ndarray:
        """Field scores (H, G) of prepared observed cues (type indices, x, y)."""
        return _max_field_scores(
            ot, ox, oy, np.cos(headings), np.sin(headings), np.ascontiguousarray(offsets[:, 0]),
            np.ascontiguousarray(offsets[:, 1]), self.planes, self.start, self.ix0, self.iy0,
            self.n_x, self.n_y, 1.0 / self.resolution,
        )  # fmt: skip

    @property
    def nbytes(self) -> int:
        return int(self.planes.nbytes)


class FieldCache:
    """A least-recently-used cache of score fields keyed by place cell (and lattice step).

    Fields are built on demand, never for every stored cell: memory stays bounded by
    ``max_entries`` fields, whatever the number of place cells. Anything else built from one
    place cell's cues with an ``nbytes`` (a search's bound tables) may be kept here too."""

    def __init__(self, max_entries: int = 8) -> None:
        if not isinstance(max_entries, int) or max_entries < 1:
            raise KernelError(f"FieldCache.max_entries must be an int >= 1, got {max_entries!r}")
        self.max_entries = max_entries
        self._items: OrderedDict[object, Any] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, key: object, build: Callable[[], _Item]) -> _Item:
        """The field under ``key``, built by ``build()`` when absent."""
        item = self._items.get(key)
        if item is not None:
            self._items.move_to_end(key)
            self.hits += 1
            return item
        self.misses += 1
        item = build()
        self._items[key] = item
        while len(self._items) > self.max_entries:
            self._items.popitem(last=False)
        return item

    def __len__(self) -> int:
        return len(self._items)

    @property
    def nbytes(self) -> int:
        """Memory held by the cached fields."""
        return sum(f.nbytes for f in self._items.values())


_SHARED_CACHE = FieldCache(8)
_SCORER_IDS = itertools.count()


_LATTICE_CACHE: OrderedDict[tuple[bytes, float], object] = OrderedDict()


def _lattice(offsets: np.ndarray, r: float):
    """If the offsets are a full rectangular lattice of equal steps that are multiples of r, its
    (lx0, ly0, step, ni, nj, order) with order[g] = j * ni + i; else None (memoised: a module
    passes the same few offset sets again and again)."""
    key = (np.ascontiguousarray(offsets).tobytes(), float(r))
    if key in _LATTICE_CACHE:
        _LATTICE_CACHE.move_to_end(key)
        return _LATTICE_CACHE[key]
    out = _lattice_uncached(offsets, r)
    _LATTICE_CACHE[key] = out
    while len(_LATTICE_CACHE) > 64:
        _LATTICE_CACHE.popitem(last=False)
    return out


def _lattice_uncached(offsets: np.ndarray, r: float):
    u = offsets / r
    ui = np.rint(u)
    if offsets.shape[0] < 2 or np.max(np.abs(u - ui)) > 1e-6:
        return None
    ui = ui.astype(np.int64)
    xs = np.unique(ui[:, 0])
    ys = np.unique(ui[:, 1])
    ni, nj = xs.shape[0], ys.shape[0]
    if ni * nj != offsets.shape[0]:
        return None
    steps = np.concatenate([np.diff(xs), np.diff(ys)])
    if steps.size == 0:
        return None
    step = int(steps[0])
    if step < 1 or np.any(steps != step):
        return None
    i = (ui[:, 0] - xs[0]) // step
    j = (ui[:, 1] - ys[0]) // step
    order = j * ni + i
    if np.unique(order).shape[0] != offsets.shape[0]:
        return None
    return int(xs[0]), int(ys[0]), step, ni, nj, order


class FastGridScorer:
    """Eq. 5 through score fields, behind the same seam as ``ReferenceGridScorer``.

    ``scorer(obs_types, obs_xy, headings, offsets) -> (H, G)``. Entries are the exact Eq. 5 where
    they could be the maximum (see the module docstring: the argmax is the reference's), and
    within the field's stated bound elsewhere. Small searches (a tracking window) are cheaper
    exactly and are evaluated by the exact kernel outright.

    resolution: raster step of the fields in BU (0.02: 0.035 per overlapping pair at worst).
    refine: re-score exactly the entries whose bound interval reaches the maximum.
    cache: where the fields are kept (a shared LRU of 8 place cells by default).
    key: the place cell's cache key (for example (id, version)); by default this scorer's own.
    exact_max_entries: searches of at most this many (H x G) entries are evaluated exactly
      (4096: the model's tracking window, 25 x 25, and its refinements, 11 x 121, cost about as
      much exactly as through a field, and a field would have to be rebuilt whenever the place
      cell's context is updated).
    nearest: Eq. 5 with nearest pairing (``kernels.py``). Searches of more than
      ``nearest_exact_max_entries`` entries (64: all but single look-ups) then read a
      :class:`MaxField` (bilinear, within ``MaxField.bound_per_cue`` per observed cue of the
      exact score; the entry the caller's argmax chooses is not re-scored); smaller ones are
      exact.
    nearest_resolution: raster step of the nearest pairing's fields (None: alpha' / 8).
    """

    def __init__(
        self,
        pc_types: np.ndarray,
        pc_xy: np.ndarray,
        alpha_prime: float,
        *,
        resolution: float = 0.02,
        refine: bool = True,
        cache: FieldCache | None = None,
        key: object | None = None,
        exact_max_entries: int = 4096,
        nearest: bool = False,
        nearest_resolution: float | None = None,
        nearest_exact_max_entries: int = 64,
    ) -> None:
        self.nearest = bool(nearest)
        self.nearest_exact_max_entries = int(nearest_exact_max_entries)
        self.nearest_resolution = (
            alpha_prime / 8.0 if nearest_resolution is None else float(nearest_resolution)
        )
        if not (math.isfinite(self.nearest_resolution) and self.nearest_resolution > 0):
            raise KernelError(
                f"FastGridScorer.nearest_resolution must be > 0, got {nearest_resolution!r}"
            )
        if not (math.isfinite(alpha_prime) and alpha_prime > 0):
            raise KernelError(f"alpha_prime must be a positive finite number, got {alpha_prime!r}")
        if not (math.isfinite(resolution) and 0 < resolution <= alpha_prime):
            raise KernelError(
                f"FastGridScorer.resolution must be in (0, alpha_prime], got {resolution!r}"
            )
        self.pc_types = np.asarray(pc_types)
        self.pc_xy = np.asarray(pc_xy, float).reshape(-1, 2)
        self.alpha_prime = float(alpha_prime)
        self.resolution = float(resolution)
        self.refine = bool(refine)
        if not isinstance(exact_max_entries, int) or exact_max_entries < 0:
            raise KernelError(
                f"FastGridScorer.exact_max_entries must be an int >= 0, got {exact_max_entries!r}"
            )
        self.exact_max_entries = exact_max_entries
        self.group_spread = 3.0 * self.alpha_prime
        """Exact searches whose offsets lie within this distance of their centre gather each
        observed cue's stored neighbours once per heading (a tracking window, a refinement)."""
        self._cues = _SortedCues(self.pc_types, self.pc_xy)
        self._cache = cache if cache is not None else _SHARED_CACHE
        self._key = key if key is not None else ("scorer", next(_SCORER_IDS))
        self.last_bound: np.ndarray | None = None
        """The (H, G) error bound of the last field evaluation (0 where exact), for tests."""

    @property
    def key(self) -> object:
        """The place cell's key in the field cache: scorers of the same stored context that
        pass the same key (and cache) share its fields."""
        return self._key

    # ---------------------------------------------------------------------------------------
    def max_field(self) -> MaxField:
        """The nearest pairing's score fields, from the cache or built."""
        return self._cache.get(
            (self._key, "max", self.nearest_resolution),
            lambda: MaxField(self._cues, self.alpha_prime, self.nearest_resolution),
        )

    def field(self, step: int = 1) -> ScoreField:
        """The score fields for a lattice step (in raster nodes), from the cache or built."""
        if self.nearest:
            raise KernelError("score fields hold the sum pairing of Eq. 5, not the nearest one")
        return self._cache.get(
            (self._key, step, self.resolution),
            lambda: ScoreField(self._cues, self.alpha_prime, self.resolution, step),
        )

    def exact(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        """Exact Eq. 5 on the full (H, G) grid (compiled pair loops with the f2 cut-off)."""
        headings = np.asarray(headings, np.float64).reshape(-1)
        offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
        n_h, n_g = headings.shape[0], offsets.shape[0]
        cues = self._cues
        if n_h == 0 or n_g == 0 or cues.present.shape[0] == 0:
            return np.zeros((n_h, n_g))
        b = cues.buckets(self.alpha_prime)
        ot, ox, oy = cues.prepare(obs_types, obs_xy)
        gx, gy, cx, cy, spread = _centred(offsets)
        if n_g >= 4 and spread <= self.group_spread:
            # offsets close together (a refinement): gather each cue's neighbours once
            return _grid_full_grouped(
                ot, ox, oy, np.cos(headings), np.sin(headings), gx, gy, cx, cy,
                self.alpha_prime + spread + 1e-9, self.alpha_prime, b.bx0, b.by0, b.bnx, b.bny,
                b.boff, b.cstart, b.sx, b.sy, b.inv_c, self.nearest,
            )  # fmt: skip
        hh, gg = np.divmod(np.arange(n_h * n_g), n_g)
        out = _grid_pairs_bucketed(
            ot, ox, oy, np.cos(headings), np.sin(headings), np.ascontiguousarray(offsets[:, 0]),
            np.ascontiguousarray(offsets[:, 1]), hh, gg, self.alpha_prime, b.bx0, b.by0, b.bnx,
            b.bny, b.boff, b.cstart, b.sx, b.sy, b.inv_c, self.nearest,
        )  # fmt: skip
        return out.reshape(n_h, n_g)

    def field_scores(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Field scores (H, G) and their rigorous error bounds (H, G), no refinement."""
        score, bound, _ = self._field_scores(obs_types, obs_xy, headings, offsets, True)
        return score, bound

    def _field_scores(self, obs_types, obs_xy, headings, offsets, with_bound: bool):
        """(score, bound or None, lattice) for the field path; without ``with_bound`` a lattice
        search leaves the bounds to :meth:`_lattice_bounds`."""
        headings = np.asarray(headings, np.float64).reshape(-1)
        offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
        ot = self._cues.index_of(obs_types)
        ox, oy = _split(obs_xy)
        cos_h, sin_h = np.cos(headings), np.sin(headings)
        r = self.resolution
        lat = _lattice(offsets, r)
        if lat is not None:
            lx0, ly0, step, ni, nj, order = lat
            fld = self.field(step)
            score, bound = _lattice_scores(
                ot, ox, oy, cos_h, sin_h, fld.planes, fld.errs, fld.start, fld.ix0, fld.iy0,
                fld.n_x, fld.n_y, step, 1.0 / r, lx0, ly0, ni, nj, with_bound,
            )  # fmt: skip
            score = score.reshape(headings.shape[0], ni * nj)[:, order].astype(np.float64)
            if not with_bound:
                return score, None, lat
            bound = bound.reshape(headings.shape[0], ni * nj)[:, order].astype(np.float64)
        else:
            fld = self.field(1)
            score, bound = _general_scores(
                ot, ox, oy, cos_h, sin_h, fld.planes, fld.errs, fld.start, fld.ix0, fld.iy0,
                fld.n_x, fld.n_y, 1, 1.0 / r,
                np.ascontiguousarray(offsets[:, 0]), np.ascontiguousarray(offsets[:, 1]),
            )  # fmt: skip
        return score, bound.astype(np.float64), lat

    def _lattice_bounds(self, obs_types, obs_xy, headings, lat, hh, gg) -> np.ndarray:
        """The error bounds of listed entries of a lattice field search."""
        lx0, ly0, step, ni, _, order = lat
        fld = self.field(step)
        ox, oy = _split(obs_xy)
        return _entry_bounds(
            self._cues.index_of(obs_types), ox, oy, np.cos(headings), np.sin(headings), fld.errs,
            fld.start, fld.ix0, fld.iy0, fld.n_x, fld.n_y, step, 1.0 / self.resolution, lx0, ly0,
            order % ni, order // ni, hh, gg,
        )  # fmt: skip

    def __call__(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        headings = np.asarray(headings, np.float64).reshape(-1)
        offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
        n_h, n_g = headings.shape[0], offsets.shape[0]
        ot = self._cues.prepare(obs_types, obs_xy)[0]
        if n_h == 0 or n_g == 0 or not (ot.size and ot.max() >= 0):
            self.last_bound = np.zeros((n_h, n_g))
            return np.zeros((n_h, n_g))
        # small searches (tracking windows, refinements) are cheaper exactly: an observed cue
        # meets only the stored cues in its 3 x 3 buckets, and no field has to be built
        if self.nearest and n_h * n_g > self.nearest_exact_max_entries:
            ot, ox, oy = self._cues.prepare(obs_types, obs_xy)
            fld = self.max_field()
            self.last_bound = np.full((n_h, n_g), fld.bound_per_cue * float(np.sum(ot >= 0)))
            return fld.scores(ot, ox, oy, headings, offsets)
        if n_h * n_g <= self.exact_max_entries or self.nearest:
            self.last_bound = np.zeros((n_h, n_g))
            return self.exact(obs_types, obs_xy, headings, offsets)
        lazy = self.refine and _lattice(offsets, self.resolution) is not None
        score, bound, lat = self._field_scores(obs_types, obs_xy, headings, offsets, not lazy)
        if lazy:
            # bounds only where the maximum could be: every bound is at most b_cap, so an entry
            # more than 2 b_cap below the best field score cannot reach the best lower bound
            fld = self.field(lat[2])
            b_cap = float(np.sum(fld.emax[ot[ot >= 0]]))
            near = np.flatnonzero(score.ravel() >= score.max() - 2.0 * b_cap)
            hh, gg = np.divmod(near, n_g)
            b_near = self._lattice_bounds(obs_types, obs_xy, headings, lat, hh, gg)
            bound = np.full((n_h, n_g), b_cap)
            bound[hh, gg] = b_near
        if self.refine:
            lower = float(np.max(score - bound))
            cand = np.flatnonzero((score + bound).ravel() >= lower)
            hh, gg = np.divmod(cand, n_g)
            exact = _exact_pairs(
                self._cues, obs_types, obs_xy, headings, offsets, hh, gg, self.alpha_prime
            )
            score[hh, gg] = exact
            bound[hh, gg] = 0.0
        self.last_bound = bound
        return score
