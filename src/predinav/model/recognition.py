"""Place recognition over many stored place cells (Sec. 4.6, Eq. 1 and 4), in two stages.

1. **Candidates** from a coarse Eq. 1: the query's cues, rotated to a few proxy head directions
   (every ``proxy_step_deg``), are turned into per-type fields of Eq. 4 (same type +f1, other
   type -f1) on cells of ``proxy_resolution``; each stored place keeps its ``proxy_cues`` nearest
   cues, and one compiled pass over them adds up every place's proxy score. The ``n_candidates``
   best go on. Rotation-invariant descriptors were tried first, on the bench's random block world:
   a per-type ring key (cosine) and the rotation-invariant bound below ranked the exhaustive
   winner first in about a third of the queries; Eq. 1's maximum is sharp in heading (far cues
   move 0.5 BU per degree), so a candidate stage must search headings, at 5 degrees at least.
   When the caller knows the heading (place cells share the allocentric frame of the head
   direction cells, so only the drift since the place was stored is unknown: ``heading`` and
   ``window_deg``), only that window is searched, by both stages.
2. **Exact scores**: Eq. 1 (the best of Eq. 4 over the head directions), normalised as the place
   cells are (``PlaceCellParams.normalisation``), on the candidates only.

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
      image units per BU, interpretation.md).
    normalisation: as ``PlaceCellParams.normalisation``: divide Eq. 4 by the larger of the two
      self-similarities ("max_self") or by their geometric mean ("geometric"); clipped to [-1, 1].
    n_headings: head direction cells searched by Eq. 1 (360, one per degree, Sec. 4.2).
    n_candidates: how many places the candidate stage hands to the exact stage (24).
    window_deg: half-width of the heading window searched around a given heading (20 degrees,
      as ``HeadDirectionParams.recognition_window_deg``).
    proxy_step_deg: heading step of the candidate stage (5 degrees: at 10 the exhaustive winner
      fell out of the candidates far more often on the bench's world).
    proxy_resolution: cell side of the candidate stage's fields, BU.
    proxy_extent: half-width of those fields, BU (cues farther from the place are not used by
      the candidate stage; the exact stage uses every cue).
    proxy_sweep: sweep each observed cue over its proxy heading's interval (see _proxy_fields;
      off: it cost recall on the bench's world).
    proxy_axes: add the rotations by multiples of 90 degrees to the proxy headings (see
      ``_proxy_headings``; off: no gain measured at a proxy resolution of 0.5 BU, whose nodes
      blur such a sharp peak: at 0.1 BU the proxy there is within 0.01 of Eq. 1).
    proxy_cues: stored cues per place used by the candidate stage (the nearest ones; 400, all
      of a full context: with the 48 nearest, recall@1 at N = 10,000 fell from 0.85 to 0.6, for
      a query about twice as fast).
    """

    alpha: float = 1.5
    normalisation: Literal["max_self", "geometric"] = "max_self"
    n_headings: int = 360
    n_candidates: int = 24
    window_deg: float = 20.0
    proxy_step_deg: float = 5.0
    proxy_resolution: float = 0.5
    proxy_extent: float = 30.0
    proxy_cues: int = 400
    proxy_sweep: bool = False
    proxy_axes: bool = False

    def __post_init__(self) -> None:
        for name in ("alpha", "window_deg", "proxy_step_deg", "proxy_resolution", "proxy_extent"):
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
        for name, low in (("n_headings", 4), ("n_candidates", 1), ("proxy_cues", 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or v < low:
                raise RecognitionError(
                    f"RecognitionParams.{name} must be an int >= {low}, got {v!r}"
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
    if k_count < 0 or k_count > n_h:
        k_count = n_h
    out = np.zeros(n_h)
    two_pi = 2.0 * math.pi
    step = two_pi / n_h
    cos_h = np.empty(n_h)
    sin_h = np.empty(n_h)
    for k in range(n_h):
        cos_h[k] = math.cos(k * step)
        sin_h[k] = math.sin(k * step)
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
        acts = _rotation_activities(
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
def _proxy_fields(
    ot, ox, oy, cos_k, sin_k, half_sweep, alpha, r, half, tmap, n_q, n_types
):  # pragma: no cover
    # G[node, t, k]: Eq. 4's field at a node (step r over [-half, half]^2) for a stored cue of
    # type t, the observed cues rotated by proxy heading k, each swept over +-half_sweep rad
    # (f1 of the distance to the chord of its arc, less the arc's bulge): the best of each
    # term over the proxy heading's interval, so that a sharp peak of Eq. 1 between two proxy
    # headings is not missed. G = 2 S_t - S_all (S_t = 0 for unobserved types)
    n = int(2.0 * half / r) + 1
    n_k = cos_k.shape[0]
    f = np.zeros((n * n, n_q + 1, n_k), np.float32)
    inv_a = 1.0 / alpha
    cd = math.cos(half_sweep)
    sd = math.sin(half_sweep)
    for k in range(n_k):
        c = cos_k[k]
        s = sin_k[k]
        for i in range(ot.shape[0]):
            px = c * ox[i] - s * oy[i]
            py = s * ox[i] + c * oy[i]
            # the arc's end points and its bulge over the chord
            ax = cd * px + sd * py
            ay = -sd * px + cd * py
            bx = cd * px - sd * py
            by = sd * px + cd * py
            bulge = math.hypot(px, py) * (1.0 - cd)
            ux = bx - ax
            uy = by - ay
            uu = ux * ux + uy * uy
            reach = alpha + bulge
            x_lo = max(0, int(math.floor((min(ax, bx) - reach + half) / r)))
            x_hi = min(n - 1, int(math.ceil((max(ax, bx) + reach + half) / r)))
            y_lo = max(0, int(math.floor((min(ay, by) - reach + half) / r)))
            y_hi = min(n - 1, int(math.ceil((max(ay, by) + reach + half) / r)))
            q = tmap[ot[i]]
            for cy in range(y_lo, y_hi + 1):
                yc = -half + cy * r
                for cx in range(x_lo, x_hi + 1):
                    xc = -half + cx * r
                    tpar = 0.0
                    if uu > 0.0:
                        tpar = min(1.0, max(0.0, ((xc - ax) * ux + (yc - ay) * uy) / uu))
                    d = math.hypot(xc - ax - tpar * ux, yc - ay - tpar * uy) - bulge
                    if d < alpha:
                        v = 1.0 - max(d, 0.0) * inv_a
                        node = cy * n + cx
                        f[node, q, k] += v
                        f[node, n_q, k] += v
    g = np.empty((n * n, n_types, n_k), np.float32)
    for node in range(n * n):
        for t in range(n_types):
            q = tmap[t]
            for k in range(n_k):
                v = -f[node, n_q, k]
                if q >= 0:
                    v += 2.0 * f[node, q, k]
                g[node, t, k] = v
    return g


@nb.njit(cache=True)
def _proxy_gather(g, cells, pt, owner, acc):  # pragma: no cover
    # add the field at each proxy cue's node to its row's accumulator (one per proxy heading)
    n_k = g.shape[2]
    for j in range(cells.shape[0]):
        cell = cells[j]
        if cell < 0:
            continue
        row = owner[j]
        t = pt[j]
        for k in range(n_k):
            acc[row, k] += g[cell, t, k]


@nb.njit(cache=True)
def _row_best(acc):  # pragma: no cover
    n_rows = acc.shape[0]
    n_k = acc.shape[1]
    best = np.empty(n_rows)
    for row in range(n_rows):
        m = acc[row, 0]
        for k in range(1, n_k):
            if acc[row, k] > m:
                m = acc[row, k]
        best[row] = m
    return best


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
_PROXY_FIELDS = ("types", "cell", "owner")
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
        self.last_evaluated = 0
        """How many places the last query scored exactly (the rest were bounded out)."""

    def _reset(self) -> None:
        dtypes = {"types": np.int64, "owner": np.int64}
        self._cue = {f: _Buffer(dtypes.get(f, np.float64)) for f in _CUE_FIELDS}
        row_dtypes = {"starts": np.int64, "ends": np.int64, "selfs": np.float64, "alive": np.bool_}
        self._row = {f: _Buffer(row_dtypes[f], 64) for f in _ROW_FIELDS}
        self._proxy = {f: _Buffer(np.int32 if f == "cell" else np.int64) for f in _PROXY_FIELDS}
        self._ids: list[int] = []
        self._row_of: dict[int, int] = {}
        self._proxy_sorted: tuple | None = None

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
        near = np.argsort(rho, kind="stable")[: self.params.proxy_cues]
        near = near[rho[near] < self.params.proxy_extent]
        self._proxy["types"].extend(types[near])
        self._proxy["cell"].extend(self._node_of(x[near], y[near]))
        self._proxy["owner"].extend(np.full(near.shape[0], row, np.int64))
        if self_sim is None:
            self_sim = _rotation_activities(
                types, x, y, rho, th, types, x, y, rho, th, 1, self.params.alpha
            )[0]
        self._row["starts"].extend(np.array([start]))
        self._row["ends"].extend(np.array([start + types.shape[0]]))
        self._row["selfs"].extend(np.array([self_sim], np.float64))
        self._row["alive"].extend(np.array([True]))
        self._ids.append(pid)
        self._row_of[pid] = row

    def _node_of(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The candidate stage's node nearest to each position (-1 outside its fields)."""
        p = self.params
        n = int(2.0 * p.proxy_extent / p.proxy_resolution) + 1
        cx = np.rint((x + p.proxy_extent) / p.proxy_resolution).astype(np.int64)
        cy = np.rint((y + p.proxy_extent) / p.proxy_resolution).astype(np.int64)
        ok = (cx >= 0) & (cx < n) & (cy >= 0) & (cy < n)
        return np.where(ok, cy * n + cx, -1).astype(np.int32)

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
        """Bytes held for the stored place cells (contexts, polar copies, per-place rows)."""
        bufs = list(self._cue.values()) + list(self._row.values()) + list(self._proxy.values())
        extra = sum(a.nbytes for a in (self._proxy_sorted or ())[:3])
        return int(sum(b.data.nbytes for b in bufs) + extra)

    # queries ------------------------------------------------------------------------------
    def _prepare(self, context: Context):
        if not isinstance(context, Context):
            raise RecognitionError(f"query() needs a Context, got {type(context).__name__}")
        ot = np.asarray(context.types, np.int64)
        ox, oy = context.xy[:, 0].copy(), context.xy[:, 1].copy()
        orho, oth = np.hypot(ox, oy), np.arctan2(oy, ox)
        s_obs = _rotation_activities(
            ot, ox, oy, orho, oth, ot, ox, oy, orho, oth, 1, self.params.alpha
        )[0]
        return ot, ox, oy, orho, oth, s_obs

    def _norms(self, s_obs: float) -> np.ndarray:
        selfs = self._row["selfs"].view
        if self.params.normalisation == "geometric":
            return np.sqrt(max(s_obs, 0.0) * np.maximum(selfs, 0.0))
        return np.maximum(s_obs, selfs)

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

    def _sorted_proxy(self):
        """The proxy cues sorted by node (so that the gather walks the fields in order), up to
        ``n_sorted``; cues added since are gathered from the tail. Re-sorted when the tail
        passes a quarter of the sorted part."""
        q = self._proxy
        size = q["cell"].size
        cached = self._proxy_sorted
        if cached is None or size - cached[3] > max(4096, cached[3] // 4) or cached[3] > size:
            order = np.argsort(q["cell"].view, kind="stable")
            cached = (
                q["cell"].view[order].copy(), q["types"].view[order].copy(),
                q["owner"].view[order].copy(), size,
            )  # fmt: skip
            self._proxy_sorted = cached
        return cached

    def _proxy_headings(self, k_lo: int, k_count: int) -> np.ndarray:
        """The candidate stage's head directions: every ``proxy_step_deg`` across the window,
        plus (``proxy_axes``) the rotations by multiples of 90 degrees inside it. They align a
        block world's axis-parallel walls, and Eq. 1 can peak there within a degree or two (a
        view facing along an axis matches the lattice of many places): a 5-degree grid would
        step over it."""
        step = 2.0 * math.pi / self.params.n_headings
        span = k_count * step
        n = max(1, int(math.ceil(math.degrees(span) / self.params.proxy_step_deg)))
        if k_count >= self.params.n_headings:
            hs = np.arange(n) * (2.0 * math.pi / n)
            return np.concatenate([hs, np.arange(4) * (0.5 * math.pi)])
        centre = (k_lo + 0.5 * (k_count - 1)) * step
        hs = centre + (np.arange(n) - 0.5 * (n - 1)) * (span / n)
        lo = centre - 0.5 * (k_count - 1) * step
        first = math.ceil(lo / (0.5 * math.pi) - 1e-12)
        axes = np.arange(first, first + 5) * (0.5 * math.pi)
        axes = axes[axes <= lo + (k_count - 1) * step + 1e-12]
        if not self.params.proxy_axes:
            return hs
        return np.concatenate([hs, axes])

    def proxy_scores(
        self, context: Context, heading: float | None = None, window_deg: float | None = None
    ) -> np.ndarray:
        """The candidate stage's score of every stored row (normalised; forgotten rows -inf)."""
        return self._proxy_scores(self._prepare(context), *self._window(heading, window_deg))

    def _proxy_scores(self, prepared, k_lo: int, k_count: int) -> np.ndarray:
        ot, ox, oy, _, _, s_obs = prepared
        p = self.params
        hs = self._proxy_headings(k_lo, k_count)
        present = np.unique(ot)
        tmap = np.full(N_CUE_TYPES, -1, np.int64)
        tmap[present] = np.arange(present.shape[0])
        n_grid = max(1, int(math.ceil(math.degrees(k_count * 2 * math.pi / p.n_headings)
                                      / p.proxy_step_deg)))  # fmt: skip
        sweep = math.pi / (p.n_headings) * k_count / n_grid if p.proxy_sweep else 0.0
        g = _proxy_fields(
            ot, ox, oy, np.cos(hs), np.sin(hs), abs(float(sweep)), p.alpha, p.proxy_resolution,
            p.proxy_extent, tmap, present.shape[0], N_CUE_TYPES,
        )  # fmt: skip
        acc = np.zeros((len(self._ids), hs.shape[0]), np.float32)
        cells, types, owner, n_sorted = self._sorted_proxy()
        _proxy_gather(g, cells, types, owner, acc)
        q = self._proxy
        tail = slice(n_sorted, q["cell"].size)
        _proxy_gather(g, q["cell"].view[tail], q["types"].view[tail], q["owner"].view[tail], acc)
        raw = _row_best(acc)
        norms = self._norms(s_obs)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.where(norms > 0, raw / norms, 0.0)
        out[~self._row["alive"].view] = -np.inf
        return out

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
        proxy = self._proxy_scores(prepared, k_lo, k_count)
        n = min(max(self.params.n_candidates, k), len(self))
        part = np.argpartition(-proxy, n - 1)[:n]
        rows = part[np.argsort(-proxy[part], kind="stable")]
        # (the rotation-invariant bound rarely skips a candidate: not worth its cost here)
        scores, head, evaluated = self._score_rows(prepared, rows, False, k_lo, k_count)
        self.last_evaluated = int(evaluated)
        return self._ranked(rows, scores, head, k)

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
