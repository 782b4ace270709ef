"""Branch and bound over head directions for the full 360 x 121 grid search: the bench's search.

The model does not run it (it tracks in a window of headings and grid cells, and recognises
places through ``recognition.py``), so it lives with the benchmark that measures it, on top of
``FastGridScorer``'s score fields.

The headings are cut into blocks; a coarse pyramid of max-pooled upper bounds
(:class:`BoundPyramid`) bounds every entry of a block with one look-up per cue, and blocks are
evaluated best first until the next block's bound falls below the best lower bound found. A
block that is not bounded out is split into sub-blocks (``sub_block``, 2 headings), bounded again
with the finer pyramid level their smaller turn allows, and only the sub-blocks still above the
best lower bound are evaluated. On ``loop`` 2 of 45 blocks, 8 to 10 of 360 headings, are
evaluated (one level: 3 blocks, 24 to 32 headings).
"""

from __future__ import annotations

import heapq
import math

import numba as nb
import numpy as np

from predinav.model.fast_kernels import (
    FastGridScorer,
    KernelError,
    ScoreField,
    _exact_pairs,
    _lattice,
    _lattice_scores,
    _split,
)

__all__ = ["BoundPyramid", "PruningGridScorer"]


class BoundPyramid:
    """Upper bounds of Eq. 5 over heading blocks, for branch and bound over head directions.

    On coarse cells of side ``coarse * r``: U(C) = max over the fine cells in C of (the largest of
    the cell's four node values of F + its error bound E), an upper bound of the exact cone sum,
    and of the bilinear field, anywhere in C. Level w dilates U by w coarse cells (a max filter):
    a look-up at x bounds every point within w coarse cells of x's cell, so a cue at radius rho,
    turned anywhere within half a block of headings (half-angle a) around the block's centre
    heading, is bounded by level w >= 2 rho sin(a / 2) / (coarse r). Stored as phase planes for the
    lattice step ``field.step / coarse``.
    """

    LEVELS: tuple[int, ...] = (0, 1, 2, 4, 8, 16, 32)

    def __init__(self, field: ScoreField, coarse: int) -> None:
        from scipy.ndimage import maximum_filter

        if field.step % coarse:
            raise KernelError(f"coarse factor {coarse} must divide the lattice step {field.step}")
        self.coarse = c = int(coarse)
        self.step = kc = field.step // c
        self.resolution = field.resolution * c
        n_t = field.ix0.shape[0]
        n_l = len(self.LEVELS)
        self.ix0 = np.zeros(n_l * n_t, np.int64)
        self.iy0 = np.zeros(n_l * n_t, np.int64)
        self.n_x = np.zeros(n_l * n_t, np.int64)
        self.n_y = np.zeros(n_l * n_t, np.int64)
        self.start = np.zeros(n_l * n_t, np.int64)
        self.umax = np.zeros(n_t)
        parts: list[np.ndarray] = []
        pos = 0
        for t in range(n_t):
            f, e = field.fine(t)
            fp = np.pad(f, ((0, 1), (0, 1)))
            u = np.maximum(
                np.maximum(fp[:-1, :-1], fp[:-1, 1:]), np.maximum(fp[1:, :-1], fp[1:, 1:])
            )
            u = u + e  # (ny, nx): a bound over the fine cell with lower-left node (x, y)
            ix0, iy0 = int(field.ix0[t]), int(field.iy0[t])
            cx0, cy0 = ix0 // c, iy0 // c
            front_x, front_y = ix0 - cx0 * c, iy0 - cy0 * c
            ny, nx = u.shape
            nxc = -(-(nx + front_x) // c)
            nyc = -(-(ny + front_y) // c)
            up = np.zeros((nyc * c, nxc * c), np.float32)
            up[front_y : front_y + ny, front_x : front_x + nx] = u
            uc = up.reshape(nyc, c, nxc, c).max(axis=(1, 3))
            self.umax[t] = float(uc.max()) if uc.size else 0.0
            for li, w in enumerate(self.LEVELS):
                padded = np.pad(uc, w)
                dil = maximum_filter(padded, size=2 * w + 1, mode="constant") if w else padded
                big_x = -(-dil.shape[1] // kc)
                big_y = -(-dil.shape[0] // kc)
                full = np.zeros((big_y * kc, big_x * kc), np.float32)
                full[: dil.shape[0], : dil.shape[1]] = dil
                planes = full.reshape(big_y, kc, big_x, kc).transpose(1, 3, 0, 2).ravel()
                slot = li * n_t + t
                self.ix0[slot], self.iy0[slot] = cx0 - w, cy0 - w
                self.n_x[slot], self.n_y[slot] = big_x, big_y
                self.start[slot] = pos
                pos += planes.size
                parts.append(planes)
        self.planes = np.concatenate(parts) if parts else np.zeros(0, np.float32)

    @property
    def nbytes(self) -> int:
        return int(self.planes.nbytes)


@nb.njit(cache=True)
def _lattice_upper(
    ot,
    lev,
    ox,
    oy,
    cos_h,
    sin_h,
    planes,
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
    n_t,
    umax,
):  # pragma: no cover
    # upper bounds per heading block (cos_h, sin_h: the blocks' centre headings) and grid cell:
    # each cue looks up its level ``lev`` of the bound pyramid (-1: its type's largest bound)
    n_h = cos_h.shape[0]
    out = np.zeros(n_h * nj * ni, np.float32)
    const = 0.0
    for n in range(ot.shape[0]):
        if ot[n] >= 0 and lev[n] < 0:
            const += umax[ot[n]]
    for h in range(n_h):
        c = cos_h[h]
        s = sin_h[h]
        h_base = h * nj * ni
        for n in range(ot.shape[0]):
            t = ot[n]
            if t < 0 or lev[n] < 0:
                continue
            slot = lev[n] * n_t + t
            bx = int(math.floor((c * ox[n] - s * oy[n]) * inv_r + (lx0 - ix0[slot])))
            by = int(math.floor((s * ox[n] + c * oy[n]) * inv_r + (ly0 - iy0[slot])))
            xx = bx // k
            px = bx - xx * k
            yy = by // k
            py = by - yy * k
            big_x = n_x[slot]
            big_y = n_y[slot]
            i0 = max(0, -xx)
            i1 = min(ni, big_x - xx)
            j0 = max(0, -yy)
            j1 = min(nj, big_y - yy)
            base = start[slot] + (py * k + px) * big_x * big_y + xx
            for j in range(j0, j1):
                row = base + (yy + j) * big_x
                o = h_base + j * ni
                for i in range(i0, i1):
                    out[o + i] += planes[row + i]
    for e in range(out.shape[0]):
        out[e] += const
    return out.reshape((n_h, nj, ni))


class PruningGridScorer(FastGridScorer):
    """``FastGridScorer`` with branch and bound over head directions for large searches (uniform
    headings on a lattice of grid cells); every other search is ``FastGridScorer``'s.

    The headings are cut into blocks of ``block``; a block whose upper bound (the bound pyramid,
    see BoundPyramid) is below the best lower bound found is not evaluated: its entries hold the
    middle of [0, upper bound] (below the maximum, so the argmax is unchanged), with half of it in
    ``last_bound``: bounds, not scores.
    sub_block: a block that is not bounded out is split into sub-blocks of this many headings,
      each bounded again (a smaller turn: a finer pyramid level) before it is evaluated (2;
      ``block`` for one level).
    Other options: those of ``FastGridScorer``.
    """

    def __init__(
        self,
        pc_types: np.ndarray,
        pc_xy: np.ndarray,
        alpha_prime: float,
        *,
        block: int = 8,
        sub_block: int = 2,
        **options,
    ) -> None:
        super().__init__(pc_types, pc_xy, alpha_prime, **options)
        if not isinstance(block, int) or block < 2:
            raise KernelError(f"PruningGridScorer.block must be an int >= 2, got {block!r}")
        self.block = block
        if not isinstance(sub_block, int) or not 1 <= sub_block <= block:
            raise KernelError(
                f"PruningGridScorer.sub_block must be an int in [1, block], got {sub_block!r}"
            )
        self.sub_block = sub_block
        self.last_evaluated_headings = 0
        """How many head directions the last pruned search evaluated."""
        self.last_evaluated_blocks = 0
        """How many heading blocks the last pruned search evaluated (the rest were bounded
        out)."""

    def pyramid(self, step: int, coarse: int) -> BoundPyramid:
        """The bound pyramid of the fields of lattice step ``step`` on cells of ``coarse`` raster
        steps, kept in the field cache next to the fields (built once)."""
        return self._cache.get(
            (self.key, "pyramid", step, coarse, self.resolution),
            lambda: BoundPyramid(self.field(step), coarse),
        )

    def __call__(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        headings = np.asarray(headings, np.float64).reshape(-1)
        offsets = np.asarray(offsets, np.float64).reshape(-1, 2)
        n_h, n_g = headings.shape[0], offsets.shape[0]
        ot = self._cues.prepare(obs_types, obs_xy)[0]
        if self.nearest or n_h * n_g <= self.exact_max_entries or not np.any(ot >= 0):
            return super().__call__(obs_types, obs_xy, headings, offsets)
        lat = _lattice(offsets, self.resolution)
        pruned = None
        if lat is not None:
            pruned = self._branch_and_bound(obs_types, obs_xy, headings, offsets, lat, ot)
        if pruned is None:
            return super().__call__(obs_types, obs_xy, headings, offsets)
        score, bound, rows = pruned
        if self.refine:
            # only the evaluated blocks can hold the maximum (the others are bounded below it)
            sub_s, sub_b = score[rows], bound[rows]
            lower = float(np.max(sub_s - sub_b))
            cand = np.flatnonzero((sub_s + sub_b).ravel() >= lower)
            hr, gg = np.divmod(cand, n_g)
            hh = rows[hr]
            score[hh, gg] = _exact_pairs(
                self._cues, obs_types, obs_xy, headings, offsets, hh, gg, self.alpha_prime
            )
            bound[hh, gg] = 0.0
        self.last_bound = bound
        return score

    def _branch_and_bound(self, obs_types, obs_xy, headings, offsets, lat, ot):
        """Field scores and bounds with heading blocks bounded out; None when not applicable.

        Best first over a two-level tree: the blocks of ``block`` headings are bounded with one
        pyramid look-up per cue; a block that cannot be bounded out is split into sub-blocks of
        ``sub_block`` headings, bounded again (a smaller turn, a finer pyramid level), and only
        the sub-blocks that still reach the best lower bound are evaluated through the field."""
        n_h = headings.shape[0]
        lx0, ly0, step, ni, nj, order = lat
        coarse = next((c for c in (5, 3, 4, 2) if step % c == 0 and lx0 % c == 0
                       and ly0 % c == 0), None)  # fmt: skip
        if coarse is None or n_h < 2 * self.block:
            return None
        d = np.diff(headings)
        if d[0] == 0 or float(np.max(np.abs(d - d[0]))) > 1e-9:
            return None
        fld = self.field(step)
        pyr = self.pyramid(step, coarse)
        ox, oy = _split(obs_xy)
        rho = np.hypot(ox, oy)
        levels = np.asarray(BoundPyramid.LEVELS)
        inv_pr = 1.0 / pyr.resolution
        n_t = fld.ix0.shape[0]
        d0 = float(d[0])

        lev_of: dict[int, np.ndarray] = {}

        def upper_of(b0: np.ndarray, size: int) -> np.ndarray:
            # (B, G) upper bounds of the blocks of ``size`` headings starting at b0 (the last
            # may be shorter: bounded as a full one around its own centre, conservatively)
            b1 = np.minimum(b0 + size, n_h)
            centres = headings[b0] + 0.5 * (b1 - b0 - 1) * d0
            lev = lev_of.get(size)
            if lev is None:
                half = 0.5 * (size - 1) * abs(d0)
                need = np.ceil(2.0 * rho * math.sin(0.5 * half) * inv_pr - 1e-12)
                lev = np.searchsorted(levels, need, side="left").astype(np.int64)
                lev[lev >= levels.shape[0]] = -1
                lev_of[size] = lev
            up = _lattice_upper(
                ot, lev, ox, oy, np.cos(centres), np.sin(centres), pyr.planes, pyr.start,
                pyr.ix0, pyr.iy0, pyr.n_x, pyr.n_y, pyr.step, inv_pr, lx0 // coarse,
                ly0 // coarse, ni, nj, n_t, pyr.umax,
            )  # fmt: skip
            return up.reshape(b0.shape[0], ni * nj)[:, order].astype(np.float64)

        blk = self.block
        sub = self.sub_block if 1 <= self.sub_block < blk else blk
        b0 = np.arange(0, n_h, blk)
        upper = upper_of(b0, blk)
        # unevaluated entries lie in [0, U]: they report the middle, and half of U as the bound
        score = np.repeat(0.5 * upper, blk, axis=0)[:n_h]
        bound = score.copy()
        heap = list(zip((-upper.max(axis=1)).tolist(), [blk] * b0.shape[0], b0.tolist(),
                        strict=True))  # fmt: skip
        heapq.heapify(heap)
        lower = -np.inf
        done = np.zeros(n_h, bool)
        cos_h, sin_h = np.cos(headings), np.sin(headings)
        inv_r = 1.0 / self.resolution
        while heap and -heap[0][0] >= lower:
            _, size, s0 = heapq.heappop(heap)
            s1 = min(s0 + size, n_h)
            if size > sub:
                c0 = np.arange(s0, s1, sub)
                up = upper_of(c0, sub)
                half_up = np.repeat(0.5 * up, sub, axis=0)[: s1 - s0]
                score[s0:s1] = half_up
                bound[s0:s1] = half_up
                for ub, c in zip(up.max(axis=1).tolist(), c0.tolist(), strict=True):
                    if ub >= lower:
                        heapq.heappush(heap, (-ub, sub, c))
                continue
            sb, bb = _lattice_scores(
                ot, ox, oy, cos_h[s0:s1], sin_h[s0:s1], fld.planes, fld.errs, fld.start,
                fld.ix0, fld.iy0, fld.n_x, fld.n_y, step, inv_r, lx0, ly0, ni, nj, True,
            )  # fmt: skip
            n_b = s1 - s0
            score[s0:s1] = sb.reshape(n_b, ni * nj)[:, order]
            bound[s0:s1] = bb.reshape(n_b, ni * nj)[:, order]
            lower = max(lower, float(np.max(sb.astype(np.float64) - bb)))
            done[s0:s1] = True
        self.last_evaluated_blocks = int(np.unique(np.flatnonzero(done) // blk).shape[0])
        self.last_evaluated_headings = int(done.sum())
        return score, bound, np.flatnonzero(done)
