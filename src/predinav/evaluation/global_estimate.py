"""The global estimate, for display and evaluation only (``docs/interpretation.md``, "The global
estimate").

The model only knows poses in the active place cell's frame. To compare it with ground truth, the
edges of the graph are chained from the first place cell (through the shortest sequence, Sec. 4.8)
and anchored at the true start pose: the first place cell was created where the agent started,
with the head direction cells' heading 0 along the agent's first heading.

When the map corrects itself (``MapRelaxationParams``), the graph holds each place cell's relaxed
pose (x, y, heading) in the first place cell's frame, and those are used instead: the agent's
world pose is the anchored composition of its place cell's pose with its local pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predinav.model.graph import NavigationGraph


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped into (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, float), 2.0 * np.pi)


def anchor(start_pose: np.ndarray, xy: np.ndarray, heading: np.ndarray | float) -> np.ndarray:
    """Poses (..., 3) in the world from positions (..., 2) and headings in the model's frame
    (the first place cell's), given the true start pose (x, y, heading)."""
    x0, y0, h0 = np.asarray(start_pose, float).reshape(3)
    xy = np.asarray(xy, float)
    c, s = np.cos(h0), np.sin(h0)
    wx = x0 + c * xy[..., 0] - s * xy[..., 1]
    wy = y0 + s * xy[..., 0] + c * xy[..., 1]
    return np.stack([wx, wy, wrap_angle(h0 + np.asarray(heading, float))], axis=-1)


def relaxed_cell_positions(graph: NavigationGraph, origin: int = 0) -> dict[int, np.ndarray]:
    """The positions of the place cells connected to ``origin`` (relative to it) that agree best
    with every edge of the graph: linear least squares on p_b - p_a = offset_ab, ``origin`` fixed.

    Without loops this is the chain of edges (what :meth:`GlobalEstimator.cell_positions` gives);
    with loop closures the shortest sequences jump where they switch from one side of a loop to
    the other, whereas the least-squares positions spread each loop's disagreement along it. The
    frames of place cells are allocentric-aligned (head direction cells), so the edges are pure
    translations and the problem is linear (a graph Laplacian, solved sparse).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    if origin not in graph:
        return {}
    reach = graph.reach_from(origin)
    ids = [c for c in sorted(reach) if c != origin]
    if not ids:
        return {origin: np.zeros(2)}
    index = {c: i for i, c in enumerate(ids)}
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    rhs: list[np.ndarray] = []
    for a, b, off in graph.edges():
        if a not in reach or b not in reach:
            continue
        e = len(rhs)
        for node, sign in ((b, 1.0), (a, -1.0)):
            if node != origin:
                rows.append(e)
                cols.append(index[node])
                vals.append(sign)
        rhs.append(np.asarray(off, float))
    jac = coo_matrix((vals, (rows, cols)), shape=(len(rhs), len(ids))).tocsr()
    normal = (jac.T @ jac).tocsc()
    sol = spsolve(normal, jac.T @ np.asarray(rhs).reshape(-1, 2))
    sol = np.asarray(sol).reshape(len(ids), 2)
    out = {origin: np.zeros(2)}
    out.update({c: sol[i].copy() for c, i in index.items()})
    return out


class GlobalEstimator:
    """World poses from (graph, active place cell, local estimate), anchored at the true start.

    The positions of the place cells relative to the first one are recomputed only when the graph
    changes (its ``version``): the graph's relaxed poses when it has them, else the sums of the
    edges along the shortest sequences.
    """

    def __init__(self, start_pose: np.ndarray, origin: int = 0) -> None:
        self.start_pose = np.asarray(start_pose, float).reshape(3)
        self.origin = int(origin)
        self._version = -1
        self._positions: dict[int, np.ndarray] = {}
        self._headings: dict[int, float] = {}
        self._world_version = -2
        self._world: dict[int, np.ndarray] = {}

    def cell_positions(self, graph: NavigationGraph) -> dict[int, np.ndarray]:
        """Every place cell reachable from the origin, relative to it (model frame, BU)."""
        if graph.version != self._version:
            self._headings = {}
            if self.origin in graph and graph.has_poses:
                self._from_poses(graph)
            elif self.origin in graph:
                reach = graph.reach_from(self.origin)
                self._positions = {k: r.position for k, r in reach.items()}
            else:
                self._positions = {}
            self._version = graph.version
        return self._positions

    def cell_headings(self, graph: NavigationGraph) -> dict[int, float]:
        """Every place cell's frame rotation relative to the origin's (rad): its relaxed
        heading, 0 for every one without relaxed poses (the paper's aligned frames)."""
        positions = self.cell_positions(graph)
        if self._headings:
            return dict(self._headings)
        return dict.fromkeys(positions, 0.0)

    def _from_poses(self, graph: NavigationGraph) -> None:
        from predinav.model.posegraph import se2_relative

        origin = graph.pose(self.origin)
        poses = graph.poses()
        if origin is None:
            self._positions = {}
            return
        ids = list(poses)
        rel = se2_relative(origin[None], np.array([poses[k] for k in ids]).reshape(-1, 3))
        self._positions = {k: rel[i, :2].copy() for i, k in enumerate(ids)}
        self._headings = {k: float(rel[i, 2]) for i, k in enumerate(ids)}

    def world_cell_positions(self, graph: NavigationGraph) -> dict[int, np.ndarray]:
        """Every reachable place cell's estimated position in the world (BU), anchored all at
        once and kept until the graph changes."""
        positions = self.cell_positions(graph)
        if self._world_version != self._version:
            ids = list(positions)
            xy = np.array([positions[k] for k in ids], float).reshape(-1, 2)
            world = anchor(self.start_pose, xy, np.zeros(len(ids)))[:, :2]
            self._world = dict(zip(ids, world, strict=True))
            self._world_version = self._version
        return dict(self._world)

    def __call__(
        self,
        graph: NavigationGraph,
        place_cell: int | None,
        position: np.ndarray,
        heading: float,
    ) -> np.ndarray:
        """The world pose (3,) of a local estimate; NaNs when the place cell is unknown or not
        connected to the origin."""
        if place_cell is None:
            return np.full(3, np.nan)
        cell = self.cell_positions(graph).get(place_cell)
        if cell is None:
            return np.full(3, np.nan)
        rot = self._headings.get(place_cell)
        if rot is None:  # aligned frames: a translation
            return anchor(self.start_pose, cell + np.asarray(position, float), heading)
        p = np.asarray(position, float)
        c, s = np.cos(rot), np.sin(rot)
        xy = cell + np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])
        return anchor(self.start_pose, xy, rot + heading)


