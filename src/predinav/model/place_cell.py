"""Place cells (Sec. 4.3, Eq. 1 and 4): recorded contexts and their similarity to what is seen.

A place cell stores its context in its own allocentric-aligned frame: the cues observed from a
known pose, rotated by the estimated heading and centred on the place cell's position. All place
cells share the orientation frame kept by the head direction cells (``docs/interpretation.md``,
"Place cells").
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from predinav.context import Context
from predinav.errors import ContextTruncatedWarning
from predinav.model import kernels
from predinav.model.fast_kernels import (
    distinct_cues,
    nearest_same_type,
    place_cell_activity_gathered,
    self_similarity_gathered,
)
from predinav.model.params import PlaceCellParams


class PlaceCell:
    """One place cell: an id, a stored context (types (M,), xy (M, 2) in its frame), and the grid
    cell of each module it is associated with (Sec. 3.3)."""

    def __init__(
        self,
        cell_id: int,
        types: np.ndarray,
        xy: np.ndarray,
        params: PlaceCellParams | None = None,
        grid_cells: tuple[tuple[int, int], ...] = (),
        counts: np.ndarray | None = None,
        heading: float | None = None,
    ) -> None:
        self.id = int(cell_id)
        self.heading = None if heading is None else float(heading)
        """The agent's heading in the place cell's frame when it recorded its context (rad;
        None: not known, a place cell restored from a map that did not keep it)."""
        if self.heading is not None and not math.isfinite(self.heading):
            raise ValueError(f"place cell {self.id}: heading must be finite, got {heading!r}")
        self.params = params or PlaceCellParams()
        self._types = np.asarray(types, np.int8).copy()
        self._xy = np.asarray(xy, float).reshape(-1, 2).copy()
        self.grid_cells = tuple(grid_cells)
        """Toric cell offset (i, j) of the associated grid cell in each module, in the module of
        the place cell it was created from (display only: positions come from edges)."""
        self.version = 0
        """Incremented whenever the stored context changes (scorers are rebuilt then)."""
        self._self_sim: float | None = None
        if self._types.shape[0] > self.params.max_cues:
            warnings.warn(
                f"place cell {self.id}: a context of {self._types.shape[0]} cues is stored as its "
                f"first {self.params.max_cues} (PlaceCellParams.max_cues)",
                ContextTruncatedWarning,
                stacklevel=3,
            )
            self._types = self._types[: self.params.max_cues]
            self._xy = self._xy[: self.params.max_cues]
        self._counts = np.ones(self._types.shape[0])
        """How many observations each stored cue's position averages."""
        if counts is not None:
            counts = np.asarray(counts, float).reshape(-1)[: self._types.shape[0]]
            if counts.shape[0] != self._types.shape[0] or not np.all(counts >= 1):
                raise ValueError(
                    f"place cell {self.id}: {counts.shape[0]} counts (each >= 1) are needed "
                    f"for {self._types.shape[0]} cues"
                )
            self._counts = counts.copy()

    # the stored context -------------------------------------------------------------------------
    @property
    def types(self) -> np.ndarray:
        """Stored cue types (M,), read-only view."""
        view = self._types.view()
        view.flags.writeable = False
        return view

    @property
    def counts(self) -> np.ndarray:
        """How many observations each stored cue's position averages (M,), read-only view."""
        view = self._counts.view()
        view.flags.writeable = False
        return view

    @property
    def xy(self) -> np.ndarray:
        """Stored cue positions (M, 2) in the place cell's frame, read-only view."""
        view = self._xy.view()
        view.flags.writeable = False
        return view

    @property
    def context(self) -> Context:
        """The stored context as a Context (in the place cell's frame)."""
        return Context(self._types, self._xy)

    @property
    def nbytes(self) -> int:
        """Bytes of the stored context's arrays (types, positions, observation counts)."""
        return int(self._types.nbytes + self._xy.nbytes + self._counts.nbytes)

    def __len__(self) -> int:
        return int(self._types.shape[0])

    def copy(self) -> PlaceCell:
        """An independent copy with the same id and context version: what this place cell was
        at this moment, to be matched later although the place cell has learnt since."""
        twin = PlaceCell(
            self.id, self._types, self._xy, self.params, self.grid_cells, self._counts,
            self.heading,
        )  # fmt: skip
        twin.version = self.version
        return twin

    def reanchor(self, rotation: float, offset: np.ndarray) -> None:
        """Move the place cell's frame: every stored cue (and the recorded heading) turned by
        ``rotation`` (rad) about the origin, then shifted by ``offset`` (2,); what was at p in
        the old frame is at R p + offset in the new one. The context's version changes."""
        rot, off = float(rotation), np.asarray(offset, float).reshape(2)
        if not (math.isfinite(rot) and np.all(np.isfinite(off))):
            raise ValueError(f"place cell {self.id}: reanchor needs a finite rotation and offset")
        self._xy = np.array(self.context.transformed(rot, off).xy, dtype=float)
        if self.heading is not None:
            self.heading = math.remainder(self.heading + rot, 2.0 * math.pi)
        self._self_sim = None
        self.version += 1

    @property
    def self_similarity(self) -> float:
        """Eq. 4 of the stored context against itself."""
        if self._self_sim is None:
            self._self_sim = self_similarity_gathered(self._types, self._xy, self.params.alpha)
        return self._self_sim

    # Eq. 4 and Eq. 1 ----------------------------------------------------------------------------
    def activities(
        self,
        context: Context,
        headings: np.ndarray,
        *,
        observed_self_similarity: float | None = None,
    ) -> np.ndarray:
        """P(C_H) for each rotation ``headings`` (rad) of the observed context, in [-1, 1] (H,).

        Eq. 4 normalised by the larger self-similarity (or their geometric mean), then clipped:
        an identical context scores exactly 1. ``observed_self_similarity``: the observed
        context's Eq. 4 against itself (``observed_similarity``), when the caller scores one
        context against many place cells and has it already.
        """
        headings = np.asarray(headings, float).reshape(-1)
        if len(context) == 0 or len(self) == 0:
            return np.zeros(headings.shape[0])
        raw = place_cell_activity_gathered(
            context.types, context.xy, self._types, self._xy, headings, self.params.alpha
        )
        s_obs = (
            self.observed_similarity(context)
            if observed_self_similarity is None
            else observed_self_similarity
        )
        s_pc = self.self_similarity
        if self.params.normalisation == "max_self":
            norm = max(s_obs, s_pc)
        else:
            norm = float(np.sqrt(max(s_obs, 0.0) * max(s_pc, 0.0)))
        if norm <= 0.0:
            # cluttered contexts of mixed types can have a self-similarity <= 0: fall back on the
            # same-type part of it (always >= the number of cues), so the sign stays meaningful
            norm = max(
                _same_type_similarity(context.types, context.xy, self.params.alpha),
                _same_type_similarity(self._types, self._xy, self.params.alpha),
            )
        return np.clip(raw / norm, -1.0, 1.0)

    def observed_similarity(self, context: Context) -> float:
        """Eq. 4 of an observed context against itself, with this place cell's alpha: the same
        for every place cell of one graph, so computed once per context by callers that score
        it against many."""
        return self_similarity_gathered(context.types, context.xy, self.params.alpha)

    def activity(
        self,
        context: Context,
        headings: np.ndarray,
        *,
        observed_self_similarity: float | None = None,
    ) -> tuple[float, float]:
        """Eq. 1: the best activity over the given head directions, and the heading giving it."""
        acts = self.activities(
            context, headings, observed_self_similarity=observed_self_similarity
        )
        if acts.size == 0:
            return 0.0, 0.0
        k = int(np.argmax(acts))
        return float(acts[k]), float(np.asarray(headings, float).reshape(-1)[k])

    # context update (end of Sec. 4.4) ------------------------------------------------------------
    def add_cues(self, types: np.ndarray, xy: np.ndarray) -> int:
        """Add cues already moved into this place cell's frame, except those with a stored cue of
        the same type within the merge radius, up to the size cap. Returns how many were added.

        With ``average_cues``, a cue seen again (the nearest stored cue of its type within the
        merge radius) moves that stored cue to the running mean of its observations.
        """
        types = np.asarray(types, np.int8).reshape(-1)
        xy = np.asarray(xy, float).reshape(-1, 2)
        if types.size == 0:
            return 0
        r2 = self.params.merge_radius**2
        keep = np.ones(types.shape[0], bool)
        changed = False
        if len(self):
            d2, nearest_cue = nearest_same_type(types, xy, self._types, self._xy)
            seen_again = d2 < r2
            keep &= ~seen_again
            if self.params.average_cues and np.any(seen_again):
                rows = np.flatnonzero(seen_again)
                nearest = nearest_cue[rows]
                # one observation per stored cue: the nearest of those matched to it
                order = np.argsort(d2[rows], kind="stable")
                cues, first = np.unique(nearest[order], return_index=True)
                obs = rows[order[first]]
                n = np.minimum(self._counts[cues], self.params.average_cap - 1)
                # new arrays, not the old ones changed: a scorer cached for the last version,
                # which a copy of that version (``copy``) looks up again, may still hold them
                self._xy = self._xy.copy()
                self._xy[cues] += (xy[obs] - self._xy[cues]) / (n + 1.0)[:, None]
                self._counts = self._counts.copy()
                self._counts[cues] = n + 1.0
                changed = True
        # cues of one observation that are too close to each other are added once
        sel = distinct_cues(types, xy, np.flatnonzero(keep), self.params.max_cues - len(self), r2)
        if sel.size:
            self._types = np.concatenate([self._types, types[sel]])
            self._xy = np.concatenate([self._xy, xy[sel]])
            self._counts = np.concatenate([self._counts, np.ones(sel.size)])
            changed = True
        if changed:
            self._self_sim = None
            self.version += 1
        return int(sel.size)

    def new_cues(self, types: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Which cues (already in this place cell's frame) ``add_cues`` would take for new ones:
        no stored cue of the same type within the merge radius (n,) bool."""
        types = np.asarray(types, np.int8).reshape(-1)
        xy = np.asarray(xy, float).reshape(-1, 2)
        if not len(self) or types.size == 0:
            return np.ones(types.shape[0], bool)
        d2, _ = nearest_same_type(types, xy, self._types, self._xy)
        return d2 >= self.params.merge_radius**2

    def __repr__(self) -> str:
        return f"PlaceCell(id={self.id}, cues={len(self)})"


def _same_type_similarity(types: np.ndarray, xy: np.ndarray, alpha: float) -> float:
    """Eq. 4 of a context against itself counting only same-type pairs (all positive)."""
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))  # (M, M)
    same = types[:, None] == types[None, :]
    return float(np.sum(kernels.f1(d, alpha)[same]))
