"""Compiled kernels of Eq. 4 and Eq. 5, held to the references of ``kernels.py`` by the tests.

Two kinds of kernel live here (issue 5):

- **Exact** ones: Numba loops over cue pairs with the cut-off of f (a pair farther apart than alpha
  adds nothing), for Eq. 4 (:func:`place_cell_activity_fast`), Eq. 5 on a full (H, G) grid
  (:func:`grid_activity_fast`) and Eq. 5 on listed (heading, grid cell) pairs (the refinement).
  They equal the references to rounding (1e-9 is tested).
- **Score fields** (correlative scan matching, Olson 2009): the place cell's cues of each type are
  rasterised once into a field F_t(x) = sum_j f2(|x - c_j|) on a lattice of step ``resolution``;
  Eq. 5 for (H, g) is then sum_i F_t(R(phi_H) p_i + m_g), one bilinear look-up per observed cue.
  When the grid cells form a lattice whose spacing is a multiple of the resolution (the 11 x 11
  module of Sec. 4.4), the field is stored as "phase planes", so that the 121 look-ups of one
  rotated cue are contiguous rows and compile to vector adds.

Error bound of a field look-up (derivation): f2 is (1/alpha')-Lipschitz, and a bilinear
interpolant at x is the convex combination sum_k w_k f(c_k) of the four corners of its cell, with
sum_k w_k |x - c_k| <= r / sqrt(2) (the largest value, at the cell centre). So one cone's error is
at most r / (sqrt(2) alpha'), and only cones whose support meets the cell can err. The field
therefore keeps, per cell, the count K of same-type cues within alpha' + r / sqrt(2) of the cell
centre, and every field score comes with the rigorous bound
|field(H, g) - exact(H, g)| <= r / (sqrt(2) alpha') * sum_i K(cell of look-up i).
The scorer then re-scores exactly every entry whose bound interval reaches the best lower bound,
so the returned matrix has the exact maximum at the exact argmax, and every other entry is within
its bound (at r = 0.02 BU, alpha' = 0.4 BU: 0.035 per overlapping pair, at most).
"""

from __future__ import annotations

import itertools
import math
from collections import OrderedDict
from typing import Literal

import numba as nb
import numpy as np

from predinav.errors import PredinavError
from predinav.model.kernels import ReferenceGridScorer

__all__ = [
    "FastGridScorer",
    "FieldCache",
    "grid_activity_fast",
    "grid_activity_pairs",
    "make_grid_scorer",
    "place_cell_activity_fast",
    "self_similarity_fast",
]

_SQRT1_2 = 1.0 / math.sqrt(2.0)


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
def _grid_pairs_kernel(
    ot, ox, oy, t_start, t_end, sx, sy, cos_h, sin_h, gx, gy, h_idx, g_idx, alpha_p
):  # pragma: no cover
    # Eq. 5 at listed (h, g) pairs: sum over same-type pairs of f2(|R p_i + m_g - c_j|)  (P,)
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
            for j in range(t_start[t], t_end[t]):
                dx = qx - sx[j]
                if dx >= alpha_p or dx <= -alpha_p:
                    continue
                dy = qy - sy[j]
                if dy >= alpha_p or dy <= -alpha_p:
                    continue
                d2 = dx * dx + dy * dy
                if d2 < a2:
                    acc += 1.0 - math.sqrt(d2) * inv_a
        out[k] = acc
    return out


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
) -> np.ndarray:
    """Exact Eq. 5 at the listed (heading index, grid-cell index) pairs: shape (P,)."""
    cues = _SortedCues(pc_types, pc_xy)
    return _exact_pairs(cues, obs_types, obs_xy, headings, offsets, h_idx, g_idx, alpha_prime)


def _exact_pairs(cues, obs_types, obs_xy, headings, offsets, h_idx, g_idx, alpha_prime):
    headings = np.asarray(headings, np.float64).reshape(-1)
    offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
    ox, oy = _split(obs_xy)
    return _grid_pairs_kernel(
        cues.index_of(obs_types),
        ox,
        oy,
        cues.t_start,
        cues.t_end,
        cues.x,
        cues.y,
        np.cos(headings),
        np.sin(headings),
        np.ascontiguousarray(offsets[:, 0]),
        np.ascontiguousarray(offsets[:, 1]),
        np.asarray(h_idx, np.int64).reshape(-1),
        np.asarray(g_idx, np.int64).reshape(-1),
        float(alpha_prime),
    )


def grid_activity_fast(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    offsets: np.ndarray,
    alpha_prime: float,
) -> np.ndarray:
    """Exact Eq. 5 for every (head direction, grid cell) pair: shape (H, G), as the reference."""
    n_h = np.asarray(headings).reshape(-1).shape[0]
    n_g = np.asarray(offsets).reshape(-1, 2).shape[0]
    hh, gg = np.divmod(np.arange(n_h * n_g), n_g)
    out = grid_activity_pairs(
        obs_types, obs_xy, pc_types, pc_xy, headings, offsets, hh, gg, alpha_prime
    )
    return out.reshape(n_h, n_g)


