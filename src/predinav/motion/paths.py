"""Dense motion paths in a block world, and the follower that turns them into arrow-key commands.

An animal's path (RatInABox's model, or a real rat's) knows nothing of our agent's disc or of the
blocks that the scaling puts in its way. So a path is first made *free*: every point is moved to
the nearest place where the agent's disc (plus a small margin) overlaps no block, and the path is
resampled by arc length at the agent's speed. ``PathFollower`` then plays it as a person with
arrow keys would (the paper's "manual control"): turn in place toward the next point when the
heading is off by more than a tolerance, else move forward; where the straight way to the next
point is blocked it plans a detour around the blocks on a fine occupancy grid. The agent's own
collision rules (``sim.Agent``) still apply to every command.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from predinav.errors import PredinavError
from predinav.sim.agent import Command, Pose, wrap_angle
from predinav.sim.world import World


class MotionError(PredinavError, ValueError):
    """A motion source or path cannot be used in this world."""


@dataclass(frozen=True)
class FollowerParams:
    """How a dense path is played with the agent's commands."""

    heading_tolerance_deg: float = 3.0
    """Turn in place only when the next point's bearing is off by more than this; a person with
    arrow keys does not correct every degree, and each turn is a step of its own."""
    lookahead: float = 0.15
    """Steer toward the first path point at least this far away (BU; pure pursuit): three steps
    at the agent's 0.05 BU per step, so that small wiggles of the path cost no turns."""
    smoothing_s: float = 0.2
    """Gaussian smoothing (s, standard deviation) of an animal's positions before they are
    resampled: video tracking jitters by millimetres, which at 20 BU per metre would be turns of
    tens of degrees between 0.05 BU steps; a rat's body does not move like that."""
    margin: float = 0.02
    """Clearance (BU) kept beyond the agent's radius when a path is made free."""
    grid_resolution: float = 0.05
    """Cell size (BU) of the occupancy grid used to free paths and to plan detours."""

    def __post_init__(self) -> None:
        for name in ("heading_tolerance_deg", "lookahead", "margin", "grid_resolution"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise MotionError(f"FollowerParams.{name} must be a positive number, got {v!r}")
        if not (math.isfinite(self.smoothing_s) and self.smoothing_s >= 0):
            raise MotionError("FollowerParams.smoothing_s must be a finite number >= 0")


class FreeSpace:
    """Where the agent's disc fits: an occupancy grid of the world at ``resolution`` BU, with
    each cell's distance to the nearest block (or the world's edge)."""

    def __init__(self, world: World, radius: float, margin: float, resolution: float) -> None:
        from scipy import ndimage

        self.world = world
        self.radius = float(radius)
        self.margin = float(margin)
        self.clearance = self.radius + self.margin
        self.res = float(resolution)
        k = int(round(1.0 / self.res))
        if abs(k * self.res - 1.0) > 1e-9:
            raise MotionError(f"grid_resolution must divide 1 BU, got {resolution!r}")
        blocked = np.kron(world.grid != 0, np.ones((k, k), bool))  # (H*k, W*k), row 0 south
        padded = np.pad(blocked, 1, constant_values=True)  # outside the grid is not free
        dist = ndimage.distance_transform_edt(~padded)[1:-1, 1:-1] * self.res
        # distance from a cell centre to the nearest blocked cell's edge, not its centre
        self.distance = dist - 0.5 * self.res
        self.free = self.distance >= self.clearance  # (H*k, W*k)
        if not np.any(self.free):
            raise MotionError("no place in this world is wide enough for the agent")
        _, idx = ndimage.distance_transform_edt(~self.free, return_indices=True)
        self._nearest = idx  # (2, H*k, W*k): the nearest free cell of each cell

    def cell(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grid (row, col) of points (N, 2), clipped into the grid."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        rows = np.clip((xy[:, 1] / self.res).astype(int), 0, self.free.shape[0] - 1)
        cols = np.clip((xy[:, 0] / self.res).astype(int), 0, self.free.shape[1] - 1)
        return rows, cols

    def centre(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return np.stack([(cols + 0.5) * self.res, (rows + 0.5) * self.res], axis=-1)

    def project(self, xy: np.ndarray) -> np.ndarray:
        """Points (N, 2) moved to the nearest free cell centre where they are not free."""
        xy = np.asarray(xy, float).reshape(-1, 2).copy()
        rows, cols = self.cell(xy)
        bad = ~self.free[rows, cols]
        if np.any(bad):
            nr = self._nearest[0][rows[bad], cols[bad]]
            nc = self._nearest[1][rows[bad], cols[bad]]
            xy[bad] = self.centre(nr, nc)
        return xy

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the agent's disc can slide from a to b (exact test on the world)."""
        return self.world.segment_is_free(
            float(a[0]),
            float(a[1]),
            float(b[0]),
            float(b[1]),
            self.clearance - 1e-9,
            step=min(0.02, self.res),
        )[0]

    def plan(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """A detour (K, 2) from ``start`` to ``goal`` through free cells (8-connected A*,
        shortcut where straight segments are free), or None when none exists."""
        (sr,), (sc,) = self.cell(self.project(start))
        (gr,), (gc,) = self.cell(self.project(goal))
        h, w = self.free.shape
        moves = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
        best = {(sr, sc): 0.0}
        prev: dict[tuple[int, int], tuple[int, int]] = {}
        heap = [(math.hypot(gr - sr, gc - sc), 0.0, (sr, sc))]
        done = set()
        while heap:
            _, g, node = heapq.heappop(heap)
            if node in done:
                continue
            if node == (gr, gc):
                break
            done.add(node)
            r, c = node
            for dr, dc in moves:
                nr, nc = r + dr, c + dc
                if not (0 <= nr < h and 0 <= nc < w) or not self.free[nr, nc]:
                    continue
                ng = g + math.hypot(dr, dc)
                if ng < best.get((nr, nc), math.inf):
                    best[(nr, nc)] = ng
                    prev[(nr, nc)] = node
                    heapq.heappush(heap, (ng + math.hypot(gr - nr, gc - nc), ng, (nr, nc)))
        if (gr, gc) not in best:
            return None
        cells = [(gr, gc)]
        while cells[-1] != (sr, sc):
            cells.append(prev[cells[-1]])
        cells.reverse()
        pts = self.centre(np.array([p[0] for p in cells]), np.array([p[1] for p in cells]))
        pts[-1] = goal
        # keep only the corners that straight free segments cannot skip
        out = [np.asarray(start, float)]
        i = 0
        while i < len(pts) - 1:
            j = len(pts) - 1
            while j > i + 1 and not self.segment_free(out[-1], pts[j]):
                j -= 1
            out.append(pts[j])
            i = j
        return np.array(out[1:])


def resample(xy: np.ndarray, spacing: float) -> np.ndarray:
    """Points (N, 2) of a polyline resampled at equal arc length ``spacing`` (first point kept;
    pauses, i.e. repeated points, vanish)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    if xy.shape[0] < 2:
        return xy.copy()
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return xy[:1].copy()
    t = np.arange(0.0, s[-1], spacing)
    keep = np.concatenate([[True], seg > 0])  # np.interp needs increasing abscissae
    return np.stack([np.interp(t, s[keep], xy[keep, 0]), np.interp(t, s[keep], xy[keep, 1])], 1)


def free_path(space: FreeSpace, xy: np.ndarray, spacing: float) -> np.ndarray:
    """A dense path made free (points moved out of blocks) and resampled at ``spacing`` BU."""
    return space.project(resample(space.project(resample(xy, spacing / 2)), spacing))


class PathFollower:
    """Turns a dense free path into the agent's commands, steering by the TRUE pose (as the
    experimenter does in the paper); ``next_command`` returns None at the end of the path."""

    def __init__(
        self,
        path: np.ndarray,
        space: FreeSpace,
        speed: float,
        turn_rate: float,
        params: FollowerParams | None = None,
    ) -> None:
        self.path = np.asarray(path, float).reshape(-1, 2)
        self.space = space
        self.speed = float(speed)
        self.turn_rate = float(turn_rate)
        self.params = params or FollowerParams()
        self.index = 0
        self._detour: list[np.ndarray] = []
        self.detours = 0
        """How many detours were planned around blocks."""
        self.skipped = 0
        """How many path points could not be reached and were skipped."""

    @property
    def done(self) -> bool:
        return self.index >= len(self.path) and not self._detour

    def _target(self) -> np.ndarray | None:
        if self._detour:
            return self._detour[0]
        return self.path[self.index] if self.index < len(self.path) else None

    def _advance(self) -> None:
        if self._detour:
            self._detour.pop(0)
        else:
            self.index += 1

    def next_command(self, pose: Pose) -> Command | None:
        """The next command toward the path, or None when the path is done."""
        here = np.array([pose.x, pose.y])
        reach = max(self.params.lookahead, 0.5 * self.speed)
        tol = math.radians(self.params.heading_tolerance_deg)
        for _ in range(len(self.path) + 64):
            target = self._target()
            if target is None:
                return None
            d = target - here
            dist = float(math.hypot(d[0], d[1]))
            if dist <= (0.5 * self.speed if self._detour else reach):
                self._advance()
                continue
            if not self._detour and not self.space.segment_free(here, target):
                detour = self.space.plan(here, target)
                if detour is None or len(detour) == 0:
                    self.skipped += 1
                    self._advance()
                    continue
                self.detours += 1
                self._detour = list(detour[:-1])  # the last point is the target itself
                if self._detour:
                    continue
            err = wrap_angle(math.atan2(d[1], d[0]) - pose.heading)
            if abs(err) > tol:
                return ("turn", float(np.clip(err, -self.turn_rate, self.turn_rate)))
            return ("forward", min(dist, self.speed))
        return None

    def blocked(self) -> None:
        """Tell the follower that its last forward command was stopped by a block: the point is
        given up (a detour to the next one is planned when needed)."""
        self.skipped += 1
        self._advance()
