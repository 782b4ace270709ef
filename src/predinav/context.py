"""The context of Sec. 4.1: a set of typed cues (e, p) in the agent's egocentric frame.

This is the one type that the simulator, real sensors and the model share. Positions are Cartesian
in block units (BU) with x forward and y to the left of the agent; rotations are counter-clockwise
in radians. A Context is immutable: every transform returns a new one.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from predinav.errors import ContextError


class CueType(IntEnum):
    """The type e of a cue (Sec. 5.1): block colours, then punctual cues, then raw range hits."""

    GREEN = 0
    RED = 1
    BLUE = 2
    YELLOW = 3
    INNER_CORNER = 4
    """A re-entrant (concave) corner, drawn yellow in the paper's Figure 8."""
    OUTER_CORNER = 5
    """A salient (convex) corner, drawn cyan in Figure 8."""
    COLOUR_CHANGE = 6
    """A change of colour along a continuous surface, drawn magenta in Figure 8."""
    HIT = 7
    """A range hit with no colour, for real scanners (a laser sees no colour)."""


N_CUE_TYPES: int = len(CueType)


def _as_types(types: Iterable[int] | np.ndarray) -> np.ndarray:
    arr = np.asarray(types)
    if arr.ndim != 1:
        raise ContextError(f"cue types must be a 1-D array, got shape {arr.shape}")
    if arr.size:
        if arr.dtype.kind not in "iu":
            if not np.isfinite(arr).all() or np.any(arr != np.round(arr)):
                raise ContextError("cue types must be integers (CueType values)")
        # the range is checked before the cast to int8, which would wrap 263 into a valid type;
        # int8 seen as uint8 puts the negatives above every type, in one pass
        out = arr.view(np.uint8).max() >= N_CUE_TYPES if arr.dtype == np.int8 else (
            arr.min() < 0 or arr.max() >= N_CUE_TYPES
        )
        if out:
            bad = sorted({int(t) for t in arr if t < 0 or t >= N_CUE_TYPES})
            raise ContextError(
                f"unknown cue type(s) {bad}: valid types are 0..{N_CUE_TYPES - 1} "
                f"({', '.join(t.name for t in CueType)})"
            )
    return arr.astype(np.int8)


@dataclass(frozen=True, eq=False)
class Context:
    """Typed cues in the egocentric frame: ``types`` (N,) int8 and ``xy`` (N, 2) float64 in BU.

    Validated when built: shapes must agree, positions must be finite, types must be CueType values.
    """

    types: np.ndarray
    xy: np.ndarray

    def __post_init__(self) -> None:
        types = _as_types(self.types)
        xy = np.asarray(self.xy, dtype=np.float64)
        if xy.size == 0:
            xy = xy.reshape(0, 2)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ContextError(f"cue positions must have shape (N, 2), got {xy.shape}")
        if xy.shape[0] != types.shape[0]:
            raise ContextError(
                f"{types.shape[0]} cue types but {xy.shape[0]} cue positions: they must match"
            )
        if not np.isfinite(xy).all():
            bad = int(np.flatnonzero(~np.all(np.isfinite(xy), axis=1))[0])
            raise ContextError(f"cue {bad} has a non-finite position {xy[bad].tolist()}")
        types = np.ascontiguousarray(types)
        xy = np.ascontiguousarray(xy)
        types.flags.writeable = False
        xy.flags.writeable = False
        object.__setattr__(self, "types", types)
        object.__setattr__(self, "xy", xy)

    # construction -------------------------------------------------------------------------------
    @classmethod
    def empty(cls) -> Context:
        """A context with no cue (nothing seen)."""
        return cls(np.zeros(0, np.int8), np.zeros((0, 2)))

    @classmethod
    def from_polar(
        cls, types: Iterable[int] | np.ndarray, bearing: np.ndarray, distance: np.ndarray
    ) -> Context:
        """Build from bearings (rad, counter-clockwise from straight ahead) and distances (BU)."""
        bearing = np.asarray(bearing, dtype=np.float64)
        distance = np.asarray(distance, dtype=np.float64)
        if bearing.shape != distance.shape or bearing.ndim != 1:
            raise ContextError(
                f"bearing {bearing.shape} and distance {distance.shape} must be equal 1-D shapes"
            )
        xy = np.stack([distance * np.cos(bearing), distance * np.sin(bearing)], axis=1)
        return cls(types, xy)

    @classmethod
    def concatenate(cls, contexts: Iterable[Context]) -> Context:
        """All cues of several contexts, in order."""
        items = list(contexts)
        if not items:
            return cls.empty()
        return cls(
            np.concatenate([c.types for c in items]), np.concatenate([c.xy for c in items])
        )

    # views --------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.types.shape[0])

    @property
    def is_empty(self) -> bool:
        return len(self) == 0

    def polar(self) -> tuple[np.ndarray, np.ndarray]:
        """Bearings (rad in (-pi, pi]) and distances (BU) of the cues."""
        return np.arctan2(self.xy[:, 1], self.xy[:, 0]), np.hypot(self.xy[:, 0], self.xy[:, 1])

    def of_type(self, cue_type: int) -> np.ndarray:
        """Positions (M, 2) of the cues of one type."""
        return self.xy[self.types == int(cue_type)]

    def subset(self, mask_or_index: np.ndarray) -> Context:
        """The cues selected by a boolean mask or an index array."""
        types = np.ascontiguousarray(self.types[mask_or_index])
        xy = np.ascontiguousarray(self.xy[mask_or_index])
        if types.ndim != 1 or xy.shape != (types.shape[0], 2):
            raise ContextError(
                f"a subset needs a 1-D mask or index, got one selecting shape {types.shape}"
            )
        # cues of a valid context are valid: only the read-only flags are left to set
        types.flags.writeable = False
        xy.flags.writeable = False
        sub = object.__new__(Context)
        object.__setattr__(sub, "types", types)
        object.__setattr__(sub, "xy", xy)
        return sub

    # transforms (Sec. 4.1: p + m -> p') ---------------------------------------------------------
    def rotated(self, angle: float) -> Context:
        """Every cue rotated by ``angle`` radians counter-clockwise about the origin (Sec. 4.2)."""
        c, s = np.cos(angle), np.sin(angle)
        rot = np.array([[c, -s], [s, c]])
        return Context(self.types, self.xy @ rot.T)

    def translated(self, offset: np.ndarray | tuple[float, float]) -> Context:
        """Every cue moved by ``offset`` (BU): the movement p + m -> p' of Sec. 4.1."""
        offset = np.asarray(offset, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(offset)):
            raise ContextError(f"translation {offset.tolist()} is not finite")
        return Context(self.types, self.xy + offset)

    def transformed(self, angle: float, offset: np.ndarray | tuple[float, float]) -> Context:
        """Rotate by ``angle`` then translate by ``offset``: ego cues into a frame where the agent
        stands at ``offset`` with heading ``angle``."""
        return self.rotated(angle).translated(offset)

    def __repr__(self) -> str:
        counts = np.bincount(self.types, minlength=N_CUE_TYPES)
        parts = [f"{CueType(i).name}={n}" for i, n in enumerate(counts) if n]
        return f"Context({len(self)} cues: {', '.join(parts) or 'empty'})"
