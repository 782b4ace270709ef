"""The two similarity kernels of the model, as plain references that read like the paper.

- Eq. 4 (place cells): P = sum over pairs (e_i in C_H, e_j in C_P) of id(e_i, e_j) * f1(d),
  with id = +1 for the same type and -1 otherwise, f1(x) = max(0, 1 - x / alpha).
- Eq. 5 (grid cells), evaluated for every head direction H and grid cell g as in Eq. 2:
  G[H, g] = sum over same-type pairs of f2(|R(phi_H) p_i - (c_j - m_g)|),
  f2(x) = max(0, 1 - x / alpha').
  The prediction of grid cell g is the place cell's context translated by -m_g (Sec. 4.4).
  Eq. 5 as printed sums over all pairs; grid cells "only compute similarity", so we read it as
  summing pairs of the same type (a cue of one colour does not confirm a cue of another).
- Eq. 5 with nearest pairing (``pairing="nearest"``, an extension for dense range data):
  each observed cue counts once, with its nearest stored cue of the same type,
  G[H, g] = sum_i max_j f2(|R(phi_H) p_i - (c_j - m_g)|). With cues sampled along every wall
  (a laser scan), the sum over pairs grows with the density of the stored samples, which is
  highest where the place cell was recorded: it would pull every estimate back towards there.

These functions are the specification. The model reaches them through the scorer classes below,
so that a fast implementation can sit behind the same seam and be tested against them.
Shapes: observed cues (N,), (N, 2); stored cues (M,), (M, 2); headings (H,); offsets (G, 2).
"""

from __future__ import annotations

import itertools
from typing import Protocol

import numpy as np

from predinav.model.params import Pairing


def f1(distance: np.ndarray, alpha: float) -> np.ndarray:
    """The decreasing function of Eq. 4: max(0, 1 - d / alpha)."""
    return np.maximum(0.0, 1.0 - distance / alpha)


def f2(distance: np.ndarray, alpha_prime: float) -> np.ndarray:
    """The decreasing function of Eq. 5: max(0, 1 - d / alpha')."""
    return np.maximum(0.0, 1.0 - distance / alpha_prime)


