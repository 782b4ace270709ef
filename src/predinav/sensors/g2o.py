"""2-D pose graphs in the g2o text format, and their least-squares optimum.

Lines (g2o's ``types_slam2d``)::

    VERTEX_SE2 id x y theta
    EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33

An edge measures the pose of vertex j in the frame of vertex i; its information matrix is given
by its upper triangle. ``#`` lines are comments; ``ROBOTLASER1`` lines (CARMEN laser messages,
present in the g2o laser datasets) are returned alongside, each attached to the vertex declared
just before it.

:func:`optimize` minimises ``sum_e r_e^T I_e r_e`` with ``r_e = (Z_e^-1 (X_i^-1 X_j))`` as
(x, y, wrapped theta), the standard SE(2) pose-graph objective, with the first vertex held fixed
(it fixes the gauge), by the project's pose-graph relaxation (:mod:`predinav.model.posegraph`).

The parser refuses garbage, naming the file, the line and the field: a pose, a measurement or an
information value that is not a finite number, an id beyond 2**53 (ids are looked up exactly),
an information matrix that is not positive definite, laser timestamps that run backwards, and a
file with no vertex.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from predinav.errors import DatasetError
from predinav.evaluation.trajectory import se2_compose, se2_relative, wrap_angle
from predinav.sensors.carmen import TAG as ROBOTLASER_TAG
from predinav.sensors.carmen import RobotLaserMessage, parse_robotlaser1


@dataclass(frozen=True, eq=False)
class PoseGraph:
    """Vertices (N,) ids with poses (N, 3), and edges between vertex *indices* (M, 2), their
    measurements (M, 3) and information matrices (M, 3, 3)."""

    ids: np.ndarray
    poses: np.ndarray
    edges: np.ndarray
    measurements: np.ndarray
    information: np.ndarray

    def __post_init__(self) -> None:
        n, m = self.ids.shape[0], self.edges.shape[0]
        if self.poses.shape != (n, 3):
            raise DatasetError(f"pose graph: {n} vertex ids but poses of shape {self.poses.shape}")
        if self.edges.shape != (m, 2) or self.measurements.shape != (m, 3) or \
                self.information.shape != (m, 3, 3):
            raise DatasetError("pose graph: edges, measurements and information disagree")
        if m and (self.edges.min() < 0 or self.edges.max() >= n):
            raise DatasetError("pose graph: an edge refers to a vertex that does not exist")

    @property
    def sequential(self) -> np.ndarray:
        """Mask (M,) of the edges from a vertex to the next one (odometry, in a SLAM log)."""
        return self.edges[:, 1] == self.edges[:, 0] + 1

    def sequential_steps(self) -> tuple[np.ndarray, np.ndarray]:
        """The measurement (N-1, 3) and information matrix (N-1, 3, 3) of the sequential edge
        from each vertex k to k + 1: the pose of k + 1 in the frame of k (a SLAM log's odometry).
        Every vertex but the last must have its sequential edge (the last one given counts)."""
        n = self.ids.shape[0]
        seq = np.flatnonzero(self.sequential)
        step = np.full((n - 1, 3), np.nan)
        step[self.edges[seq, 0]] = self.measurements[seq]
        info = np.full((n - 1, 3, 3), np.nan)
        info[self.edges[seq, 0]] = self.information[seq]
        if np.isnan(step).any():
            missing = int(np.flatnonzero(np.isnan(step[:, 0]))[0])
            raise DatasetError(
                f"pose graph: no sequential edge from vertex {int(self.ids[missing])}"
            )
        return step, info

    def chain(self, start: np.ndarray | None = None) -> np.ndarray:
        """Poses (N, 3) from composing the sequential edges from vertex 0 (at ``start`` or at its
        own pose): the odometry of a SLAM log. Every vertex must have its sequential edge."""
        n = self.ids.shape[0]
        step, _ = self.sequential_steps()
        out = np.empty((n, 3))
        out[0] = self.poses[0] if start is None else start
        for k in range(n - 1):
            out[k + 1] = se2_compose(out[k], step[k])
        return out

    def residuals(self, poses: np.ndarray) -> np.ndarray:
        """Per-edge errors (M, 3) ``Z^-1 (X_i^-1 X_j)`` (unweighted) at the given vertex poses."""
        rel = se2_relative(poses[self.edges[:, 0]], poses[self.edges[:, 1]])
        return se2_relative(self.measurements, rel)

    def chi2(self, poses: np.ndarray) -> float:
        """The objective ``sum r^T I r`` at the given poses."""
        r = self.residuals(poses)
        return float(np.einsum("mi,mij,mj->", r, self.information, r))

    def subgraph(self, stop: int) -> PoseGraph:
        """The vertices [0, stop) and the edges among them."""
        keep = (self.edges < stop).all(axis=1)
        return PoseGraph(self.ids[:stop], self.poses[:stop], self.edges[keep],
                         self.measurements[keep], self.information[keep])


MAX_ID = 2**53
"""Vertex ids must be below this in magnitude (they are kept exactly as float64 in edges)."""

_EDGE_FIELDS = ("dx", "dy", "dtheta", "I11", "I12", "I13", "I22", "I23", "I33")


def _vertex_id(where: str, tag: str, field: str, text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise DatasetError(f"{where}: malformed {tag} field {field} {text[:40]!r}") from None
    if abs(value) >= MAX_ID:
        raise DatasetError(f"{where}: {tag} field {field} {text[:40]} is out of range")
    return value


def _numbers(where: str, tag: str, fields: tuple[str, ...], texts: list[str]) -> list[float]:
    out = []
    for field, text in zip(fields, texts, strict=True):
        try:
            value = float(text)
        except ValueError:
            raise DatasetError(f"{where}: malformed {tag} field {field} {text[:40]!r}") from None
        if not math.isfinite(value):
            raise DatasetError(f"{where}: {tag} field {field} is {text[:40]}, not finite")
        out.append(value)
    return out


@dataclass(frozen=True)
class G2oFile:
    """What a g2o file holds: its pose graph and its laser messages, with each message's vertex."""

    graph: PoseGraph
    lasers: list[RobotLaserMessage]
    laser_vertex: np.ndarray  # (L,) index of the vertex each laser message belongs to


def parse_g2o(lines: Iterable[str], source: str = "<g2o>") -> G2oFile:
    """Parse the lines of a g2o file; malformed lines raise DatasetError naming source:line."""
    ids: list[int] = []
    poses: list[list[float]] = []
    edge_rows: list[list[float]] = []
    edge_where: list[str] = []
    lasers: list[RobotLaserMessage] = []
    laser_vertex: list[int] = []
    for number, line in enumerate(lines, start=1):
        tok = line.split()
        if not tok or tok[0].startswith("#"):
            continue
        where = f"{source}:{number}"
        tag = tok[0]
        if tag == "VERTEX_SE2":
            if len(tok) != 5:
                raise DatasetError(f"{where}: VERTEX_SE2 needs 'id x y theta', got {len(tok) - 1}"
                                   " values")
            ids.append(_vertex_id(where, tag, "id", tok[1]))
            poses.append(_numbers(where, tag, ("x", "y", "theta"), tok[2:5]))
        elif tag == "EDGE_SE2":
            if len(tok) != 12:
                raise DatasetError(
                    f"{where}: EDGE_SE2 needs 'i j dx dy dtheta' and 6 information values, got "
                    f"{len(tok) - 1} values"
                )
            i, j = _vertex_id(where, tag, "i", tok[1]), _vertex_id(where, tag, "j", tok[2])
            edge_rows.append([float(i), float(j)] + _numbers(where, tag, _EDGE_FIELDS, tok[3:12]))
            edge_where.append(where)
        elif tag == ROBOTLASER_TAG:
            if not ids:
                raise DatasetError(f"{where}: {ROBOTLASER_TAG} before any VERTEX_SE2")
            msg = parse_robotlaser1(line, where)
            if lasers and msg.scan.timestamp < lasers[-1].scan.timestamp:
                raise DatasetError(
                    f"{where}: {ROBOTLASER_TAG} field timestamp {msg.scan.timestamp!r} is earlier "
                    f"than the previous scan's {lasers[-1].scan.timestamp!r}: time must not run "
                    "backwards"
                )
            lasers.append(msg)
            laser_vertex.append(len(ids) - 1)
        else:
            raise DatasetError(f"{where}: unsupported g2o line type {tag[:40]!r} (predinav reads "
                               "VERTEX_SE2, EDGE_SE2 and ROBOTLASER1)")
    if not ids:
        raise DatasetError(f"{source}: no VERTEX_SE2 in g2o file")
    id_arr = np.asarray(ids, dtype=np.int64)
    if np.unique(id_arr).size != id_arr.size:
        values, counts = np.unique(id_arr, return_counts=True)
        dup = int(values[np.argmax(counts > 1)])
        raise DatasetError(f"{source}: VERTEX_SE2 id {dup} is declared twice")
    index = {int(v): k for k, v in enumerate(id_arr)}
    rows = np.asarray(edge_rows, dtype=np.float64).reshape(-1, 11)
    edges = np.empty((rows.shape[0], 2), dtype=np.int64)
    for k in range(rows.shape[0]):
        try:
            edges[k] = (index[int(rows[k, 0])], index[int(rows[k, 1])])
        except KeyError as exc:
            raise DatasetError(f"{edge_where[k]}: edge to an unknown vertex {exc}") from exc
    info = np.empty((rows.shape[0], 3, 3))
    u = rows[:, 5:11]  # I11 I12 I13 I22 I23 I33
    info[:, 0, 0], info[:, 0, 1], info[:, 0, 2] = u[:, 0], u[:, 1], u[:, 2]
    info[:, 1, 1], info[:, 1, 2], info[:, 2, 2] = u[:, 3], u[:, 4], u[:, 5]
    info[:, 1, 0], info[:, 2, 0], info[:, 2, 1] = u[:, 1], u[:, 2], u[:, 4]
    # a valid information matrix is symmetric positive definite
    with np.errstate(all="ignore"):
        eig = np.linalg.eigvalsh(info) if rows.shape[0] else np.ones((0, 3))
    ok = np.all(np.isfinite(eig), axis=1) & (eig.min(axis=1, initial=np.inf) > 0)
    if not np.all(ok):
        bad = int(np.flatnonzero(~ok)[0])
        raise DatasetError(
            f"{edge_where[bad]}: EDGE_SE2 information matrix (fields I11..I33) is not positive "
            "definite"
        )
    graph = PoseGraph(id_arr, np.asarray(poses, dtype=np.float64), edges, rows[:, 2:5].copy(),
                      info)
    return G2oFile(graph, lasers, np.asarray(laser_vertex, dtype=np.int64))


@dataclass(frozen=True)
class OptimizeResult:
    """The optimised poses (N, 3), the objective before and after, and the solver's report."""

    poses: np.ndarray
    chi2_initial: float
    chi2_final: float
    iterations: int
    success: bool
    message: str


def _problem(graph: PoseGraph, x0: np.ndarray, fixed: int):
    """The weighted residual function, its sparse Jacobian, the unpacking of the free variables
    and their initial values: :class:`predinav.model.posegraph`'s problem for this graph."""
    from predinav.model.posegraph import _Problem

    held = np.zeros(x0.shape[0], dtype=bool)
    held[fixed] = True
    p = _Problem(x0, graph.edges[:, 0], graph.edges[:, 1], graph.measurements, graph.information,
                 held)
    return p.fun, p.jac, p.unpack, p.v0


def optimize(graph: PoseGraph, initial: np.ndarray | None = None, fixed: int = 0,
             method: Literal["trf", "gauss-newton"] = "trf", ftol: float = 1e-12,
             max_iterations: int = 100) -> OptimizeResult:
    """The least-squares optimum of a pose graph (see the module docstring).

    ``initial`` (N, 3) defaults to the vertices; vertex ``fixed`` keeps its initial pose.
    The project's one pose-graph solver does the work (:class:`predinav.model.posegraph.PoseGraph`,
    SciPy back end, no outlier gate: every edge of the file counts). ``method`` "trf":
    ``scipy.optimize.least_squares`` (trust-region reflective, LSMR inner solver with tight
    tolerances: the loose defaults stop millimetres short of the optimum on the Killian graph);
    "gauss-newton": Gauss-Newton steps on the sparse normal equations solved by SuperLU, damped
    when a step does not lower the cost; about 15x faster, same optimum (tested).
    """
    x0 = np.array(graph.poses if initial is None else initial, dtype=np.float64)
    if x0.shape != graph.poses.shape or not np.all(np.isfinite(x0)):
        raise DatasetError(f"pose graph: initial poses must be finite (N, 3), got {x0.shape}")
    if not 0 <= fixed < x0.shape[0]:
        raise DatasetError(f"pose graph: fixed vertex {fixed} out of range")
    if method not in ("trf", "gauss-newton"):
        raise DatasetError(f"pose graph: unknown method {method!r} (trf or gauss-newton)")
    from predinav.model.posegraph import PoseGraph as Relaxation
    from predinav.model.posegraph import RelaxParams

    params = RelaxParams(method=method, max_iterations=max_iterations, tolerance=ftol,
                         gate_probability=None)
    relaxation = Relaxation.from_arrays(x0, graph.edges, graph.measurements, graph.information,
                                        params=params, gauge=fixed)
    chi2_initial = graph.chi2(x0)
    res = relaxation.relax()
    poses = relaxation.poses
    poses[:, 2] = wrap_angle(poses[:, 2])
    return OptimizeResult(poses, chi2_initial, graph.chi2(poses), res.iterations, res.success,
                          res.message)
