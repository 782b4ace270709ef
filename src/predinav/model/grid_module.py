"""A grid cell module (Sec. 4.4-4.5, Eq. 2 and 5): a toroidal sheet of cells around a place cell.

Cell (i, j) of an N x N module stands for the movement m_g = R(theta) s (i, j) from the centre
cell, (i, j) being the shortest toric offset, each in [-N//2, N//2]. The centre is the grid cell
associated with the active place cell; the prediction of cell g is the place cell's context
translated by -m_g, compared with the observed context rotated by each head direction (Eq. 5).
The pair (head direction, grid cell) of highest activity is the coarse pose (Eq. 2); the position is
the weighted barycenter of that cell and its eight neighbours (Sec. 5.1), then refined jointly
with the heading (``docs/interpretation.md``, "Grid cells"). Border cells are at toric
Chebyshev distance N//2 (Sec. 4.5).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from predinav.model import kernels
from predinav.model.kernels import GridScorer
from predinav.model.params import GridModuleParams
from predinav.model.place_cell import PlaceCell

ScorerFactory = Callable[[np.ndarray, np.ndarray, float], GridScorer]
"""(stored types (M,), stored xy (M, 2), alpha') -> GridScorer; called once per activation of a
place cell (Sec. 3.3: "predicted contexts are computed only once, when the active place cell
changes") and again only when its context has been updated."""


_SCORER_CACHE = 8


@dataclass(frozen=True)
class ModuleMatch:
    """The result of localising the observed context in one module around one place cell."""

    place_cell: int
    heading: float
    """Refined heading (rad, allocentric, unwrapped near the searched window)."""
    position: np.ndarray
    """Refined position (2,) in the place cell's frame (BU)."""
    score: float
    """Eq. 5 activity at the refined pose (sum of f2 over matched pairs)."""
    quality: float
    """score / number of observed cues: roughly the fraction of the observed cues matched."""
    coarse_heading: float
    """Angle of the most active head direction cell (Eq. 2)."""
    coarse_cell: tuple[int, int]
    """Toric offset of the most active grid cell (Eq. 2)."""
    barycenter: np.ndarray
    """Weighted barycenter of the most active cell and its eight neighbours (Sec. 5.1)."""
    heading_indices: np.ndarray
    """Indices of the head direction cells searched, and their activities (best over cells)."""
    heading_activity: np.ndarray


class GridModule:
    """One module; ``load`` makes a place cell its centre, ``localise`` runs Eq. 2 around it."""

    def __init__(
        self, params: GridModuleParams | None = None, scorer_factory: ScorerFactory | None = None
    ) -> None:
        self.params = params or GridModuleParams()
        p = self.params
        if scorer_factory is None:
            kind, pairing, resolution = p.kernel, p.pairing, p.field_resolution

            def scorer_factory(types: np.ndarray, xy: np.ndarray, alpha: float) -> GridScorer:
                return kernels.make_grid_scorer(kind, types, xy, alpha, pairing, resolution)

        self._factory = scorer_factory
        th = np.deg2rad(p.orientation_deg)
        self._basis = p.spacing * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        inv = np.linalg.inv(self._basis)
        self._inv = (float(inv[0, 0]), float(inv[0, 1]), float(inv[1, 0]), float(inv[1, 1]))
        """The inverse basis: a fast nearest_cell away from rounding ties (solve decides those)."""
        self._stencils: dict[int, np.ndarray] = {}
        self._refine_grids: dict[tuple[float, float, float, float], tuple[np.ndarray, ...]] = {}
        ii, jj = np.meshgrid(np.arange(p.size) - p.half, np.arange(p.size) - p.half, indexing="ij")
        self.cells = np.stack([ii.ravel(), jj.ravel()], axis=1)  # (N*N, 2) toric offsets, row-major
        self.offsets = self.cells_to_offsets(self.cells)  # (N*N, 2) m_g in BU
        self.place_cell: PlaceCell | None = None
        self._scorers: OrderedDict[tuple[int, int], GridScorer] = OrderedDict()
        """Scorers of recently active place cells, by (id, context version): the active cell,
        its neighbours and recognition candidates are scored without rebuilding them."""
        self.activity = np.zeros((p.size, p.size))
        """Activity of every cell at the last estimated heading (display; filled on request)."""

    # geometry -----------------------------------------------------------------------------------
    def cells_to_offsets(self, cells: np.ndarray) -> np.ndarray:
        """Movements m_g (BU) of (possibly unwrapped) cell offsets (K, 2)."""
        return np.asarray(cells, float) @ self._basis.T

    def wrap(self, cells: np.ndarray) -> np.ndarray:
        """Cell offsets wrapped onto the torus, each coordinate in [-N//2, N//2]."""
        n, h = self.params.size, self.params.half
        return np.mod(np.asarray(cells, int) + h, n) - h

    def nearest_cell(self, position: np.ndarray) -> np.ndarray:
        """The (unwrapped) lattice cell nearest to a position in the place cell's frame."""
        pos = np.asarray(position, float)
        if pos.shape == (2,):
            x, y = float(pos[0]), float(pos[1])
            i00, i01, i10, i11 = self._inv
            u, v = i00 * x + i01 * y, i10 * x + i11 * y
            # the inverse and the LU solve differ by a few ulp at most: they round alike unless
            # a coordinate is next to a half-integer, huge or not finite (the solve settles those)
            if (
                abs(u) < _FAST_LIMIT
                and abs(v) < _FAST_LIMIT
                and abs(u % 1.0 - 0.5) > _TIE_MARGIN
                and abs(v % 1.0 - 0.5) > _TIE_MARGIN
            ):
                return np.array([round(u), round(v)])
        return np.round(np.linalg.solve(self._basis, pos)).astype(int)

    def cell_of(self, position: np.ndarray) -> tuple[int, int]:
        """The toric offset of the grid cell that a position falls in."""
        c = self.wrap(self.nearest_cell(position))
        return int(c[0]), int(c[1])

    def toric_distance(self, cell: tuple[int, int] | np.ndarray) -> int:
        """Toric Chebyshev distance of a cell from the centre."""
        return int(np.max(np.abs(self.wrap(np.asarray(cell)))))

    def is_border(self, position: np.ndarray) -> bool:
        """Whether a position falls in a border cell (Sec. 4.5): toric Chebyshev distance N//2,
        or beyond it when the unwrapped position has left the module."""
        c = self.nearest_cell(position)
        return max(abs(int(c[0])), abs(int(c[1]))) >= self.params.half

    # the active place cell ----------------------------------------------------------------------
    def load(self, place_cell: PlaceCell) -> None:
        """Make ``place_cell`` the centre of the module (Sec. 3.3, 4.7)."""
        self.place_cell = place_cell
        self._ensure_scorer()

    def _ensure_scorer(self, place_cell: PlaceCell | None = None) -> GridScorer:
        """The scorer of ``place_cell``'s context (default: the loaded place cell)."""
        pc = self.place_cell if place_cell is None else place_cell
        if pc is None:
            raise RuntimeError("GridModule.localise called before any place cell was loaded")
        key = (pc.id, pc.version)
        scorer = self._scorers.get(key)
        if scorer is None:
            scorer = self._factory(pc.types, pc.xy, self.params.alpha_prime)
            self._scorers[key] = scorer
            while len(self._scorers) > _SCORER_CACHE:
                self._scorers.popitem(last=False)
        else:
            self._scorers.move_to_end(key)
        return scorer

    def forget(self, place_cell_id: int) -> None:
        """Drop the cached scorers of a place cell that will not be matched again (a view
        matched once), so that it does not push out those of the place cells tracked."""
        for key in [k for k in self._scorers if k[0] == place_cell_id]:
            del self._scorers[key]

    def score(
        self,
        obs_types: np.ndarray,
        obs_xy: np.ndarray,
        headings: np.ndarray,
        offsets: np.ndarray,
        place_cell: PlaceCell | None = None,
    ) -> np.ndarray:
        """Eq. 5 activities (H, G) against ``place_cell`` (default: the loaded place cell)."""
        return self._ensure_scorer(place_cell)(obs_types, obs_xy, headings, offsets)

    # Eq. 2 ---------------------------------------------------------------------------------------
    def localise(
        self,
        obs_types: np.ndarray,
        obs_xy: np.ndarray,
        headings: np.ndarray,
        heading_indices: np.ndarray,
        predicted_position: np.ndarray,
        radius: int | None,
        place_cell: PlaceCell | None = None,
        predicted_heading: float | None = None,
    ) -> ModuleMatch | None:
        """The best (head direction, grid cell) pair, its barycenter and the refined pose.

        ``headings`` (H,) are the head direction cells searched (their ``heading_indices``);
        only grid cells within toric Chebyshev distance ``radius`` of the cell of
        ``predicted_position`` compete (``None``: the whole module). ``place_cell`` is the context
        matched against (default: the loaded place cell): matching a neighbour or a recognition
        candidate leaves the module's own state as it is. ``predicted_heading`` (rad): the centre
        of ``GridModuleParams.heading_weight``'s prior (None: no heading prior). Returns None
        when nothing matches (every activity is zero).
        """
        p = self.params
        pc = self.place_cell if place_cell is None else place_cell
        n_obs = int(np.asarray(obs_types).shape[0])
        if n_obs == 0:
            return None
        centre_cell = self.nearest_cell(predicted_position)
        if radius is None or 2 * radius + 1 >= p.size:
            # the whole torus: every cell once, at its shortest toric offset (recognition)
            window = self.cells
        else:
            # tracking: the cells around the predicted one on the unrolled torus. Wrapping them
            # (a cell past the border is the opposite border cell) would let the 3.3 BU period
            # of the torus alias with the 1 BU period of block walls and make the estimate jump
            # across the module; the border event re-centres the module before that matters.
            window = centre_cell + self._stencil(radius)
        score = self._ensure_scorer(pc)  # the same place cell throughout: fetched once
        window_offsets = self.cells_to_offsets(window)
        act = score(obs_types, obs_xy, headings, window_offsets)  # (H, W)
        prior = self._prior(window_offsets, predicted_position, n_obs)  # (W,)
        h_prior = self._heading_prior(headings, predicted_heading, n_obs)  # (H, 1) or 0
        h_best, w_best = np.unravel_index(int(np.argmax(act - prior - h_prior)), act.shape)
        if act[h_best, w_best] <= 0.0:
            return None
        best_cell = window[w_best]
        heading = float(headings[h_best])
        # 3 x 3 weighted barycenter (Sec. 5.1), around the best cell, unwrapped
        nb_offsets = self.cells_to_offsets(best_cell + self._stencil(1))
        nb_act = np.maximum(score(obs_types, obs_xy, np.array([heading]), nb_offsets)[0], 0.0)
        barycenter = (nb_act @ nb_offsets) / nb_act.sum()
        best_heading, best_position = heading, barycenter
        best_score = float(
            score(obs_types, obs_xy, np.array([heading]), barycenter[None])[0, 0]
        )
        best_value = best_score - float(
            self._prior(barycenter[None], predicted_position, n_obs)[0]
        ) - float(np.sum(self._heading_prior(np.array([heading]), predicted_heading, n_obs)))
        if p.refinement:
            for level in p.refine_levels:
                d_heading, d_position = self._refine_grid(level)
                hs = best_heading + d_heading
                offs = best_position + d_position
                a = score(obs_types, obs_xy, hs, offs)
                value = a - self._prior(offs, predicted_position, n_obs)
                value = value - self._heading_prior(hs, predicted_heading, n_obs)
                hk, gk = np.unravel_index(int(np.argmax(value)), a.shape)
                if value[hk, gk] > best_value:
                    best_score, best_value = float(a[hk, gk]), float(value[hk, gk])
                    best_heading, best_position = float(hs[hk]), offs[gk].copy()
        if p.least_squares and pc is not None:
            best_heading, best_position = self._least_squares(
                pc, obs_types, obs_xy, best_heading, best_position
            )
            best_score = float(
                score(obs_types, obs_xy, np.array([best_heading]), best_position[None])[0, 0]
            )
        wrapped = self.wrap(best_cell)
        best_cell_t = (int(wrapped[0]), int(wrapped[1]))
        return ModuleMatch(
            place_cell=pc.id if pc is not None else -1,
            heading=best_heading,
            position=np.asarray(best_position, float),
            score=best_score,
            quality=best_score / n_obs,
            coarse_heading=heading,
            coarse_cell=best_cell_t,
            barycenter=np.asarray(barycenter, float),
            heading_indices=np.asarray(heading_indices),
            heading_activity=act.max(axis=1),
        )

    def _prior(self, offsets: np.ndarray, predicted: np.ndarray, n_obs: int) -> np.ndarray:
        """Activity lost by grid cells away from the predicted position (see
        ``GridModuleParams.prediction_weight``): (G,), zeros without a prediction weight."""
        w = self.params.prediction_weight
        if w == 0.0:
            return np.zeros(np.shape(offsets)[0])
        d = (np.asarray(offsets, float) - np.asarray(predicted, float).reshape(1, 2))
        return w * n_obs * np.sum(d * d, axis=1) / self.params.spacing**2

    def _heading_prior(
        self, headings: np.ndarray, predicted: float | None, n_obs: int
    ) -> np.ndarray | float:
        """Activity lost by head direction cells away from the predicted heading (see
        ``GridModuleParams.heading_weight``): (H, 1), or 0.0 without a weight or a prediction."""
        w = self.params.heading_weight
        if w == 0.0 or predicted is None:
            return 0.0
        d = np.degrees(np.angle(np.exp(1j * (np.asarray(headings, float) - predicted))))
        return (w * n_obs * d * d).reshape(-1, 1)

    def _stencil(self, radius: int) -> np.ndarray:
        """Cell offsets (K, 2) of the (2 radius + 1)^2 square around a cell, row-major (cached:
        the tracking window and the 3 x 3 barycenter use the same ones every step)."""
        stencil = self._stencils.get(radius)
        if stencil is None:
            d = np.arange(-radius, radius + 1)
            di, dj = np.meshgrid(d, d, indexing="ij")
            stencil = np.stack([di.ravel(), dj.ravel()], axis=1)
            stencil.flags.writeable = False
            self._stencils[radius] = stencil
        return stencil

    def _refine_grid(
        self, level: tuple[float, float, float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Heading steps (rad) and position steps (K, 2) of one refinement level (cached)."""
        grid = self._refine_grids.get(level)
        if grid is None:
            h_span, h_step, x_span, x_step = level
            d_heading = np.deg2rad(_symmetric_steps(h_span, h_step))
            xs = _symmetric_steps(x_span, x_step)
            gx, gy = np.meshgrid(xs, xs, indexing="ij")
            d_position = np.stack([gx.ravel(), gy.ravel()], axis=1)
            d_heading.flags.writeable = False
            d_position.flags.writeable = False
            grid = self._refine_grids[level] = (d_heading, d_position)
        return grid

    def _least_squares(
        self,
        pc: PlaceCell,
        obs_types: np.ndarray,
        obs_xy: np.ndarray,
        heading: float,
        position: np.ndarray,
    ) -> tuple[float, np.ndarray]:
        """Weighted rigid alignment of the matched pairs (each observed cue with its nearest
        stored cue of the same type within alpha', weight f2), a few Gauss-Newton-free
        Procrustes iterations from the refined pose."""
        stored_t, stored = pc.types, pc.xy
        ap = self.params.alpha_prime
        obs_types = np.asarray(obs_types)
        for _ in range(self.params.least_squares_iterations):
            c, s = np.cos(heading), np.sin(heading)
            q = obs_xy @ np.array([[c, -s], [s, c]]).T + position  # (N, 2) in the cell's frame
            d2 = np.sum((q[:, None, :] - stored[None, :, :]) ** 2, axis=-1)  # (N, M)
            d2 = np.where(obs_types[:, None] == stored_t[None, :], d2, np.inf)
            j = np.argmin(d2, axis=1)
            d = np.sqrt(d2[np.arange(q.shape[0]), j])
            w = np.maximum(0.0, 1.0 - d / ap)
            if np.count_nonzero(w) < 3:
                break
            src, dst = obs_xy, stored[j]
            ws = w.sum()
            mu_s = (w @ src) / ws
            mu_d = (w @ dst) / ws
            a = src - mu_s
            b = dst - mu_d
            sxx = np.sum(w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
            sxy = np.sum(w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
            new_heading = float(np.arctan2(sxy, sxx))
            # keep the heading near the searched one (the same branch of the angle)
            new_heading = heading + float(np.angle(np.exp(1j * (new_heading - heading))))
            c, s = np.cos(new_heading), np.sin(new_heading)
            new_position = mu_d - np.array([[c, -s], [s, c]]) @ mu_s
            done = abs(new_heading - heading) < 1e-6 and np.hypot(*(new_position - position)) < 1e-5
            heading, position = new_heading, new_position
            if done:
                break
        return heading, position

    def full_activity(
        self, obs_types: np.ndarray, obs_xy: np.ndarray, heading: float
    ) -> np.ndarray:
        """Activity of all N x N cells at one heading (N, N): the module as Fig. 9 and 14 draw it,
        row i = first lattice axis offset i - N//2."""
        act = self.score(obs_types, obs_xy, np.array([heading]), self.offsets)[0]
        self.activity = act.reshape(self.params.size, self.params.size)
        return self.activity


_TIE_MARGIN = 1e-9
"""How close to a half-integer a lattice coordinate may come before nearest_cell solves."""
_FAST_LIMIT = 1e4
"""Lattice coordinates up to which a few ulp stay far below the tie margin (then it solves)."""


def _symmetric_steps(span: float, step: float) -> np.ndarray:
    """0, +-step, +-2 step, ... up to +-span."""
    k = int(np.floor(span / step + 1e-9))
    return np.arange(-k, k + 1) * step