def rotate_points(xy: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """Points (N, 2) rotated by each heading: (H, N, 2). The head direction cells of Sec. 4.2."""
    c = np.cos(headings)[:, None]
    s = np.sin(headings)[:, None]
    x = xy[None, :, 0]
    y = xy[None, :, 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def place_cell_activity_reference(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    alpha: float,
) -> np.ndarray:
    """Eq. 4 before its max, for each rotation of the observed context: shape (H,)."""
    rotated = rotate_points(np.asarray(obs_xy, float), np.asarray(headings, float))  # (H, N, 2)
    diff = rotated[:, :, None, :] - np.asarray(pc_xy, float)[None, None, :, :]  # (H, N, M, 2)
    dist = np.sqrt(np.sum(diff * diff, axis=-1))  # (H, N, M)
    ident = np.where(obs_types[:, None] == pc_types[None, :], 1.0, -1.0)  # (N, M)
    return np.sum(ident[None] * f1(dist, alpha), axis=(1, 2))


def grid_activity_reference(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    offsets: np.ndarray,
    alpha_prime: float,
    pairing: Pairing = "sum",
) -> np.ndarray:
    """Eq. 5 for every (head direction, grid cell) pair of Eq. 2: shape (H, G).

    ``pairing="nearest"``: each observed cue with its nearest stored cue only (module docstring).
    """
    _check_pairing(pairing)
    headings = np.asarray(headings, float)
    offsets = np.asarray(offsets, float).reshape(-1, 2)
    out = np.zeros((headings.shape[0], offsets.shape[0]))
    rotated = rotate_points(np.asarray(obs_xy, float), headings)  # (H, N, 2)
    for cue_type in np.intersect1d(obs_types, pc_types):
        seen = rotated[:, obs_types == cue_type, :]  # (H, n, 2)
        stored = np.asarray(pc_xy, float)[pc_types == cue_type]  # (m, 2)
        for h in range(headings.shape[0]):
            # the observed cue as seen from grid cell g versus the stored cue: R p_i + m_g - c_j
            diff = seen[h][None, :, None, :] + offsets[:, None, None, :] - stored[None, None]
            dist = np.sqrt(np.sum(diff * diff, axis=-1))  # (G, n, m)
            if pairing == "nearest":
                out[h] += np.sum(np.max(f2(dist, alpha_prime), axis=2), axis=1)
            else:
                out[h] += np.sum(f2(dist, alpha_prime), axis=(1, 2))
    return out


def _check_pairing(pairing: str) -> None:
    if pairing not in ("sum", "nearest"):
        from predinav.model.params import ParameterError

        raise ParameterError(f"unknown Eq. 5 pairing {pairing!r}: use 'sum' or 'nearest'")


class GridScorer(Protocol):
    """Scores observed cues against one place cell's stored context (Eq. 5 over Eq. 2's pairs)."""

    def __call__(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        """Activities (H, G) for the given head directions and grid-cell offsets."""
        ...


class ReferenceGridScorer:
    """The plain Eq. 5 evaluation behind the GridScorer seam."""

    def __init__(
        self, pc_types: np.ndarray, pc_xy: np.ndarray, alpha_prime: float, pairing: Pairing = "sum"
    ) -> None:
        _check_pairing(pairing)
        self.pc_types = np.asarray(pc_types)
        self.pc_xy = np.asarray(pc_xy, float)
        self.alpha_prime = float(alpha_prime)
        self.pairing = pairing

    def __call__(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        return grid_activity_reference(
            obs_types, obs_xy, self.pc_types, self.pc_xy, headings, offsets, self.alpha_prime,
            self.pairing,
        )


# --------------------------------------------------------------------------------------------
# The implementations the model uses: vectorised NumPy, windowed by the offsets asked for.
# Held equal to the references above by tests/model/test_model_kernels.py.
# --------------------------------------------------------------------------------------------

_CHUNK_ELEMENTS = 2_000_000
"""Largest (headings x observed x stored) block evaluated at once, to bound memory."""


def place_cell_activity_numpy(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    alpha: float,
) -> np.ndarray:
    """Eq. 4 for each rotation of the observed context, (H,): the reference, chunked over headings
    and restricted to pairs within alpha (f1 is zero beyond)."""
    obs_xy = np.asarray(obs_xy, float)
    pc_xy = np.asarray(pc_xy, float)
    headings = np.asarray(headings, float)
    out = np.zeros(headings.shape[0])
    if obs_xy.shape[0] == 0 or pc_xy.shape[0] == 0:
        return out
    ident = np.where(np.asarray(obs_types)[:, None] == np.asarray(pc_types)[None, :], 1.0, -1.0)
    # a pair can only be within alpha under some rotation if | |p| - |c| | < alpha
    r_obs = np.hypot(obs_xy[:, 0], obs_xy[:, 1])
    r_pc = np.hypot(pc_xy[:, 0], pc_xy[:, 1])
    reachable = np.abs(r_obs[:, None] - r_pc[None, :]) < alpha  # (N, M)
    ii, jj = np.nonzero(reachable)
    if ii.size == 0:
        return out
    p = obs_xy[ii]  # (K, 2)
    c = pc_xy[jj]  # (K, 2)
    w = ident[ii, jj]  # (K,)
    step = max(1, _CHUNK_ELEMENTS // max(1, ii.size))
    for start in range(0, headings.shape[0], step):
        h = headings[start : start + step]
        cs, sn = np.cos(h)[:, None], np.sin(h)[:, None]  # (h, 1)
        dx = cs * p[None, :, 0] - sn * p[None, :, 1] - c[None, :, 0]  # (h, K)
        dy = sn * p[None, :, 0] + cs * p[None, :, 1] - c[None, :, 1]
        out[start : start + step] = f1(np.sqrt(dx * dx + dy * dy), alpha) @ w
    return out


def self_similarity(types: np.ndarray, xy: np.ndarray, alpha: float) -> float:
    """Eq. 4 of a context against itself (no rotation): the normaliser of place-cell activity."""
    return float(place_cell_activity_numpy(types, xy, types, xy, np.zeros(1), alpha)[0])


def nearest_same_type_reference(
    types: np.ndarray, xy: np.ndarray, stored_types: np.ndarray, stored_xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The merge test of the context update (end of Sec. 4.4): for each cue (N,), the squared
    distance to the nearest stored cue of its type (inf when there is none) and that stored
    cue's index (the first of equals; 0 when there is none)."""
    n = types.shape[0]
    if stored_types.shape[0] == 0:
        return np.full(n, np.inf), np.zeros(n, np.int64)
    d2 = np.sum((xy[:, None, :] - stored_xy[None, :, :]) ** 2, axis=-1)  # (N, M)
    d2 = np.where(types[:, None] == stored_types[None, :], d2, np.inf)
    return d2.min(axis=1), d2.argmin(axis=1)


def distinct_cues_reference(
    types: np.ndarray, xy: np.ndarray, candidates: np.ndarray, room: int, radius2: float
) -> np.ndarray:
    """The candidates (indices, in order) that the context update adds: each unless an earlier
    chosen cue of its type lies within the merge radius (squared ``radius2``), at most ``room``
    of them (one observation's cues too close to each other are added once)."""
    chosen: list[int] = []
    for i in candidates:
        if len(chosen) >= room:
            break
        if chosen:
            prev = np.asarray(chosen)
            close = (types[prev] == types[i]) & (np.sum((xy[prev] - xy[i]) ** 2, axis=1) < radius2)
            if np.any(close):
                continue
        chosen.append(int(i))
    return np.asarray(chosen, np.int64)


def grid_activity_numpy(
    obs_types: np.ndarray,
    obs_xy: np.ndarray,
    pc_types: np.ndarray,
    pc_xy: np.ndarray,
    headings: np.ndarray,
    offsets: np.ndarray,
    alpha_prime: float,
) -> np.ndarray:
    """Eq. 5 for every (head direction, grid cell) pair, (H, G), as the reference computes it, but
    only over the same-type pairs that can be within alpha' of some requested offset (the offsets
    of a tracking window lie within a small disc, so most pairs drop out)."""
    return NumpyGridScorer(pc_types, pc_xy, alpha_prime)(obs_types, obs_xy, headings, offsets)


class NumpyGridScorer:
    """Vectorised, windowed Eq. 5 behind the GridScorer seam; the stored context is grouped by
    type once, when the place cell becomes active (Sec. 3.3: predictions are computed once)."""

    def __init__(
        self, pc_types: np.ndarray, pc_xy: np.ndarray, alpha_prime: float, pairing: Pairing = "sum"
    ) -> None:
        _check_pairing(pairing)
        pc_types = np.asarray(pc_types)
        pc_xy = np.asarray(pc_xy, float).reshape(-1, 2)
        self.alpha_prime = float(alpha_prime)
        self.pairing = pairing
        self.by_type: dict[int, np.ndarray] = {
            int(t): np.ascontiguousarray(pc_xy[pc_types == t]) for t in np.unique(pc_types)
        }

    def __call__(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        headings = np.asarray(headings, float).reshape(-1)
        offsets = np.asarray(offsets, float).reshape(-1, 2)
        obs_types = np.asarray(obs_types)
        obs_xy = np.asarray(obs_xy, float).reshape(-1, 2)
        n_h, n_g = headings.shape[0], offsets.shape[0]
        out = np.zeros(n_h * n_g)
        if n_g == 0 or n_h == 0:
            return out.reshape(n_h, n_g)
        centre = 0.5 * (offsets.min(axis=0) + offsets.max(axis=0))
        reach = float(np.max(np.hypot(*(offsets - centre).T))) + self.alpha_prime
        cs, sn = np.cos(headings), np.sin(headings)
        cols = np.arange(n_g)
        for cue_type, stored in self.by_type.items():
            seen = obs_xy[obs_types == cue_type]  # (n, 2)
            if seen.shape[0] == 0:
                continue
            # the observed cue, rotated, as seen from the window centre, minus the stored cue
            step = max(1, _CHUNK_ELEMENTS // max(1, seen.shape[0] * stored.shape[0]))
            for start in range(0, n_h, step):
                c = cs[start : start + step, None, None]
                s = sn[start : start + step, None, None]
                px = seen[None, :, None, 0]
                py = seen[None, :, None, 1]
                dx = c * px - s * py - stored[None, None, :, 0]  # (h, n, m)
                dy = s * px + c * py - stored[None, None, :, 1]
                ex = dx + centre[0]
                ey = dy + centre[1]
                hh, ii, jj = np.nonzero(ex * ex + ey * ey < reach * reach)
                if hh.size == 0:
                    continue
                kx = dx[hh, ii, jj][:, None] + offsets[None, :, 0]  # (K, G)
                ky = dy[hh, ii, jj][:, None] + offsets[None, :, 1]
                vals = f2(np.sqrt(kx * kx + ky * ky), self.alpha_prime)
                if self.pairing == "nearest":
                    # the best stored partner of each (heading, observed cue), per grid cell
                    best = np.zeros((step * seen.shape[0], n_g))
                    np.maximum.at(best, hh * seen.shape[0] + ii, vals)
                    per_h = best.reshape(step, seen.shape[0], n_g).sum(axis=1)  # (step, G)
                    rows = min(step, n_h - start)
                    out[start * n_g : (start + rows) * n_g] += per_h[:rows].ravel()
                    continue
                index = ((hh + start)[:, None] * n_g + cols[None, :]).ravel()
                out += np.bincount(index, weights=vals.ravel(), minlength=n_h * n_g)
        return out.reshape(n_h, n_g)


_SCORER_KEYS = itertools.count()


def make_grid_scorer(
    kind: str, pc_types: np.ndarray, pc_xy: np.ndarray, alpha_prime: float,
    pairing: Pairing = "sum",
    field_resolution: float | None = None,
) -> GridScorer:
    """The scorer of one place cell's stored context for ``kind`` in 'reference', 'numpy', 'fast'.

    The one factory of grid scorers. 'fast' is ``fast_kernels.FastGridScorer``, imported only
    when asked for (Numba compiles or loads its kernels on import); ``field_resolution`` is the
    raster step of its nearest-pairing fields (None: its default).
    """
    _check_pairing(pairing)
    if kind == "reference":
        return ReferenceGridScorer(pc_types, pc_xy, alpha_prime, pairing)
    if kind == "numpy":
        return NumpyGridScorer(pc_types, pc_xy, alpha_prime, pairing)
    if kind == "fast":
        from predinav.model.fast_kernels import FastGridScorer  # noqa: PLC0415 - compiled on use

        # a key never reused (an id() can be, once a scorer is freed), for the shared field cache
        return FastGridScorer(
            pc_types, pc_xy, alpha_prime, key=("make_grid_scorer", next(_SCORER_KEYS)),
            nearest=pairing == "nearest", nearest_resolution=field_resolution,
        )
    from predinav.model.params import ParameterError

    raise ParameterError(f"unknown grid kernel {kind!r}: use 'reference', 'numpy' or 'fast'")
