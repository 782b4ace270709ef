"""The two similarity kernels of the model, as plain references that read like the paper.

- Eq. 4 (place cells): P = sum over pairs (e_i in C_H, e_j in C_P) of id(e_i, e_j) * f1(d),
  with id = +1 for the same type and -1 otherwise, f1(x) = max(0, 1 - x / alpha).
- Eq. 5 (grid cells), evaluated for every head direction H and grid cell g as in Eq. 2:
  G[H, g] = sum over same-type pairs of f2(|R(phi_H) p_i - (c_j - m_g)|),
  f2(x) = max(0, 1 - x / alpha').
  The prediction of grid cell g is the place cell's context translated by -m_g (Sec. 4.4).
  Eq. 5 as printed sums over all pairs; grid cells "only compute similarity", so we read it as
  summing pairs of the same type (a cue of one colour does not confirm a cue of another).

These functions are the specification. The model reaches them through the scorer classes below,
so that a fast implementation (issue 5) can sit behind the same seam and be tested against them.
Shapes: observed cues (N,), (N, 2); stored cues (M,), (M, 2); headings (H,); offsets (G, 2).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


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
) -> np.ndarray:
    """Eq. 5 for every (head direction, grid cell) pair of Eq. 2: shape (H, G)."""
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
            out[h] += np.sum(f2(dist, alpha_prime), axis=(1, 2))
    return out


class GridScorer(Protocol):
    """Scores observed cues against one place cell's stored context (Eq. 5 over Eq. 2's pairs)."""

    def __call__(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        """Activities (H, G) for the given head directions and grid-cell offsets."""
        ...


class ReferenceGridScorer:
    """The plain Eq. 5 evaluation behind the GridScorer seam."""

    def __init__(self, pc_types: np.ndarray, pc_xy: np.ndarray, alpha_prime: float) -> None:
        self.pc_types = np.asarray(pc_types)
        self.pc_xy = np.asarray(pc_xy, float)
        self.alpha_prime = float(alpha_prime)

    def __call__(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, headings: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        return grid_activity_reference(
            obs_types, obs_xy, self.pc_types, self.pc_xy, headings, offsets, self.alpha_prime
        )
