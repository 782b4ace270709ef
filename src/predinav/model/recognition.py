"""Place recognition over many stored place cells (Sec. 4.6, Eq. 1 and 4): candidates, then
exact scores.

1. **Candidates**, in two passes over per-type fields of Eq. 4 in *polar* coordinates: the query's
   field (same type +f1, other type -f1) is sampled at radii ``rho_b`` and at every degree, so
   that turning the view by one head direction shifts a stored cue's lookup by one cell, and a
   stored cue at (sigma, phi) scores the head direction k at the node (sigma, phi - k).
   a. ``stage1``: over every stored place, a field at ``stage1_resolution`` max-pooled over
      sub-windows of ``stage1_subwindow_deg`` head directions (the pooled value at a node is the
      field's best over the sub-window, a bound up to the radial and angular sampling: Eq. 1's
      peak, however sharp, cannot fall between two samples; far cues move 0.5 BU per degree).
      Each stored cue adds one short contiguous run (one value per sub-window); the best
      sub-window is the place's score. The ``n_stage1`` best go on. With many places
      (``n_stage0``), a pre-pass over the outer half of each place's cues chooses the places
      whose inner half is added.
   b. ``stage2``: the same field at ``stage2_resolution`` (0.1 BU: at 0.25 BU the sampled cone
      tips lose enough that a true match with a small margin fell hundreds of ranks), every
      head direction of the window, on those; the ``n_candidates`` best go on.
   When the caller knows the heading (place cells share the allocentric frame of the head
   direction cells, so only the drift since the place was stored is unknown: ``heading`` and
   ``window_deg``), only that window is searched, by every stage.
2. **Exact scores**: Eq. 1 (the best of Eq. 4 over the head directions), normalised as the place
   cells are (``PlaceCellParams.normalisation``), on the candidates only: the score returned is
   the exhaustive search's for the same place. When the best is clipped at 1 (a tie, won by the
   lowest row), the other candidates of lower row that the second stage puts at 0.8 or more
   are scored too. With fewer places than ``n_candidates``, or ``n_headings`` other than 360,
   the query is the exhaustive search.

The exhaustive search (:meth:`PlaceRecognizer.query_exhaustive`) scores every stored cell exactly,
skipping only cells that cannot win by a rotation-invariant upper bound: a pair of cues at radii
rho and sigma is never nearer than |rho - sigma| under any rotation, so Eq. 4 <= the sum over
same-type pairs of f1(|rho - sigma|) (negative terms dropped). Recall@1 is measured against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from predinav.context import N_CUE_TYPES, Context
from predinav.errors import PredinavError

__all__ = ["PlaceRecognizer", "RecognitionParams", "rotation_activities"]


class RecognitionError(PredinavError, ValueError):
    """Bad input to the place recognizer (the message names the field or the place id)."""


@dataclass(frozen=True)
class RecognitionParams:
    """Parameters of place recognition.

    alpha: f1's alpha of Eq. 4 in BU (1.5, as ``PlaceCellParams.alpha``: the paper's 15 at 10
      image units per BU, ``docs/interpretation.md``, "Units and frames").
    normalisation: as ``PlaceCellParams.normalisation``: divide Eq. 4 by the larger of the two
      self-similarities ("max_self") or by their geometric mean ("geometric"); clipped to [-1, 1].
    n_headings: head direction cells searched by Eq. 1 (360, one per degree, Sec. 4.2; the
      candidate stages' polar fields are sampled at every degree, so they need 360).
    n_candidates: how many places the second candidate stage hands to the exact stage (6; on
      the bench's world the exhaustive winner was at most 4th by the second stage).
    window_deg: half-width of the heading window searched around a given heading (20 degrees,
      the window ``stage1_subwindow_deg`` was tuned for; the Navigator does not use this class,
      and checks its gated candidates within ``HeadDirectionParams.recognition_window_deg``, 6).
    stage1_resolution: radial step of the first candidate stage's polar field, BU (0.25; at 0.5
      the exhaustive winner fell below the 200th rank on the bench's world).
    stage1_subwindow_deg: head directions max-pooled together by the first stage (6: one
      contiguous run of ceil(41 / 6) = 7 values per stored cue for the default window; at 11
      the bound got loose enough to lose winners below the 300th rank).
    n_stage1: places the first stage hands to the second (200).
    stage2_resolution: radial step of the second stage's polar field, BU (0.1).
    n_stage0: when more places are stored, the first stage starts with a pre-pass over the
      outer half of each place's cues within the query's reach (half the lookups) and runs in
      full on its ``n_stage0`` best only (2000; 0: never). On the bench's world at N = 10,000
      it saves about 0.8 ms per query and lost one query in 40: a 17-cue view tying 17 places
      at the clipped score 1, whose lowest row (the winner of a tie) it dropped.
    Rotation-invariant descriptors were tried first, on the bench's random block world: a
    per-type ring key (cosine) and the rotation-invariant bound ranked the exhaustive winner
    first in about a third of the queries; restricting the candidate stages to near cues (say
    within 10 BU) lost the winner in a quarter of them: Eq. 1's winner is decided by far cues,
    at a sharp heading.
    """

    alpha: float = 1.5
    normalisation: Literal["max_self", "geometric"] = "max_self"
    n_headings: int = 360
    n_candidates: int = 6
    window_deg: float = 20.0
    stage1_resolution: float = 0.25
    stage1_subwindow_deg: int = 6
    n_stage1: int = 200
    stage2_resolution: float = 0.1
    n_stage0: int = 2000

    def __post_init__(self) -> None:
        for name in ("alpha", "window_deg", "stage1_resolution", "stage2_resolution"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise RecognitionError(f"RecognitionParams.{name} must be positive, got {v!r}")
        if self.normalisation not in ("max_self", "geometric"):
            raise RecognitionError(
                "RecognitionParams.normalisation must be 'max_self' or 'geometric', "
                f"got {self.normalisation!r}"
            )
        if self.window_deg > 180:
            raise RecognitionError(
                f"RecognitionParams.window_deg must be <= 180, got {self.window_deg}"
            )
        for name, low in (("n_headings", 4), ("n_candidates", 1), ("n_stage1", 1), ("n_stage0", 0),
                          ("stage1_subwindow_deg", 1)):  # fmt: skip
            v = getattr(self, name)
            if not isinstance(v, int) or v < low:
                raise RecognitionError(
                    f"RecognitionParams.{name} must be an int >= {low}, got {v!r}"
                )
        if self.stage1_subwindow_deg > 60:
            raise RecognitionError(
                "RecognitionParams.stage1_subwindow_deg must be <= 60, "
                f"got {self.stage1_subwindow_deg}"
            )

    @property
    def headings(self) -> np.ndarray:
        """The head directions of Eq. 1 (rad), uniform over [0, 2 pi)."""
        return np.arange(self.n_headings) * (2.0 * math.pi / self.n_headings)


# --------------------------------------------------------------------------------------------
# compiled kernels
# --------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def _rotation_activities(
    ot, ox, oy, orho, oth, pt, px, py, prho, pth, n_h, alpha, k_lo=0, k_count=-1
):  # pragma: no cover
    # Eq. 4 at the n_h uniform head directions 2 pi k / n_h, exactly: each pair of cues only adds
    # on the interval of headings where the rotated cues are nearer than alpha. Only the circular
    # window k_lo .. k_lo + k_count - 1 is filled (all when k_count < 0); the rest stays 0.  (n_h,)
    cos_h, sin_h = _heading_table(n_h)
    return _rotation_activities_tab(
        ot, ox, oy, orho, oth, pt, px, py, prho, pth, n_h, alpha, k_lo, k_count, cos_h, sin_h
    )


@nb.njit(cache=True)
def _heading_table(n_h):  # pragma: no cover
    # cos and sin of the n_h uniform head directions 2 pi k / n_h
    step = 2.0 * math.pi / n_h
    cos_h = np.empty(n_h)
    sin_h = np.empty(n_h)
    for k in range(n_h):
        cos_h[k] = math.cos(k * step)
        sin_h[k] = math.sin(k * step)
    return cos_h, sin_h


@nb.njit(cache=True)
def _rotation_activities_tab(
    ot, ox, oy, orho, oth, pt, px, py, prho, pth, n_h, alpha, k_lo, k_count, cos_h, sin_h
):  # pragma: no cover
    # _rotation_activities with the heading table given (computed once per query, not once per
    # scored place)
    if k_count < 0 or k_count > n_h:
        k_count = n_h
    out = np.zeros(n_h)
    two_pi = 2.0 * math.pi
    step = two_pi / n_h
    a2 = alpha * alpha
    inv_a = 1.0 / alpha
    for i in range(ot.shape[0]):
        rho = orho[i]
        for j in range(pt.shape[0]):
            sig = prho[j]
            if abs(rho - sig) >= alpha:
                continue
            sign = 1.0 if ot[i] == pt[j] else -1.0
            den = 2.0 * rho * sig
            if den <= 1e-12:
                lo = 0
                hi = n_h - 1
            else:
                cth = (rho * rho + sig * sig - a2) / den
                if cth <= -1.0:
                    lo = 0
                    hi = n_h - 1
                else:
                    half = math.acos(min(1.0, cth)) + 2.0 * step
                    if half >= math.pi:
                        lo = 0
                        hi = n_h - 1
                    else:
                        centre = pth[j] - oth[i]
                        lo = int(math.floor((centre - half) / step))
                        hi = int(math.ceil((centre + half) / step))
            if hi - lo + 1 >= n_h:
                lo = 0
                hi = n_h - 1
            # the pair's headings lo..hi (unwrapped) against the window k_lo .. k_lo + k_count - 1
            d0 = (lo - k_lo) % n_h
            for shift in (d0, d0 - n_h):
                a = max(shift, 0)
                b = min(shift + hi - lo, k_count - 1)
                for rel in range(a, b + 1):
                    k = (k_lo + rel) % n_h
                    qx = cos_h[k] * ox[i] - sin_h[k] * oy[i]
                    qy = sin_h[k] * ox[i] + cos_h[k] * oy[i]
                    dx = qx - px[j]
                    dy = qy - py[j]
                    d2 = dx * dx + dy * dy
                    if d2 < a2:
                        out[k] += sign * (1.0 - math.sqrt(d2) * inv_a)
    return out


@nb.njit(cache=True)
def _self_similarity(t, x, y, alpha):  # pragma: no cover
    # Eq. 4 of a context with itself at heading 0 (the normalisation's self-similarity)
    acc = 0.0
    a2 = alpha * alpha
    n = t.shape[0]
    for i in range(n):
        for j in range(n):
            dx = x[i] - x[j]
            dy = y[i] - y[j]
            d2 = dx * dx + dy * dy
            if d2 < a2:
                v = 1.0 - math.sqrt(d2) / alpha
                acc += v if t[i] == t[j] else -v
    return acc


@nb.njit(cache=True)
def _radial_bound(ot, orho, pt, prho, alpha):  # pragma: no cover
    # sum over same-type pairs of f1(|rho_i - sigma_j|): Eq. 4 under any rotation is below it
    acc = 0.0
    for i in range(ot.shape[0]):
        for j in range(pt.shape[0]):
            if ot[i] == pt[j]:
                d = abs(orho[i] - prho[j])
                if d < alpha:
                    acc += 1.0 - d / alpha
    return acc


@nb.njit(cache=True)
def _best_of(
    ot,
    ox,
    oy,
    orho,
    oth,
    s_obs,
    cand,
    starts,
    ends,
    types,
    xs,
    ys,
    rhos,
    ths,
    selfs,
    n_h,
    alpha,
    geometric,
    use_bound,
    k_lo,
    k_count,
):  # pragma: no cover
    # exact Eq. 1 (normalised) for each candidate row, skipping rows whose bound cannot beat the
    # best so far (their score is then -inf). Returns (scores, heading indices, exact evaluations)
    n_c = cand.shape[0]
    cos_h, sin_h = _heading_table(n_h)
    scores = np.full(n_c, -np.inf)
    head = np.zeros(n_c, np.int64)
    best = -np.inf
    evaluated = 0
    for c in range(n_c):
        row = cand[c]
        a = starts[row]
        b = ends[row]
        if geometric:
            norm = math.sqrt(max(s_obs, 0.0) * max(selfs[row], 0.0))
        else:
            norm = max(s_obs, selfs[row])
        if norm <= 0.0 or b <= a:
            scores[c] = 0.0
            if best < 0.0:
                best = 0.0
            continue
        if use_bound:
            ub = _radial_bound(ot, orho, types[a:b], rhos[a:b], alpha) / norm
            if ub < best:
                continue
        acts = _rotation_activities_tab(
            ot,
            ox,
            oy,
            orho,
            oth,
            types[a:b],
            xs[a:b],
            ys[a:b],
            rhos[a:b],
            ths[a:b],
            n_h,
            alpha,
            k_lo,
            k_count,
            cos_h,
            sin_h,
        )
        evaluated += 1
        k = k_lo % n_h
        for kk in range(k_count):
            kw = (k_lo + kk) % n_h
            if acts[kw] > acts[k]:
                k = kw
        v = min(1.0, max(-1.0, acts[k] / norm))
        scores[c] = v
        head[c] = k
        if v > best:
            best = v
    return scores, head, evaluated


@nb.njit(cache=True)
def _polar_sums(ot, orho, oth, chan, n_q, alpha, dr, n_b, pad, buf):  # pragma: no cover
    # S[b, q, a]: the sum of f1 over the observed cues of channel q (n_q: all of them) at the
    # polar node (b dr, a degrees); rows n_b.. stay 0 (stored cues beyond the query's reach),
    # the columns 360 .. 360 + pad - 1 repeat the first ones (runs need no wrap)
    n_a = 360
    size = (n_b + 1) * (n_q + 1) * (n_a + pad)
    S = buf[:size].reshape((n_b + 1, n_q + 1, n_a + pad))
    S[:] = 0.0
    da = 2.0 * math.pi / n_a
    a2 = alpha * alpha
    inv_a = 1.0 / alpha
    cos_a = np.empty(n_a)
    sin_a = np.empty(n_a)
    for a in range(n_a):
        cos_a[a] = math.cos(a * da)
        sin_a[a] = math.sin(a * da)
    for i in range(ot.shape[0]):
        r = orho[i]
        q = chan[ot[i]]
        ct = math.cos(oth[i])
        st = math.sin(oth[i])
        b_lo = max(0, int(math.ceil((r - alpha) / dr)))
        b_hi = min(n_b - 1, int(math.floor((r + alpha) / dr)))
        for b in range(b_lo, b_hi + 1):
            rb = b * dr
            den = 2.0 * rb * r
            if den <= 1e-12:
                half = math.pi
            else:
                c = (rb * rb + r * r - a2) / den
                half = math.pi if c <= -1.0 else (0.0 if c >= 1.0 else math.acos(c))
            if half >= math.pi - da:
                a_lo = 0
                a_hi = n_a - 1
            else:
                a_lo = int(math.ceil((oth[i] - half) / da))
                a_hi = int(math.floor((oth[i] + half) / da))
            c0 = rb * rb + r * r
            row_all = S[b, n_q]
            row_q = S[b, q]
            # the columns a_lo .. a_hi in at most two runs that do not wrap (no modulo inside)
            first = a_lo % n_a
            n_run = a_hi - a_lo + 1
            for part in range(2):
                if part == 0:
                    u0 = first
                    u1 = min(n_a, first + n_run)
                else:
                    u0 = 0
                    u1 = first + n_run - n_a
                # branch-free (a node beyond alpha adds 0.0, which changes nothing) so that
                # the run vectorises
                if q < n_q:
                    for a in range(u0, u1):
                        d2 = max(c0 - den * (cos_a[a] * ct + sin_a[a] * st), 0.0)
                        v = np.float32(max(1.0 - math.sqrt(d2) * inv_a, 0.0))
                        row_all[a] += v
                        row_q[a] += v
                else:
                    for a in range(u0, u1):
                        d2 = max(c0 - den * (cos_a[a] * ct + sin_a[a] * st), 0.0)
                        row_all[a] += np.float32(max(1.0 - math.sqrt(d2) * inv_a, 0.0))
    for b in range(n_b):
        for q in range(n_q + 1):
            for a in range(n_a, n_a + pad):
                S[b, q, a] = S[b, q, a - n_a]
    return S


@nb.njit(cache=True)
def _pooled_field(S, s, n_v):  # pragma: no cover
    # P[b, q, r, v]: the best over the s columns from r + s v of the channel's field 2 S_q - S_all
    # (q = n_q: -S_all, for the types the query lacks). The residue layout puts the sub-windows
    # of one stored cue next to each other
    n_b1, n_q1, width = S.shape
    n_q = n_q1 - 1
    P = np.empty((n_b1, n_q1, s, n_v), np.float32)
    g = np.empty(width, np.float32)
    m = np.empty(width, np.float32)
    col = np.empty(s * n_v, np.int64)
    for r in range(s):
        for v in range(n_v):
            col[r * n_v + v] = (r + s * v) % 360
    top = width - s + 1  # m[a] = max g[a .. a + s - 1] for a < top (>= 360)
    for b in range(n_b1):
        all_zero = True
        for a in range(width):
            if S[b, n_q, a] != 0.0:
                all_zero = False
                break
        for qq in range(n_q1):
            q = n_q - qq  # the absent channel first: rows without a cue of type q copy it
            out = P[b, q].reshape(-1)
            if all_zero:
                out[:] = 0.0
                continue
            if q < n_q:
                empty = True
                for a in range(width):
                    if S[b, q, a] != 0.0:
                        empty = False
                        break
                if empty:
                    out[:] = P[b, n_q].reshape(-1)
                    continue
                for a in range(width):
                    g[a] = 2.0 * S[b, q, a] - S[b, n_q, a]
            else:
                for a in range(width):
                    g[a] = -S[b, n_q, a]
            # m[a] = max g[a .. a + s - 1]: one contiguous pass per shift (they vectorise)
            for a in range(top):
                m[a] = g[a]
            for d in range(1, s):
                for a in range(top):
                    if g[a + d] > m[a]:
                        m[a] = g[a + d]
            for c in range(s * n_v):
                out[c] = m[col[c]]
    return P


@nb.njit(cache=True)
def _reach_end(cbt, a, b, zero):  # pragma: no cover
    # the end of a place's cues within the query's reach (they are in order of radius): a few
    # steps back from the end first (usually all or all but a few are within reach), then a
    # binary search
    for _ in range(4):
        if b <= a or cbt[b - 1] < zero:
            return b
        b -= 1
    lo = a
    hi = b
    while lo < hi:
        mid = (lo + hi) // 2
        if cbt[mid] >= zero:
            hi = mid
        else:
            lo = mid + 1
    return lo


@nb.njit(cache=True)
def _stage1_scores(P, cbt, ca, starts, ends, alive, chan, r_tab, v_tab, n_w, norms, rows, part,
                   lanes):  # fmt: skip  # pragma: no cover
    # the pooled sub-window sums of the rows' cues within the query's reach: all of them
    # (part 0), the outer half (1) or the inner half (2, added to the lanes the outer half
    # left). Returns each row's best sub-window (normalised; forgotten rows -inf) and lanes
    # (rows, max(n_w, 8)) is overwritten with the sums. cbt packs a cue's radial bin and type
    # as b * 8 + t (b < 4096), in order of radius within a place
    n_b1, n_q1, s, n_v = P.shape
    flat = P.reshape(-1)
    n_p = rows.shape[0]
    out = np.empty(n_p, np.float32)
    last = n_b1 - 1
    row_of = np.empty((last + 1) * 8, np.int32)
    zero = last * 8  # from here on, cues are beyond the query's reach (the zero row)
    for b in range(last + 1):
        for t in range(8):
            row_of[b * 8 + t] = (b * n_q1 + chan[t]) * s * n_v
    col_of = np.empty(360, np.int32)
    for a in range(360):
        col_of[a] = r_tab[a] * n_v + v_tab[a]
    for rr in range(n_p):
        p = rows[rr]
        if not alive[p] or norms[p] <= 0.0:
            out[rr] = -np.inf if not alive[p] else 0.0
            continue
        j_lo = starts[p]
        j_hi = _reach_end(cbt, j_lo, ends[p], zero)
        if part == 1:
            j_lo = (j_lo + j_hi) // 2
        elif part == 2:
            j_hi = (j_lo + j_hi) // 2
        if n_w <= 8:
            if part == 2:
                a0, a1, a2, a3 = lanes[rr, 0], lanes[rr, 1], lanes[rr, 2], lanes[rr, 3]
                a4, a5, a6, a7 = lanes[rr, 4], lanes[rr, 5], lanes[rr, 6], lanes[rr, 7]
            else:
                a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = np.float32(0.0)
            for j in range(j_lo, j_hi):
                i = row_of[cbt[j]] + col_of[ca[j]]
                a0 += flat[i]
                a1 += flat[i + 1]
                a2 += flat[i + 2]
                a3 += flat[i + 3]
                a4 += flat[i + 4]
                a5 += flat[i + 5]
                a6 += flat[i + 6]
                a7 += flat[i + 7]
            lanes[rr, 0], lanes[rr, 1], lanes[rr, 2], lanes[rr, 3] = a0, a1, a2, a3
            lanes[rr, 4], lanes[rr, 5], lanes[rr, 6], lanes[rr, 7] = a4, a5, a6, a7
        else:
            if part != 2:
                lanes[rr, :] = 0.0
            for j in range(j_lo, j_hi):
                i = row_of[cbt[j]] + col_of[ca[j]]
                for u in range(n_w):
                    lanes[rr, u] += flat[i + u]
        best = lanes[rr, 0]
        for u in range(1, n_w):
            if lanes[rr, u] > best:
                best = lanes[rr, u]
        out[rr] = best / norms[p]
    return out


@nb.njit(cache=True)
def _stage2_scores(S, cb, ct, ca, starts, ends, rows, chan, s0, count, norms):
    # pragma: no cover
    # Eq. 1 from the fine polar field at every head direction of the window, for the rows
    n_b1, n_q1, _ = S.shape
    n_q = n_q1 - 1
    last = n_b1 - 1
    out = np.empty(rows.shape[0])
    acc = np.zeros(count, np.float32)
    for r in range(rows.shape[0]):
        p = rows[r]
        if norms[p] <= 0.0:
            out[r] = 0.0
            continue
        acc[:] = 0.0
        for j in range(starts[p], ends[p]):
            b = cb[j]
            if b >= last:
                break  # in order of radius: the rest are beyond the query's reach
            base = (ca[j] - s0) % 360
            q = chan[ct[j]]
            g = S[b, n_q, base : base + count]
            if q < n_q:
                h = S[b, q, base : base + count]
                for u in range(count):
                    acc[u] += 2.0 * h[u] - g[u]
            else:
                for u in range(count):
                    acc[u] -= g[u]
        best = acc[0]
        for u in range(1, count):
            if acc[u] > best:
                best = acc[u]
        out[r] = min(1.0, best / norms[p])
    return out


def rotation_activities(
    obs_types: np.ndarray, obs_xy: np.ndarray, pc_types: np.ndarray, pc_xy: np.ndarray,
    n_headings: int, alpha: float,
) -> np.ndarray:  # fmt: skip
    """Eq. 4 (unnormalised) for the rotations 2 pi k / n_headings, k = 0..n_headings-1: (H,).

    Equal to ``kernels.place_cell_activity_reference`` at those headings, to rounding."""
    ot = np.asarray(obs_types, np.int64).reshape(-1)
    pt = np.asarray(pc_types, np.int64).reshape(-1)
    o = np.asarray(obs_xy, np.float64).reshape(-1, 2)
    p = np.asarray(pc_xy, np.float64).reshape(-1, 2)
    return _rotation_activities(
        ot, o[:, 0].copy(), o[:, 1].copy(), np.hypot(o[:, 0], o[:, 1]),
        np.arctan2(o[:, 1], o[:, 0]), pt, p[:, 0].copy(), p[:, 1].copy(),
        np.hypot(p[:, 0], p[:, 1]), np.arctan2(p[:, 1], p[:, 0]), int(n_headings), float(alpha),
    )  # fmt: skip


# --------------------------------------------------------------------------------------------
# the recognizer
# --------------------------------------------------------------------------------------------


class _Buffer:
    """A growable 1-D array (amortised appends)."""

    def __init__(self, dtype, capacity: int = 1024) -> None:
        self.data = np.zeros(capacity, dtype)
        self.size = 0

    def extend(self, values: np.ndarray) -> None:
        n = values.shape[0]
        if self.size + n > self.data.shape[0]:
            cap = max(2 * self.data.shape[0], self.size + n)
            new = np.zeros(cap, self.data.dtype)
            new[: self.size] = self.data[: self.size]
            self.data = new
        self.data[self.size : self.size + n] = values
        self.size += n

    @property
    def view(self) -> np.ndarray:
        return self.data[: self.size]


_CUE_FIELDS = ("types", "x", "y", "rho", "th", "owner")
_POLAR_FIELDS = {"bt1": np.uint16, "b2": np.int16, "a": np.int16, "t": np.int8}
_ROW_FIELDS = ("starts", "ends", "selfs", "alive")


class PlaceRecognizer:
    """Stored place cells' contexts, and the query "which stored place is this view?".

    ``add(place_id, context)`` stores a context in the place cell's frame; ``remove(place_id)``
    forgets it; ``query(context, k)`` ranks the stored places for an observed (egocentric) context
    as ``[(place_id, score, heading_rad), ...]``, best first, where score is the normalised Eq. 1
    and heading the head direction giving it (the rotation taking the view into the place frame).
    """

    def __init__(self, params: RecognitionParams | None = None) -> None:
        self.params = params or RecognitionParams()
        self._reset()
        self._buffers = [np.empty(0, np.float32), np.empty(0, np.float32)]
        self._lanes = np.empty(0, np.float32)
        self.last_evaluated = 0
        """How many places the last query scored exactly (the rest were bounded out)."""

    def _reset(self) -> None:
        dtypes = {"types": np.int64, "owner": np.int64}
        self._cue = {f: _Buffer(dtypes.get(f, np.float64)) for f in _CUE_FIELDS}
        row_dtypes = {"starts": np.int64, "ends": np.int64, "selfs": np.float64, "alive": np.bool_}
        self._row = {f: _Buffer(row_dtypes[f], 64) for f in _ROW_FIELDS}
        self._polar = {f: _Buffer(d) for f, d in _POLAR_FIELDS.items()}
        self._ids: list[int] = []
        self._row_of: dict[int, int] = {}

    # storage ------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._row_of)

    def __contains__(self, place_id: object) -> bool:
        return place_id in self._row_of

    def add(self, place_id: int, context: Context) -> None:
        """Store (or replace) the context of a place cell, in the place cell's own frame."""
        if not isinstance(context, Context):
            raise RecognitionError(f"add() needs a Context, got {type(context).__name__}")
        pid = int(place_id)
        if pid in self._row_of:
            self.remove(pid)
        types = np.asarray(context.types, np.int64)
        x, y = context.xy[:, 0].copy(), context.xy[:, 1].copy()
        rho, th = np.hypot(x, y), np.arctan2(y, x)
        self._append(pid, types, x, y, rho, th)

    def _append(self, pid, types, x, y, rho, th, self_sim=None) -> None:
        row = len(self._ids)
        start = self._cue["types"].size
        for name, arr in zip(_CUE_FIELDS[:5], (types, x, y, rho, th), strict=True):
            self._cue[name].extend(arr)
        self._cue["owner"].extend(np.full(types.shape[0], row, np.int64))
        # the candidate stages' bins, in order of radius (their lookups then walk the fields
        # outwards); the stages only sum over a place's cues, so the order is free
        pol = self._polar
        by_rho = np.argsort(rho, kind="stable")
        r_s, t_s = rho[by_rho], types[by_rho]
        b1 = np.minimum(np.rint(r_s / self.params.stage1_resolution), 4095).astype(np.int64)
        pol["bt1"].extend((b1 * 8 + t_s).astype(np.uint16))
        b2 = np.minimum(np.rint(r_s / self.params.stage2_resolution), 32000)
        pol["b2"].extend(b2.astype(np.int16))
        pol["a"].extend((np.rint(np.degrees(th[by_rho])).astype(np.int64) % 360).astype(np.int16))
        pol["t"].extend(t_s.astype(np.int8))
        if self_sim is None:
            self_sim = _self_similarity(types, x, y, self.params.alpha)
        self._row["starts"].extend(np.array([start]))
        self._row["ends"].extend(np.array([start + types.shape[0]]))
        self._row["selfs"].extend(np.array([self_sim], np.float64))
        self._row["alive"].extend(np.array([True]))

        self._ids.append(pid)
        self._row_of[pid] = row

    def remove(self, place_id: int) -> None:
        """Forget a place cell (storage is reclaimed once half the rows are forgotten)."""
        pid = int(place_id)
        row = self._row_of.pop(pid, None)
        if row is None:
            raise RecognitionError(f"place {pid} is not stored in this recognizer")
        self._row["alive"].view[row] = False
        if len(self._row_of) * 2 < len(self._ids) and len(self._ids) > 64:
            self._compact()

    def _compact(self) -> None:
        cue = {f: b.view.copy() for f, b in self._cue.items()}
        rows = {f: b.view.copy() for f, b in self._row.items()}
        keep = [(pid, self._row_of[pid]) for pid in self._ids if pid in self._row_of]
        self._reset()
        for pid, row in keep:
            sl = slice(rows["starts"][row], rows["ends"][row])
            self._append(pid, *(cue[f][sl] for f in _CUE_FIELDS[:5]), rows["selfs"][row])

    def context_of(self, place_id: int) -> Context:
        """The stored context of a place (in its frame)."""
        row = self._row_of.get(int(place_id))
        if row is None:
            raise RecognitionError(f"place {place_id} is not stored in this recognizer")
        sl = slice(self._row["starts"].view[row], self._row["ends"].view[row])
        xy = np.stack([self._cue["x"].view[sl], self._cue["y"].view[sl]], axis=1)
        return Context(self._cue["types"].view[sl], xy)

    @property
    def nbytes(self) -> int:
        """Bytes held for the stored place cells (contexts, polar copies and bins, per-place rows;
        the candidate stages' fields belong to the query and are not kept)."""
        bufs = list(self._cue.values()) + list(self._row.values()) + list(self._polar.values())
        return int(sum(b.data.nbytes for b in bufs))

    # queries ------------------------------------------------------------------------------
    def _prepare(self, context: Context):
        if not isinstance(context, Context):
            raise RecognitionError(f"query() needs a Context, got {type(context).__name__}")
        ot = np.asarray(context.types, np.int64)
        ox, oy = context.xy[:, 0].copy(), context.xy[:, 1].copy()
        orho, oth = np.hypot(ox, oy), np.arctan2(oy, ox)
        s_obs = _self_similarity(ot, ox, oy, self.params.alpha)
        return ot, ox, oy, orho, oth, s_obs

    def _norms(self, s_obs: float) -> np.ndarray:
        # memoised for the query's stages (the same s_obs and stored rows come back)
        buf = self._row["selfs"]
        key = (s_obs, buf.size, id(buf.data))
        memo = self.__dict__.get("_norms_memo")
        if memo is not None and memo[0] == key:
            return memo[1]
        selfs = buf.view
        if self.params.normalisation == "geometric":
            out = np.sqrt(max(s_obs, 0.0) * np.maximum(selfs, 0.0))
        else:
            out = np.maximum(s_obs, selfs)
        self._norms_memo = (key, out)
        return out

    def _window(self, heading: float | None, window_deg: float | None) -> tuple[int, int]:
        """The searched head directions as a circular index window (k_lo, k_count)."""
        n_h = self.params.n_headings
        if heading is None:
            return 0, n_h
        if not math.isfinite(heading):
            raise RecognitionError(f"query heading must be finite, got {heading!r}")
        w = self.params.window_deg if window_deg is None else float(window_deg)
        if not (0 <= w <= 180):
            raise RecognitionError(f"query window_deg must be in [0, 180], got {window_deg!r}")
        step = 2.0 * math.pi / n_h
        k0 = int(round(heading / step))
        half = int(math.floor(math.radians(w) / step + 1e-9))
        count = min(2 * half + 1, n_h)
        return (k0 - half) % n_h, count

    def _scratch(self, which: int, n_b: int, n_q: int, pad: int) -> np.ndarray:
        """A reused buffer for a query field (fresh large arrays cost page faults per query)."""
        size = (n_b + 1) * (n_q + 1) * (360 + pad)
        buf = self._buffers[which]
        if buf.shape[0] < size:
            buf = np.empty(max(size, 2 * buf.shape[0]), np.float32)
            self._buffers[which] = buf
        return buf

    def _channels(self, ot: np.ndarray) -> tuple[np.ndarray, int]:
        """Each cue type's channel in the query's fields: 0..n_q-1 for the types the query has,
        n_q for the others (their field is -S_all: every observed cue is of another type)."""
        present = np.unique(ot)
        chan = np.full(max(N_CUE_TYPES, int(ot.max()) + 1), present.shape[0], np.int64)
        chan[present] = np.arange(present.shape[0])
        return chan, int(present.shape[0])

    def candidate_scores(
        self, context: Context, heading: float | None = None, window_deg: float | None = None
    ) -> np.ndarray:
        """The first candidate stage's score of every stored row (normalised, an upper bound of
        Eq. 1 up to the fields' sampling; forgotten rows, and rows the ``n_stage0`` pre-pass
        dropped, -inf)."""
        prepared = self._prepare(context)
        k_lo, k_count = self._window(heading, window_deg)
        return self._stage1(prepared, self._channels(prepared[0]), k_lo, k_count)

    def _stage1(self, prepared, channels, k_lo: int, k_count: int) -> np.ndarray:
        ot, _, _, orho, oth, s_obs = prepared
        chan, n_q = channels
        p = self.params
        s = p.stage1_subwindow_deg
        n_w = -(-k_count // s)
        n_v = -(-360 // s) + max(n_w, 8)  # the 8-lane path reads 8 values
        dr = p.stage1_resolution
        n_b = int(math.ceil((float(orho.max()) + p.alpha) / dr)) + 1
        S = _polar_sums(
            ot, orho, oth, chan, n_q, p.alpha, dr, n_b, s, self._scratch(0, n_b, n_q, s)
        )
        P = _pooled_field(S, s, n_v)
        # lane w covers the head directions k_lo + s (n_w - w) - 1 down to k_lo + s (n_w - w - 1)
        base = (np.arange(360) - (k_lo + s * n_w - 1)) % 360
        pol = self._polar
        args = (
            P, pol["bt1"].view, pol["a"].view, self._row["starts"].view, self._row["ends"].view,
            self._row["alive"].view, chan, base % s, base // s, n_w,
            self._norms(s_obs).astype(np.float32),
        )  # fmt: skip
        n = len(self._ids)
        rows = np.arange(n, dtype=np.int64)
        width = max(n_w, 8)
        if self._lanes.shape[0] < n * width:
            self._lanes = np.empty(2 * n * width, np.float32)
        lanes = self._lanes[: n * width].reshape(n, width)
        if p.n_stage0 == 0 or n <= p.n_stage0:
            return _stage1_scores(*args, rows, 0, lanes)
        # the outer half of each place's cues first; the inner half only for the best
        outer = _stage1_scores(*args, rows, 1, lanes)
        keep = np.argpartition(-outer, p.n_stage0 - 1)[: p.n_stage0].astype(np.int64)
        out = np.full(n, -np.inf, np.float32)
        out[keep] = _stage1_scores(*args, keep, 2, lanes[keep])
        return out

    def _stage2(self, prepared, channels, rows: np.ndarray, k_lo: int, k_count: int):
        ot, _, _, orho, oth, s_obs = prepared
        chan, n_q = channels
        p = self.params
        dr = p.stage2_resolution
        n_b = int(math.ceil((float(orho.max()) + p.alpha) / dr)) + 1
        S = _polar_sums(
            ot, orho, oth, chan, n_q, p.alpha, dr, n_b, k_count,
            self._scratch(1, n_b, n_q, k_count),
        )  # fmt: skip
        pol = self._polar
        return _stage2_scores(
            S, pol["b2"].view, pol["t"].view, pol["a"].view, self._row["starts"].view,
            self._row["ends"].view, rows, chan, k_lo + k_count - 1, k_count,
            self._norms(s_obs),
        )  # fmt: skip

    def _score_rows(self, prepared, rows: np.ndarray, use_bound: bool, k_lo: int, k_count: int):
        ot, ox, oy, orho, oth, s_obs = prepared
        p = self.params
        c, r = self._cue, self._row
        return _best_of(
            ot, ox, oy, orho, oth, s_obs, rows.astype(np.int64), r["starts"].view,
            r["ends"].view, c["types"].view, c["x"].view, c["y"].view, c["rho"].view,
            c["th"].view, r["selfs"].view, p.n_headings, p.alpha,
            p.normalisation == "geometric", use_bound, k_lo, k_count,
        )  # fmt: skip

    def _ranked(self, rows, scores, head, k):
        ok = np.isfinite(scores)
        rows, scores, head = rows[ok], scores[ok], head[ok]
        order = np.lexsort((rows, -scores))[:k]
        step = 2.0 * math.pi / self.params.n_headings
        return [(self._ids[int(rows[i])], float(scores[i]), float(head[i] * step)) for i in order]

    def query(
        self,
        context: Context,
        k: int = 1,
        heading: float | None = None,
        window_deg: float | None = None,
    ) -> list[tuple[int, float, float]]:
        """The ``k`` best stored places for an observed context: [(place_id, score, heading)].

        All head directions are searched, or, given ``heading`` (rad, the estimated allocentric
        heading), those within ``window_deg`` (default ``params.window_deg``) of it."""
        if len(self) == 0 or len(context) == 0:
            return []
        prepared = self._prepare(context)
        k_lo, k_count = self._window(heading, window_deg)
        p = self.params
        n_exact = max(p.n_candidates, k)
        if p.n_headings != 360 or len(self._ids) < n_exact:
            # the polar fields sample every degree; few places: score them all
            return self.query_exhaustive(context, k, heading, window_deg)
        channels = self._channels(prepared[0])
        s1 = self._stage1(prepared, channels, k_lo, k_count)
        n1 = min(max(p.n_stage1, n_exact), len(self._ids))
        rows = np.argpartition(-s1, n1 - 1)[:n1] if n1 < s1.shape[0] else np.arange(n1)
        rows = rows[np.isfinite(s1[rows])].astype(np.int64)
        s2 = self._stage2(prepared, channels, rows, k_lo, k_count)
        order = np.lexsort((rows, -s2))
        exact = rows[order[:n_exact]]
        scores, head, evaluated = self._score_rows(prepared, exact, False, k_lo, k_count)
        if k == 1 and scores.shape[0] and scores.max() >= 1.0:
            # clipped at 1: every place reaching 1 ties, and the lowest row wins; score the
            # other candidates of lower row that the second stage puts near 1
            win = int(exact[np.flatnonzero(scores >= 1.0).min()])
            rest = rows[order[n_exact:]]
            more = rest[(s2[order[n_exact:]] >= 0.8) & (rest < win)]
            if more.shape[0]:
                s_m, h_m, e_m = self._score_rows(prepared, more, False, k_lo, k_count)
                exact = np.concatenate([exact, more])
                scores = np.concatenate([scores, s_m])
                head = np.concatenate([head, h_m])
                evaluated += e_m
        self.last_evaluated = int(evaluated)
        return self._ranked(exact, scores, head, k)

    def query_exhaustive(
        self,
        context: Context,
        k: int = 1,
        heading: float | None = None,
        window_deg: float | None = None,
    ) -> list[tuple[int, float, float]]:
        """The exact top ``k`` over every stored place (the comparison for recall). For k == 1 a
        place whose rotation-invariant bound is below the best score so far is skipped: the
        answer is that of scoring every place (the bound is rigorous)."""
        if len(self) == 0 or len(context) == 0:
            return []
        prepared = self._prepare(context)
        k_lo, k_count = self._window(heading, window_deg)
        rows = np.flatnonzero(self._row["alive"].view).astype(np.int64)
        scores, head, evaluated = self._score_rows(prepared, rows, k == 1, k_lo, k_count)
        self.last_evaluated = int(evaluated)
        return self._ranked(rows, scores, head, k)