# --------------------------------------------------------------------------------------------
# score fields
# --------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def _rasterise(sx, sy, ix0, iy0, nx, ny, r, alpha_p):  # pragma: no cover
    # F[y, x] = sum_j f2(|node - c_j|) and K[y, x] = #cues within alpha' + r/sqrt2 of the cell centre
    f = np.zeros((ny, nx), np.float32)
    kc = np.zeros((ny, nx), np.float32)
    inv_a = 1.0 / alpha_p
    reach = alpha_p + r * 0.7071067811865476
    reach2 = reach * reach
    a2 = alpha_p * alpha_p
    span = int(math.ceil(reach / r)) + 1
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
                ex = dx + 0.5 * r
                ey = dy + 0.5 * r
                if ex * ex + ey * ey < reach2:
                    kc[yy, xx] += 1.0
    return f, kc


class ScoreField:
    """The score fields of one place cell: per stored type, F_t and the count field K_t, stored as
    phase planes for a lattice step of ``step`` nodes (see the module docstring).

    ``planes`` holds, per type, [phase_y, phase_x, Y, X] flattened; node (x, y) of type t is at
    x = step * X + phase_x. Node (0, 0) of type t lies at (ix0[t] * r, iy0[t] * r).
    """

    def __init__(
        self, cues: _SortedCues, alpha_prime: float, resolution: float, step: int
    ) -> None:
        r = float(resolution)
        self.resolution = r
        self.step = int(step)
        n_t = cues.present.shape[0]
        self.ix0 = np.zeros(n_t, np.int64)
        self.iy0 = np.zeros(n_t, np.int64)
        self.n_x = np.zeros(n_t, np.int64)  # X extent (in lattice steps)
        self.n_y = np.zeros(n_t, np.int64)
        self.start = np.zeros(n_t, np.int64)
        f_parts: list[np.ndarray] = []
        k_parts: list[np.ndarray] = []
        pos = 0
        k = self.step
        margin = alpha_prime + 2.0 * r
        for t in range(n_t):
            sl = slice(cues.t_start[t], cues.t_end[t])
            sx, sy = cues.x[sl], cues.y[sl]
            ix0 = int(math.floor((sx.min() - margin) / r)) - 1
            iy0 = int(math.floor((sy.min() - margin) / r)) - 1
            ix1 = int(math.ceil((sx.max() + margin) / r)) + 1
            iy1 = int(math.ceil((sy.max() + margin) / r)) + 1
            big_x = -(-(ix1 - ix0 + 1) // k)
            big_y = -(-(iy1 - iy0 + 1) // k)
            f, kc = _rasterise(sx, sy, ix0, iy0, big_x * k, big_y * k, r, float(alpha_prime))
            # (Y, py, X, px) -> (py, px, Y, X)
            f = f.reshape(big_y, k, big_x, k).transpose(1, 3, 0, 2).ravel()
            kc = kc.reshape(big_y, k, big_x, k).transpose(1, 3, 0, 2).ravel()
            self.ix0[t], self.iy0[t] = ix0, iy0
            self.n_x[t], self.n_y[t] = big_x, big_y
            self.start[t] = pos
            pos += f.size
            f_parts.append(f)
            k_parts.append(kc)
        self.planes = np.concatenate(f_parts) if f_parts else np.zeros(0, np.float32)
        self.counts = np.concatenate(k_parts) if k_parts else np.zeros(0, np.float32)

    @property
    def nbytes(self) -> int:
        """Memory held by the fields."""
        return int(self.planes.nbytes + self.counts.nbytes)


@nb.njit(cache=True)
def _lattice_scores(
    ot, ox, oy, cos_h, sin_h, planes, counts, start, ix0, iy0, n_x, n_y, k, inv_r, lx0, ly0, ni, nj
):  # pragma: no cover
    # field scores and bound counts on an (nj x ni) lattice of grid cells m = (lx0 + k i, ly0 + k j) r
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
            for dy in range(2):
                cy = by + dy
                py = cy % k
                yy = cy // k
                j0 = max(0, -yy)
                j1 = min(nj, big_y - yy)
                wy = fy if dy == 1 else 1.0 - fy
                for dx in range(2):
                    cx = bx + dx
                    px = cx % k
                    xx = cx // k
                    i0 = max(0, -xx)
                    i1 = min(ni, big_x - xx)
                    w = np.float32(wy * (fx if dx == 1 else 1.0 - fx))
                    base = start[t] + (py * k + px) * plane_size + xx
                    for j in range(j0, j1):
                        row = base + (yy + j) * big_x
                        out = h_base + j * ni
                        for i in range(i0, i1):
                            score[out + i] += w * planes[row + i]
                        if dx == 0 and dy == 0:
                            for i in range(i0, i1):
                                bound[out + i] += counts[row + i]
    score = score.reshape((n_h, nj, ni))
    bound = bound.reshape((n_h, nj, ni))
    return score, bound


@nb.njit(cache=True)
def _general_scores(
    ot, ox, oy, cos_h, sin_h, planes, counts, start, ix0, iy0, n_x, n_y, k, inv_r, gx, gy
):  # pragma: no cover
    # field scores and bound counts at arbitrary grid-cell offsets (gx, gy) in BU  (H, G)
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
                            bound[h, g] += counts[idx]
                score[h, g] += acc
    return score, bound


class FieldCache:
    """A least-recently-used cache of score fields keyed by place cell (and lattice step).

    Fields are built on demand, never for every stored cell: memory stays bounded by
    ``max_entries`` fields, whatever the number of place cells."""

    def __init__(self, max_entries: int = 8) -> None:
        if not isinstance(max_entries, int) or max_entries < 1:
            raise KernelError(f"FieldCache.max_entries must be an int >= 1, got {max_entries!r}")
        self.max_entries = max_entries
        self._items: OrderedDict[object, ScoreField] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, key: object, build) -> ScoreField:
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


def _lattice(offsets: np.ndarray, r: float):
    """If the offsets are a full rectangular lattice of equal steps that are multiples of r, its
    (lx0, ly0, step, ni, nj, order) with order[g] = j * ni + i; else None."""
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
    key: the place cell's cache key (for example (id, version)); by default this scorer's id.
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
    ) -> None:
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
        self._cues = _SortedCues(self.pc_types, self.pc_xy)
        self._cache = cache if cache is not None else _SHARED_CACHE
        self._key = key if key is not None else ("scorer", next(_SCORER_IDS))
        self.last_bound: np.ndarray | None = None
        """The (H, G) error bound of the last field evaluation (0 where exact), for tests."""

    # ---------------------------------------------------------------------------------------
    def field(self, step: int = 1) -> ScoreField:
        """The score fields for a lattice step (in raster nodes), from the cache or built."""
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
        hh, gg = np.divmod(np.arange(headings.shape[0] * offsets.shape[0]), offsets.shape[0])
        out = _exact_pairs(
            self._cues, obs_types, obs_xy, headings, offsets, hh, gg, self.alpha_prime
        )
        return out.reshape(headings.shape[0], offsets.shape[0])

    def field_scores(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Field scores (H, G) and their rigorous error bounds (H, G), no refinement."""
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
                ot, ox, oy, cos_h, sin_h, fld.planes, fld.counts, fld.start, fld.ix0, fld.iy0,
                fld.n_x, fld.n_y, step, 1.0 / r, lx0, ly0, ni, nj,
            )  # fmt: skip
            score = score.reshape(headings.shape[0], ni * nj)[:, order]
            bound = bound.reshape(headings.shape[0], ni * nj)[:, order]
        else:
            fld = self.field(1)
            score, bound = _general_scores(
                ot, ox, oy, cos_h, sin_h, fld.planes, fld.counts, fld.start, fld.ix0, fld.iy0,
                fld.n_x, fld.n_y, 1, 1.0 / r,
                np.ascontiguousarray(offsets[:, 0]), np.ascontiguousarray(offsets[:, 1]),
            )  # fmt: skip
        return score, bound * (r * _SQRT1_2 / self.alpha_prime)

    def __call__(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        headings = np.asarray(headings, np.float64).reshape(-1)
        offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
        n_h, n_g = headings.shape[0], offsets.shape[0]
        ot = self._cues.index_of(obs_types)
        if n_h == 0 or n_g == 0 or not np.any(ot >= 0):
            self.last_bound = np.zeros((n_h, n_g))
            return np.zeros((n_h, n_g))
        # cost model: exact pairs vs look-ups (4 per cue and cell) plus a field build
        per_type = (self._cues.t_end - self._cues.t_start).astype(np.float64)
        pairs = float(np.sum(per_type[ot[ot >= 0]]))
        if pairs <= 6.0 * float(np.sum(ot >= 0)):
            self.last_bound = np.zeros((n_h, n_g))
            return self.exact(obs_types, obs_xy, headings, offsets)
        if n_h * n_g * pairs <= 2.0e5:
            self.last_bound = np.zeros((n_h, n_g))
            return self.exact(obs_types, obs_xy, headings, offsets)
        score, bound = self.field_scores(obs_types, obs_xy, headings, offsets)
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


def make_grid_scorer(
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    alpha_prime: float,
    kernel: Literal["fast", "reference"] = "fast",
    **options,
) -> FastGridScorer | ReferenceGridScorer:
    """A GridScorer for one place cell's context: ``kernel="fast"`` (score fields, compiled) or
    ``"reference"`` (the plain Eq. 5 of ``kernels.py``). Options go to ``FastGridScorer``
    (``resolution``, ``refine``, ``cache``, ``key``)."""
    if kernel == "fast":
        return FastGridScorer(pc_types, pc_xy, alpha_prime, **options)
    if kernel == "reference":
        if options:
            raise KernelError(f"the reference grid scorer takes no options, got {sorted(options)}")
        return ReferenceGridScorer(pc_types, pc_xy, alpha_prime)
    raise KernelError(f"make_grid_scorer kernel must be 'fast' or 'reference', got {kernel!r}")
