"""Head direction cells (Sec. 4.2): a uniform set of allocentric rotations of the observed context.

Cell k stands for the rotation phi_k = 2 pi k / N_H. Rotating the egocentric context by phi_k gives
the context C_H that cell k compares with the predictions of the grid cells (Eq. 2). Tracking asks
for a window of cells around the predicted heading; recognition may ask for all of them (Eq. 1).
"""

from __future__ import annotations

import numpy as np

from predinav.context import Context
from predinav.model.params import HeadDirectionParams

TWO_PI = 2.0 * np.pi
_PI = float(np.pi)
_TWO_PI = float(TWO_PI)


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """An angle (rad) wrapped into (-pi, pi]."""
    if isinstance(angle, float):
        # one angle, the model's usual case: Python's float modulo is numpy's (fmod, then the
        # sign of the divisor), so this is the same number without the array round trip
        return _PI - (_PI - float(angle)) % _TWO_PI
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, float), TWO_PI)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


class HeadDirectionCells:
    """The N_H head direction cells and their latest activity (for display)."""

    def __init__(self, params: HeadDirectionParams | None = None) -> None:
        self.params = params or HeadDirectionParams()
        self.angles = np.arange(self.params.n_cells) * (TWO_PI / self.params.n_cells)  # (N_H,)
        self.activity = np.zeros(self.params.n_cells)
        """Activity of each cell (the best grid activity under its rotation), as last computed."""
        self._half_widths: dict[tuple[float, int], int] = {}

    @property
    def resolution(self) -> float:
        """Angle between neighbouring cells (rad)."""
        return TWO_PI / self.params.n_cells

    def cell_of(self, angle: float) -> int:
        """Index of the cell nearest to ``angle``."""
        return int(np.round(np.mod(angle, TWO_PI) / self.resolution)) % self.params.n_cells

    def window(self, centre: float, half_width_deg: float) -> tuple[np.ndarray, np.ndarray]:
        """Cells within ``half_width_deg`` of ``centre``: (indices (K,), angles (K,)).

        The angles are those of the cells, unwrapped around ``centre`` so that a window across
        0 rad stays contiguous.
        """
        k0 = int(np.round(centre / self.resolution))
        key = (half_width_deg, self.params.n_cells)
        half = self._half_widths.get(key)
        if half is None:
            half = int(np.floor(np.deg2rad(half_width_deg) / self.resolution + 1e-9))
            half = self._half_widths[key] = min(half, self.params.n_cells // 2)
        ks = np.arange(k0 - half, k0 + half + 1)
        if ks.size > self.params.n_cells:
            ks = ks[: self.params.n_cells]
        return np.mod(ks, self.params.n_cells), ks * self.resolution

    def rotated(self, context: Context, cell: int) -> Context:
        """The context C_H of cell ``cell``: the observed context rotated by its angle."""
        return context.rotated(float(self.angles[cell]))

    def record(self, indices: np.ndarray, values: np.ndarray) -> None:
        """Store the activity of some cells (the others are set to 0)."""
        self.activity = np.zeros(self.params.n_cells)
        self.activity[np.asarray(indices)] = values