@dataclass(frozen=True)
class PoseErrors:
    """Errors of estimated world poses against ground truth, per step."""

    position_bu: np.ndarray
    """Euclidean position error (T,) in BU (NaN where there is no estimate)."""
    heading_deg: np.ndarray
    """Absolute heading error (T,) in degrees."""

    @property
    def mean_position(self) -> float:
        return float(np.nanmean(self.position_bu)) if self.position_bu.size else float("nan")

    @property
    def max_position(self) -> float:
        return float(np.nanmax(self.position_bu)) if self.position_bu.size else float("nan")

    @property
    def mean_heading(self) -> float:
        return float(np.nanmean(self.heading_deg)) if self.heading_deg.size else float("nan")

    @property
    def estimated_pct(self) -> float:
        """Share of the steps with an estimate (%): the means and maxima are over these only."""
        pos = self.position_bu
        return 100.0 * float(np.mean(np.isfinite(pos))) if pos.size else float("nan")


def pose_errors(ground_truth: np.ndarray, estimate: np.ndarray) -> PoseErrors:
    """Position (BU) and heading (deg) errors of estimates (T, 3) against ground truth (T, 3)."""
    gt = np.asarray(ground_truth, float).reshape(-1, 3)
    est = np.asarray(estimate, float).reshape(-1, 3)
    pos = np.hypot(est[:, 0] - gt[:, 0], est[:, 1] - gt[:, 1])
    head = np.abs(np.rad2deg(wrap_angle(est[:, 2] - gt[:, 2])))
    return PoseErrors(pos, head)
