"""A map that corrects itself: SE(2) pose-graph relaxation with a chi-square gate on loop closures.

Nodes are poses (x, y, heading) in one map frame; edges are relative-pose constraints
(between-factors) measuring node b's pose in node a's frame, each with a 3 x 3 information
matrix. Relaxation finds the poses that minimise ``sum_e r_e^T I_e r_e`` with the g2o residual
``r_e = Z_e^-1 (X_a^-1 X_b)`` read as (x, y, wrapped heading). This is RatSLAM's experience-map
relaxation (Milford & Wyeth 2008) done as the nonlinear least squares of graph SLAM (Grisetti et
al. 2010): the same spreading of a loop's misfit over its links, with each link weighted by how
well it was measured.

One node, the gauge, is held fixed (the first one added unless :meth:`PoseGraph.set_gauge` says
otherwise); a part of the graph not connected to the gauge's is held by its first node, so an
unconnected piece never makes the problem singular.

Two back ends (``RelaxParams.backend``):

- ``"scipy"`` (default, no extra dependency): batch Gauss-Newton on the sparse normal equations
  (SuperLU), damped Levenberg-Marquardt style when a full step does not lower the cost; each
  relaxation starts from the current estimate, so relaxing again after a new closure (a warm
  start) takes a few iterations. ``method="trf"`` uses ``scipy.optimize.least_squares`` instead
  (slower, same optimum).
- ``"gtsam"`` (``pip install "predinav[posegraph]"``): GTSAM's iSAM2 with ``Pose2`` and
  ``BetweenFactorPose2``, updated incrementally with the nodes and edges added since the last
  relaxation. GTSAM's residual is the SE(2) logarithm of the same error, which agrees with the
  g2o residual to second order in the residual, so the two optima differ by much less than the
  measurement noise (tested on random graphs).

Outliers: a wrong loop closure would fold the map. After a relaxation every active loop edge is
tested against a chi-square gate (``RelaxParams.gate_probability``, default its 0.999 quantile,
16.27 for 3 degrees of freedom). The default statistic is the edge's *normalised* residual
``r^T C_r^-1 r`` (``C_r`` the residual's covariance after relaxation, from the linearised
problem): it equals the rise in total chi2 that the edge causes, and is chi-square distributed
with as many degrees of freedom as the rest of the graph constrains (3 for a closure in a
well-connected map; an edge nothing else constrains cannot be tested and always passes). The
plain weighted residual ``r^T I r`` (``gate_statistic="weighted"``) is cheaper but smaller than
that by the share of the misfit the relaxation hides in the other edges, so it lets more false
closures through. When a closure fails, the map it was relaxed into may already be folded, and
true closures then look worst; so the first time, the closures are tested on a robust relaxation
instead (dynamic covariance scaling, the closed form of switchable constraints), and every one
failing there is removed. The graph is relaxed again from the estimate it started from, and any
closure still failing is removed, worst first, one relaxation each, until none fails. Link
(``kind="link"``) edges are never gated. Only closures whose statistic could have crossed the
gate since they were last tested are solved for (see ``PoseGraph._screened_statistics``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from predinav.errors import DependencyMissing, PredinavError
from predinav.model.params import (  # noqa: F401 - re-exported: their home is params
    Backend,
    GateStatistic,
    Method,
    ParameterError,
    RelaxParams,
)

EdgeKind = Literal["link", "loop"]
"""A link (odometry: trusted, never gated) or a loop closure (tested by the chi-square gate)."""

_GAUGE_SIGMA = 1e-6
"""GTSAM holds a fixed node by a prior this tight (m or BU, and rad): it moves by about 1e-10."""

_MIN_REDUNDANCY = 1e-8
"""Directions of an edge's residual with a smaller share of redundancy are not testable (the rest
of the graph does not constrain them); they drop out of the gate's degrees of freedom."""


class PoseGraphError(PredinavError, ValueError):
    """A pose graph call with bad input: an unknown node, a malformed pose or information."""


# SE(2) ------------------------------------------------------------------------------------------
def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


def se2_compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a * b`` for poses (..., 3): pose b given in a's frame, expressed in a's parent frame."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack(
        [
            a[..., 0] + c * b[..., 0] - s * b[..., 1],
            a[..., 1] + s * b[..., 0] + c * b[..., 1],
            wrap_angle(a[..., 2] + b[..., 2]),
        ],
        axis=-1,
    )


def se2_relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a^-1 * b`` for poses (..., 3): pose b in the frame of pose a."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap_angle(b[..., 2] - a[..., 2])], -1)


def information_from_sigmas(sigma_xy: float, sigma_heading: float) -> np.ndarray:
    """The information matrix (3, 3) of independent errors: ``sigma_xy`` on each of x and y
    (length units), ``sigma_heading`` on the heading (radians)."""
    for name, v in (("sigma_xy", sigma_xy), ("sigma_heading", sigma_heading)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise PoseGraphError(f"{name} must be a positive finite number, got {v!r}")
    return np.diag([sigma_xy**-2.0, sigma_xy**-2.0, sigma_heading**-2.0])


# parameters and results -------------------------------------------------------------------------
@dataclass(frozen=True)
class Rejection:
    """A loop closure removed by the gate: its edge id, its nodes' keys, and the test."""

    edge: int
    a: int
    b: int
    statistic: float
    """The gate statistic at the relaxation that rejected it."""
    dof: int
    """Its degrees of freedom (3 unless part of the edge is not redundant)."""
    threshold: float
    """The chi-square quantile it exceeded."""


@dataclass(frozen=True)
class RelaxResult:
    """What a relaxation did: the objective before and after, the solver's report, and the loop
    closures the gate removed (in the order it removed them)."""

    chi2_initial: float
    chi2_final: float
    iterations: int
    """Solver iterations over every solve of this call (one per gate rejection, plus one)."""
    success: bool
    """Whether the last solve converged within ``max_iterations``."""
    message: str
    rejected: tuple[Rejection, ...]


# the least-squares problem ----------------------------------------------------------------------
class _Problem:
    """Whitened residuals and their sparse Jacobian over the free poses.

    ``x0`` (N, 3) poses; ``ei, ej`` (M,) node indices; ``z`` (M, 3) measurements; ``info``
    (M, 3, 3) information; ``fixed`` (N,) nodes held at ``x0``.
    """

    def __init__(
        self,
        x0: np.ndarray,
        ei: np.ndarray,
        ej: np.ndarray,
        z: np.ndarray,
        info: np.ndarray,
        fixed: np.ndarray,
    ) -> None:
        n, m = x0.shape[0], ei.shape[0]
        self.x0, self.ei, self.ej, self.z = x0, ei, ej, z
        self.free = ~fixed
        self.n_free = int(self.free.sum())
        col_of = np.full(n, -1, dtype=np.int64)
        col_of[self.free] = np.arange(self.n_free)
        # I = S^T S with S upper triangular: the transposed Cholesky factor
        self.sqrt_info_unit = np.transpose(np.linalg.cholesky(info), (0, 2, 1))  # (M, 3, 3)
        self.sqrt_info = self.sqrt_info_unit
        self.zc, self.zs = np.cos(z[:, 2]), np.sin(z[:, 2])
        self.cols = np.concatenate(
            [3 * col_of[ei][:, None] + np.arange(3), 3 * col_of[ej][:, None] + np.arange(3)], axis=1
        )  # (M, 6)
        self.valid = np.concatenate(
            [np.repeat(self.free[ei][:, None], 3, 1), np.repeat(self.free[ej][:, None], 3, 1)],
            axis=1,
        )  # (M, 6)
        self.m = m
        rows = np.arange(3 * m).reshape(m, 3)
        vv = np.broadcast_to(self.valid[:, None, :], (m, 3, 6))
        self._jmask = vv
        self._jrows = np.broadcast_to(rows[:, :, None], (m, 3, 6))[vv]
        self._jcols = np.broadcast_to(self.cols[:, None, :], (m, 3, 6))[vv]
        hv = self.valid[:, :, None] & self.valid[:, None, :]  # (M, 6, 6)
        self._hmask = hv
        self._hrows = np.broadcast_to(self.cols[:, :, None], (m, 6, 6))[hv]
        self._hcols = np.broadcast_to(self.cols[:, None, :], (m, 6, 6))[hv]
        self.v0 = x0[self.free].ravel()

    def set_scale(self, scale: np.ndarray) -> None:
        """Weigh each edge's whitened residual by ``scale`` (M,) (robust reweighting)."""
        self.sqrt_info = scale[:, None, None] * self.sqrt_info_unit

    def unpack(self, v: np.ndarray) -> np.ndarray:
        x = self.x0.copy()
        x[self.free] = v.reshape(-1, 3)
        return x

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """Unweighted residuals (M, 3)."""
        return se2_relative(self.z, se2_relative(x[self.ei], x[self.ej]))

    def fun(self, v: np.ndarray) -> np.ndarray:
        """Whitened residuals (3M,)."""
        r = self.residuals(self.unpack(v))
        return np.einsum("mij,mj->mi", self.sqrt_info, r).ravel()

    def blocks(self, v: np.ndarray) -> np.ndarray:
        """Whitened Jacobian blocks (M, 3, 6): columns x_a y_a th_a x_b y_b th_b."""
        x = self.unpack(v)
        ei, ej, zc, zs = self.ei, self.ej, self.zc, self.zs
        c, s = np.cos(x[ei, 2]), np.sin(x[ei, 2])
        dt = x[ej, :2] - x[ei, :2]
        # e_t = Rz^T (Ra^T (t_b - t_a) - t_z); e_th = th_b - th_a - th_z (wrapped)
        rzt = np.stack([np.stack([zc, zs], -1), np.stack([-zs, zc], -1)], 1)  # (M, 2, 2)
        rat = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)
        drat = np.stack([np.stack([-s, c], -1), np.stack([-c, -s], -1)], 1)  # d Ra^T / d th_a
        a = rzt @ rat  # (M, 2, 2): d e_t / d t_b
        dth = np.einsum("mab,mbc,mc->ma", rzt, drat, dt)  # (M, 2)
        je = np.zeros((self.m, 3, 6))
        je[:, :2, 0:2] = -a
        je[:, :2, 2] = dth
        je[:, :2, 3:5] = a
        je[:, 2, 2] = -1.0
        je[:, 2, 5] = 1.0
        return self.sqrt_info @ je

    def jac(self, v: np.ndarray):
        """Whitened Jacobian, sparse (3M, 3 n_free)."""
        from scipy.sparse import csr_matrix

        jw = self.blocks(v)
        return csr_matrix(
            (jw[self._jmask], (self._jrows, self._jcols)), shape=(3 * self.m, 3 * self.n_free)
        )

    def normal_equations(self, v: np.ndarray, f: np.ndarray):
        """``H = J^T J`` (sparse CSC) and ``g = J^T f``, assembled from the edges' 6 x 6 blocks."""
        from scipy.sparse import csc_matrix

        jw = self.blocks(v)  # (M, 3, 6)
        hb = np.einsum("mki,mkj->mij", jw, jw)  # (M, 6, 6)
        gb = np.einsum("mki,mk->mi", jw, f.reshape(-1, 3))  # (M, 6)
        k = 3 * self.n_free
        h = csc_matrix((hb[self._hmask], (self._hrows, self._hcols)), shape=(k, k))
        g = np.bincount(self.cols[self.valid], weights=gb[self.valid], minlength=k)
        return h, g, jw


def _factorise(h):
    """SuperLU of a symmetric positive definite matrix (symmetric ordering, no pivoting)."""
    from scipy.sparse.linalg import splu

    return splu(
        h, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )


def _solve_gauss_newton(
    p: _Problem,
    max_iterations: int,
    tolerance: float,
    robust: tuple[np.ndarray, float] | None = None,
) -> tuple[np.ndarray, int, bool, str]:
    """Gauss-Newton steps on the normal equations; a step that does not lower the cost is
    retried with Levenberg-Marquardt damping ``H + lambda diag(H)``, raised tenfold each time.

    ``robust = (mask, phi)``: the masked edges are reweighted at every iteration by dynamic
    covariance scaling (Agarwal et al. 2013, the closed form of switchable constraints): the
    whitened residual is scaled by ``min(1, 2 phi / (phi + chi2_e))``, so an edge far outside
    ``phi`` pulls the map with a bounded force instead of folding it.
    """
    v = p.v0.copy()
    if v.size == 0:
        return v, 0, True, "no free pose"
    f = p.fun(v)
    cost = 0.5 * float(f @ f)
    lam = 0.0
    for it in range(1, max_iterations + 1):
        if robust is not None:
            mask, phi = robust
            p.set_scale(np.ones(p.m))
            chi2_e = (p.fun(v).reshape(-1, 3) ** 2).sum(axis=1)
            p.set_scale(np.where(mask, np.minimum(1.0, 2.0 * phi / (phi + chi2_e)), 1.0))
            f = p.fun(v)
            cost = 0.5 * float(f @ f)
        h, g, _ = p.normal_equations(v, f)
        diag = h.diagonal()
        while True:
            a = h if lam == 0.0 else h + _diag_matrix(lam * diag)
            step = -_factorise(a).solve(g)
            predicted = -float(g @ step) - 0.5 * float(step @ (h @ step))
            if predicted <= tolerance * cost:
                return v, it, True, "predicted cost reduction below tolerance"
            f_new = p.fun(v + step)
            cost_new = 0.5 * float(f_new @ f_new)
            if cost_new <= cost:
                break
            lam = 1e-4 if lam == 0.0 else 10.0 * lam
            if lam > 1e8:
                return v, it, True, "no step lowers the cost"
        lam = 0.0 if lam < 1e-6 else 0.1 * lam
        v, f, old, cost = v + step, f_new, cost, cost_new
        if old - cost <= tolerance * old:
            return v, it, True, "relative cost reduction below tolerance"
    return v, max_iterations, False, "maximum number of iterations reached"


def _diag_matrix(d: np.ndarray):
    from scipy.sparse import diags

    return diags(d, format="csc")


def _solve_trf(
    p: _Problem, max_iterations: int, tolerance: float
) -> tuple[np.ndarray, int, bool, str]:
    """SciPy's trust-region reflective least squares, LSMR inner solver with tight tolerances
    (the loose defaults stop millimetres short of the optimum on real graphs)."""
    from scipy.optimize import least_squares

    if p.v0.size == 0:
        return p.v0.copy(), 0, True, "no free pose"
    res = least_squares(
        p.fun,
        p.v0,
        jac=p.jac,
        method="trf",
        tr_solver="lsmr",
        x_scale="jac",
        ftol=max(tolerance, 1e-15),
        xtol=1e-12,
        gtol=1e-12,
        max_nfev=max_iterations,
        tr_options={"atol": 1e-14, "btol": 1e-14, "maxiter": 20000},
    )
    return res.x, int(res.nfev), bool(res.success), str(res.message)


def _import_gtsam() -> Any:
    try:
        import gtsam
    except ImportError as exc:
        raise DependencyMissing(
            'the gtsam pose-graph back end needs GTSAM: pip install "predinav[posegraph]" '
            "(wheels for Linux x86-64 and macOS arm64)"
        ) from exc
    return gtsam


class _GtsamSolver:
    """iSAM2 fed incrementally: nodes, edges and removals since the last relaxation."""

    def __init__(self, params: RelaxParams) -> None:
        self.gtsam = gt = _import_gtsam()
        p = gt.ISAM2Params()
        p.setRelinearizeThreshold(params.gtsam_relinearize_threshold)
        p.relinearizeSkip = 1
        self.isam = gt.ISAM2(p)
        self.n_nodes = 0
        self.factor_of_edge: dict[int, int] = {}
        self.prior_of_node: dict[int, int] = {}
        self._prior_noise = gt.noiseModel.Isotropic.Sigma(3, _GAUGE_SIGMA)

    def relax(
        self, graph: PoseGraph, roots: np.ndarray, max_iterations: int, tolerance: float
    ) -> tuple[np.ndarray, int, bool, str]:
        gt = self.gtsam
        n = len(graph)
        poses = graph._poses[:n]
        factors, values, added = gt.NonlinearFactorGraph(), gt.Values(), []
        for k in range(self.n_nodes, n):
            values.insert(k, gt.Pose2(*poses[k]))
        self.n_nodes = n
        active = graph._active[: graph._n_edges]
        remove = [self.factor_of_edge.pop(e) for e in sorted(self.factor_of_edge) if not active[e]]
        for e in np.flatnonzero(active):
            e = int(e)
            if e not in self.factor_of_edge:
                noise = gt.noiseModel.Gaussian.Information(graph._info[e])
                factors.add(
                    gt.BetweenFactorPose2(
                        int(graph._ei[e]), int(graph._ej[e]), gt.Pose2(*graph._z[e]), noise
                    )
                )
                added.append(("edge", e))
        wanted = {int(r) for r in roots}
        remove += [self.prior_of_node.pop(r) for r in sorted(self.prior_of_node) if r not in wanted]
        for r in sorted(wanted - set(self.prior_of_node)):
            factors.add(gt.PriorFactorPose2(r, gt.Pose2(*poses[r]), self._prior_noise))
            added.append(("prior", r))
        result = self.isam.update(factors, values, remove)
        for (what, k), index in zip(added, result.getNewFactorsIndices(), strict=True):
            (self.factor_of_edge if what == "edge" else self.prior_of_node)[k] = int(index)
        est = gt.utilities.extractPose2(self.isam.calculateEstimate())
        for it in range(2, max_iterations + 1):
            self.isam.update()
            new = gt.utilities.extractPose2(self.isam.calculateEstimate())
            change = np.abs(new[:, :2] - est[:, :2]).max(initial=0.0)
            change = max(change, np.abs(wrap_angle(new[:, 2] - est[:, 2])).max(initial=0.0))
            est = new
            if change <= tolerance:
                return est, it, True, "no pose moved by more than the tolerance"
        return est, max_iterations, False, "maximum number of iterations reached"


# the graph --------------------------------------------------------------------------------------
class PoseGraph:
    """An incremental SE(2) pose graph: add nodes and edges over time, relax, read the poses.

    Nodes are named by int keys (e.g. place cell ids); edges by the int id :meth:`add_edge`
    returns (ids are never reused, a removed edge keeps its id).
    """

    def __init__(self, params: RelaxParams | None = None) -> None:
        self.params = params or RelaxParams()
        self._index: dict[int, int] = {}
        self._keys: list[int] = []
        self._poses = np.empty((16, 3))
        self._ei = np.empty(16, dtype=np.int64)
        self._ej = np.empty(16, dtype=np.int64)
        self._z = np.empty((16, 3))
        self._info = np.empty((16, 3, 3))
        self._loop = np.empty(16, dtype=bool)
        self._active = np.empty(16, dtype=bool)
        self._n_edges = 0
        self._gauge = 0
        self._removed: list[int] = []
        """Edges taken out of the problem, in order (invalidates cached redundancies)."""
        self._c_inverse: dict[int, tuple[np.ndarray, int, int]] = {}
        """Per loop edge: the inverse of its whitened residual's covariance (3, 3) when last
        computed, with the number of edges and of removals then."""
        self._gtsam: _GtsamSolver | None = None
        if self.params.backend == "gtsam":
            self._gtsam = _GtsamSolver(self.params)

    # building -----------------------------------------------------------------------------------
    def add_node(self, key: int, pose: Sequence[float] | np.ndarray) -> None:
        """A node with its initial pose (x, y, heading in radians) in the map frame."""
        key = _as_key(key)
        if key in self._index:
            raise PoseGraphError(f"pose graph: node {key} already exists")
        p = _as_pose(pose, f"node {key}'s pose")
        n = len(self._keys)
        if n == self._poses.shape[0]:
            self._poses = np.concatenate([self._poses, np.empty_like(self._poses)])
        self._poses[n] = p
        self._index[key] = n
        self._keys.append(key)

    def add_edge(
        self,
        a: int,
        b: int,
        measurement: Sequence[float] | np.ndarray,
        *,
        sigma_xy: float | None = None,
        sigma_heading: float | None = None,
        information: np.ndarray | None = None,
        kind: EdgeKind = "link",
    ) -> int:
        """A between-factor: node b's pose measured in node a's frame, (x, y, heading), with its
        uncertainty as ``sigma_xy`` and ``sigma_heading`` or as an ``information`` matrix
        (3, 3, symmetric positive definite). Returns the edge's id."""
        ia, ib = self._node_index(a), self._node_index(b)
        if ia == ib:
            raise PoseGraphError(f"pose graph: an edge needs two different nodes, got {a} twice")
        z = _as_pose(measurement, f"edge {a}->{b}'s measurement")
        if kind not in ("link", "loop"):
            raise PoseGraphError(f"pose graph: edge kind must be 'link' or 'loop', got {kind!r}")
        if information is None:
            if sigma_xy is None or sigma_heading is None:
                raise PoseGraphError(
                    f"pose graph: edge {a}->{b} needs sigma_xy and "
                    "sigma_heading, or an information matrix"
                )
            info = information_from_sigmas(sigma_xy, sigma_heading)
        else:
            if sigma_xy is not None or sigma_heading is not None:
                raise PoseGraphError(
                    f"pose graph: edge {a}->{b}: give sigmas or an information matrix, not both"
                )
            info = _as_information(information, f"edge {a}->{b}")
        e = self._n_edges
        if e == self._ei.shape[0]:
            self._grow_edges()
        self._ei[e], self._ej[e], self._z[e], self._info[e] = ia, ib, z, info
        self._loop[e], self._active[e] = kind == "loop", True
        self._n_edges += 1
        return e

    def add_loop_closure(
        self,
        a: int,
        b: int,
        measurement: Sequence[float] | np.ndarray,
        *,
        sigma_xy: float | None = None,
        sigma_heading: float | None = None,
        information: np.ndarray | None = None,
    ) -> int:
        """:meth:`add_edge` with ``kind="loop"``: an edge the gate may reject."""
        return self.add_edge(
            a,
            b,
            measurement,
            sigma_xy=sigma_xy,
            sigma_heading=sigma_heading,
            information=information,
            kind="loop",
        )

    def remove_edge(self, edge: int) -> None:
        """Take an edge out of the problem (its id stays taken)."""
        self._edge_id(edge)
        self._deactivate(edge)

    def set_gauge(self, key: int) -> None:
        """Hold this node fixed instead of the first one."""
        self._gauge = self._node_index(key)

    @classmethod
    def from_arrays(
        cls,
        poses: np.ndarray,
        edges: np.ndarray,
        measurements: np.ndarray,
        information: np.ndarray,
        loop: np.ndarray | None = None,
        params: RelaxParams | None = None,
        gauge: int = 0,
    ) -> PoseGraph:
        """A graph in one go: poses (N, 3) keyed 0..N-1, edges (M, 2) between those keys,
        measurements (M, 3), information (M, 3, 3), loop (M,) which edges are loop closures
        (default none)."""
        poses = np.asarray(poses, dtype=np.float64)
        edges = np.asarray(edges)
        z = np.asarray(measurements, dtype=np.float64)
        info = np.asarray(information, dtype=np.float64)
        n, m = poses.shape[0], edges.shape[0]
        if poses.shape != (n, 3) or not np.all(np.isfinite(poses)):
            raise PoseGraphError(f"pose graph: poses must be finite (N, 3), got {poses.shape}")
        if edges.shape != (m, 2) or z.shape != (m, 3) or info.shape != (m, 3, 3):
            raise PoseGraphError(
                "pose graph: edges (M, 2), measurements (M, 3) and information (M, 3, 3) disagree"
            )
        if m and (edges.min() < 0 or edges.max() >= n or np.any(edges[:, 0] == edges[:, 1])):
            raise PoseGraphError(
                "pose graph: an edge refers to a missing node or to one node twice"
            )
        if not np.all(np.isfinite(z)):
            raise PoseGraphError("pose graph: measurements must be finite")
        _check_spd(info, "pose graph: information")
        g = cls(params)
        g._keys = list(range(n))
        g._index = {k: k for k in range(n)}
        g._poses = poses.copy() if n else np.empty((16, 3))
        g._ei = edges[:, 0].astype(np.int64)
        g._ej = edges[:, 1].astype(np.int64)
        g._z, g._info = z.copy(), info.copy()
        g._loop = np.zeros(m, dtype=bool) if loop is None else np.asarray(loop, dtype=bool).copy()
        if g._loop.shape != (m,):
            raise PoseGraphError(f"pose graph: loop must be (M,) = ({m},), got {g._loop.shape}")
        g._active = np.ones(m, dtype=bool)
        g._n_edges = m
        if m == 0:
            g._grow_edges()
        g.set_gauge(gauge)
        return g

    # reading ------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._keys)

    def __contains__(self, key: object) -> bool:
        return key in self._index

    @property
    def keys(self) -> tuple[int, ...]:
        """Node keys in the order they were added (the rows of :attr:`poses`)."""
        return tuple(self._keys)

    @property
    def poses(self) -> np.ndarray:
        """Current poses (N, 3), in the order of :attr:`keys` (a copy)."""
        return self._poses[: len(self._keys)].copy()

    def pose(self, key: int) -> np.ndarray:
        """Node ``key``'s current pose (3,) (a copy)."""
        return self._poses[self._node_index(key)].copy()

    @property
    def gauge(self) -> int:
        """The key of the node held fixed."""
        return self._keys[self._gauge]

    @property
    def n_edges(self) -> int:
        """Edges ever added (the ids are 0..n_edges-1; removed ones included)."""
        return self._n_edges

    @property
    def active(self) -> np.ndarray:
        """Mask (n_edges,) of the edges in the problem (not removed nor rejected)."""
        return self._active[: self._n_edges].copy()

    @property
    def loop(self) -> np.ndarray:
        """Mask (n_edges,) of the loop-closure edges."""
        return self._loop[: self._n_edges].copy()

    def edge(self, edge: int) -> tuple[int, int, np.ndarray, np.ndarray]:
        """Edge ``edge``'s node keys, measurement (3,) and information (3, 3)."""
        self._edge_id(edge)
        return (
            self._keys[self._ei[edge]],
            self._keys[self._ej[edge]],
            self._z[edge].copy(),
            self._info[edge].copy(),
        )

    def residuals(self) -> np.ndarray:
        """Every edge's residual (n_edges, 3) at the current poses, removed edges included."""
        m = self._n_edges
        x = self._poses[: len(self._keys)]
        return se2_relative(self._z[:m], se2_relative(x[self._ei[:m]], x[self._ej[:m]]))

    def edge_chi2(self) -> np.ndarray:
        """Every edge's weighted squared residual ``r^T I r`` (n_edges,), removed ones included."""
        r = self.residuals()
        return np.einsum("mi,mij,mj->m", r, self._info[: self._n_edges], r)

    def chi2(self) -> float:
        """The objective: the sum of :meth:`edge_chi2` over the active edges."""
        return float(self.edge_chi2()[self._active[: self._n_edges]].sum())

    def gate_statistics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The gate's test of every active loop closure at the current poses: edge ids (L,),
        statistics (L,) and degrees of freedom (L,), with ``params.gate_statistic``."""
        loops = self._active_loops()
        if self.params.gate_statistic == "weighted":
            return loops, self.edge_chi2()[loops], np.full(loops.shape, 3, dtype=np.int64)
        stat, dof = self._normalised_statistics(loops)
        return loops, stat, dof

    # relaxing -----------------------------------------------------------------------------------
    def relax(self, max_iterations: int | None = None) -> RelaxResult:
        """Move the poses to the least-squares optimum, starting from the current ones, then gate
        the loop closures: if any fails, the ones failing on a robust relaxation are removed, then
        any still failing one at a time, worst first, relaxing again each time.

        ``max_iterations`` overrides ``params.max_iterations`` for this call (a partial
        relaxation).
        """
        if not self._keys:
            raise PoseGraphError("pose graph: nothing to relax (no nodes)")
        iters = self.params.max_iterations if max_iterations is None else int(max_iterations)
        if iters < 1:
            raise PoseGraphError(f"pose graph: max_iterations must be >= 1, got {max_iterations}")
        n = len(self._keys)
        start = self._poses[:n].copy()
        chi2_initial = self.chi2()
        total, success, message = self._solve(iters)
        rejected: list[Rejection] = []
        p = self.params.gate_probability
        screened = False
        while p is not None:
            from scipy.stats import chi2 as chi2_dist

            loops, stat, dof = self._screened_statistics(p)
            order = _failing(stat, dof, p)
            if order.size == 0:
                break
            batch = order[:1]  # the worst
            if not screened:
                # The least-squares map may have been folded by the very closures that fail, and
                # then true closures look worst: the first time, take every closure that fails
                # on a robust relaxation instead.
                screened = True
                robust = self._robust_outliers(start, p, iters)
                if robust is not None:
                    loops, stat, dof, batch = robust
            for k in batch:
                e = int(loops[k])
                self._deactivate(e)
                rejected.append(
                    Rejection(
                        e,
                        self._keys[self._ei[e]],
                        self._keys[self._ej[e]],
                        float(stat[k]),
                        int(dof[k]),
                        float(chi2_dist.ppf(p, dof[k])),
                    )
                )
            if self._gtsam is None:
                self._poses[:n] = start  # relax again from where this call started
            it, success, message = self._solve(iters)
            total += it
        return RelaxResult(chi2_initial, self.chi2(), total, success, message, tuple(rejected))

    # internals ----------------------------------------------------------------------------------
    def _solve(self, max_iterations: int) -> tuple[int, bool, str]:
        n = len(self._keys)
        roots = self._roots()
        if self._gtsam is not None:
            est, it, ok, msg = self._gtsam.relax(self, roots, max_iterations, self.params.tolerance)
            self._poses[:n] = est
            self._poses[:n, 2] = wrap_angle(est[:, 2])
            return it, ok, msg
        prob = self._problem(roots)
        solve = _solve_gauss_newton if self.params.method == "gauss-newton" else _solve_trf
        v, it, ok, msg = solve(prob, max_iterations, self.params.tolerance)
        x = prob.unpack(v)
        x[:, 2] = wrap_angle(x[:, 2])
        self._poses[:n] = x
        return it, ok, msg

    def _problem(self, roots: np.ndarray) -> _Problem:
        n = len(self._keys)
        act = np.flatnonzero(self._active[: self._n_edges])
        fixed = np.zeros(n, dtype=bool)
        fixed[roots] = True
        return _Problem(
            self._poses[:n].copy(),
            self._ei[act],
            self._ej[act],
            self._z[act],
            self._info[act],
            fixed,
        )

    def _roots(self) -> np.ndarray:
        """The nodes held fixed: the gauge, and the first node of every part not connected to
        it."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        n = len(self._keys)
        act = np.flatnonzero(self._active[: self._n_edges])
        adj = coo_matrix((np.ones(act.size), (self._ei[act], self._ej[act])), shape=(n, n))
        _, label = connected_components(adj, directed=False)
        first = np.full(label.max() + 1, n, dtype=np.int64)
        np.minimum.at(first, label, np.arange(n))
        first[label[self._gauge]] = self._gauge
        return np.sort(first)

    def _robust_outliers(self, start: np.ndarray, p: float, iters: int):
        """The loop closures failing the gate at the robust optimum (dynamic covariance scaling on
        the loop closures, from ``start``): (loops, statistics, dof, failing ones worst first),
        or None if none fails there. The current poses are left as they were."""
        from scipy.stats import chi2 as chi2_dist

        n = len(self._keys)
        current = self._poses[:n].copy()
        self._poses[:n] = start
        prob = self._problem(self._roots())
        act = np.flatnonzero(self._active[: self._n_edges])
        mask = self._loop[act]
        v, _, _, _ = _solve_gauss_newton(
            prob, iters, self.params.tolerance, robust=(mask, float(chi2_dist.ppf(p, 3)))
        )
        x = prob.unpack(v)
        x[:, 2] = wrap_angle(x[:, 2])
        self._poses[:n] = x
        loops, stat, dof = self.gate_statistics()
        self._poses[:n] = current
        order = _failing(stat, dof, p)
        return (loops, stat, dof, order) if order.size else None

    def _active_loops(self) -> np.ndarray:
        m = self._n_edges
        return np.flatnonzero(self._active[:m] & self._loop[:m])

    def _deactivate(self, edge: int) -> None:
        if self._active[edge]:
            self._active[edge] = False
            self._removed.append(edge)

    def _screened_statistics(self, p: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`gate_statistics`, computing the normalised statistic only where it could fail.

        An edge's residual covariance C only grows as edges are added (more information shrinks
        the covariance of the estimate), so ``r^T C_then^-1 r``, with C as computed at an earlier
        test, bounds the statistic from above for as long as no edge that existed then has been
        removed. Edges whose bound is below 0.8 of the threshold pass (statistic
        NaN, 3 dof) without a solve; the margin absorbs the change of linearisation point.
        """
        loops = self._active_loops()
        if self.params.gate_statistic == "weighted" or loops.size == 0:
            return self.gate_statistics()
        from scipy.stats import chi2 as chi2_dist

        r = self.residuals()[loops]
        sqrt_info = np.transpose(np.linalg.cholesky(self._info[loops]), (0, 2, 1))
        f = np.einsum("lij,lj->li", sqrt_info, r)  # whitened residuals (L, 3)
        limit = 0.8 * float(chi2_dist.ppf(p, 3))
        exact = np.ones(loops.size, dtype=bool)
        for k, e in enumerate(loops.tolist()):
            cached = self._c_inverse.get(e)
            if cached is not None:
                c_inv, n_then, removals_then = cached
                if min(self._removed[removals_then:], default=n_then) >= n_then:
                    exact[k] = float(f[k] @ c_inv @ f[k]) > limit
        stat = np.full(loops.size, np.nan)
        dof = np.full(loops.size, 3, dtype=np.int64)
        stat[exact], dof[exact] = self._normalised_statistics(loops[exact])
        return loops, stat, dof

    def _normalised_statistics(self, loops: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``r^T C^+ r`` per loop edge, with ``C = I - W_e H^-1 W_e^T`` the covariance of its
        whitened residual (W_e its whitened Jacobian rows, H the normal matrix); directions of C
        below ``_MIN_REDUNDANCY`` are left out (and out of the degrees of freedom). Each edge's
        smallest eigenvalue of C is kept for :meth:`_screened_statistics`."""
        stat = np.zeros(loops.size)
        dof = np.zeros(loops.size, dtype=np.int64)
        if loops.size == 0:
            return stat, dof
        act = np.flatnonzero(self._active[: self._n_edges])
        pos = np.searchsorted(act, loops)  # rows of the loop edges in the problem
        prob = self._problem(self._roots())
        f = prob.fun(prob.v0)
        fl = f.reshape(-1, 3)[pos]  # (L, 3)
        q = np.zeros((loops.size, 3, 3))
        if prob.n_free:
            h, _, jw = prob.normal_equations(prob.v0, f)
            lu = _factorise(h)
            batch = 16  # SuperLU's solve slows down per column with many right-hand sides
            for s in range(0, loops.size, batch):
                idx = pos[s : s + batch]
                b = len(idx)
                w = jw[idx] * prob.valid[idx][:, None, :]  # (b, 3, 6), fixed columns zeroed
                cols = np.where(prob.valid[idx], prob.cols[idx], 0)  # (b, 6)
                rhs = np.zeros((3 * prob.n_free, 3 * b))
                for k in range(b):
                    np.add.at(rhs, (cols[k][:, None], 3 * k + np.arange(3)[None, :]), w[k].T)
                x = lu.solve(rhs)  # (F, 3b): H^-1 W_e^T
                for k in range(b):
                    q[s + k] = w[k] @ x[cols[k], 3 * k : 3 * k + 3]
        c = np.eye(3) - 0.5 * (q + np.transpose(q, (0, 2, 1)))
        lam, vec = np.linalg.eigh(c)  # (L, 3), (L, 3, 3)
        proj = np.einsum("lij,li->lj", vec, fl)
        keep = lam > _MIN_REDUNDANCY
        stat = np.where(keep, proj**2 / np.where(keep, lam, 1.0), 0.0).sum(axis=1)
        dof = keep.sum(axis=1)
        stamp = (self._n_edges, len(self._removed))
        c_inv = np.einsum("lij,lj,lkj->lik", vec, 1.0 / np.where(keep, lam, 1.0), vec)
        for k, e in enumerate(loops.tolist()):
            if dof[k] == 3:  # a partly untestable edge is always computed again
                self._c_inverse[e] = (c_inv[k], *stamp)
        return stat, dof

    def _node_index(self, key: int) -> int:
        try:
            return self._index[key]
        except (KeyError, TypeError):
            raise PoseGraphError(f"pose graph: no node {key!r}") from None

    def _edge_id(self, edge: int) -> None:
        if not (isinstance(edge, int | np.integer) and 0 <= edge < self._n_edges):
            raise PoseGraphError(f"pose graph: no edge {edge!r}")

    def _grow_edges(self) -> None:
        grow = max(16, self._ei.shape[0])
        self._ei = np.concatenate([self._ei, np.empty(grow, dtype=np.int64)])
        self._ej = np.concatenate([self._ej, np.empty(grow, dtype=np.int64)])
        self._z = np.concatenate([self._z, np.empty((grow, 3))])
        self._info = np.concatenate([self._info, np.empty((grow, 3, 3))])
        self._loop = np.concatenate([self._loop, np.empty(grow, dtype=bool)])
        self._active = np.concatenate([self._active, np.empty(grow, dtype=bool)])


def _failing(stat: np.ndarray, dof: np.ndarray, p: float) -> np.ndarray:
    """Indices of the statistics beyond the gate's ``p`` quantile, the least probable first
    (NaN statistics pass)."""
    from scipy.stats import chi2 as chi2_dist

    testable = (dof > 0) & ~np.isnan(stat)
    logsf = np.full(stat.shape, np.inf)
    logsf[testable] = chi2_dist.logsf(stat[testable], dof[testable])
    fail = np.flatnonzero(logsf < math.log1p(-p))
    return fail[np.argsort(logsf[fail], kind="stable")]


def _as_key(key: object) -> int:
    if isinstance(key, bool) or not isinstance(key, int | np.integer):
        raise PoseGraphError(f"pose graph: node keys are ints, got {key!r}")
    return int(key)


def _as_pose(value: object, what: str) -> np.ndarray:
    p = np.asarray(value, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise PoseGraphError(
            f"pose graph: {what} must be 3 finite numbers (x, y, heading), got {value!r}"
        )
    return p


def _check_spd(info: np.ndarray, what: str) -> None:
    if not np.allclose(info, np.swapaxes(info, -1, -2), rtol=1e-9, atol=0.0):
        raise PoseGraphError(f"{what} must be symmetric")
    if info.size and (not np.all(np.isfinite(info)) or np.linalg.eigvalsh(info).min() <= 0):
        raise PoseGraphError(f"{what} must be positive definite")


def _as_information(value: object, what: str) -> np.ndarray:
    info = np.asarray(value, dtype=np.float64)
    if info.shape != (3, 3):
        raise PoseGraphError(f"pose graph: {what}'s information must be (3, 3), got {info.shape}")
    _check_spd(info, f"pose graph: {what}'s information")
    return info.copy()


# synthetic graphs and their cost ----------------------------------------------------------------
def random_pose_graph(
    n_nodes: int,
    loop_fraction: float,
    seed: int,
    *,
    sigma_xy: float = 0.05,
    sigma_heading: float = 0.005,
    step: float = 1.0,
    params: RelaxParams | None = None,
) -> tuple[PoseGraph, np.ndarray]:
    """A noisy chain that wanders in a square and comes back near where it has been, with
    ``loop_fraction * n_nodes`` loop closures between nodes less than ``1.5 * step`` apart (and
    at least 20 nodes apart along the chain). Nodes start at the chained noisy links, as a robot's
    odometry would put them. Returns the graph and the true poses (N, 3)."""
    if not isinstance(n_nodes, int) or n_nodes < 2:
        raise PoseGraphError(f"n_nodes must be an int >= 2, got {n_nodes!r}")
    if not 0.0 <= loop_fraction <= 1.0:
        raise PoseGraphError(f"loop_fraction must be in [0, 1], got {loop_fraction!r}")
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    side = step * math.sqrt(n_nodes)
    truth = np.zeros((n_nodes, 3))
    truth[0] = (0.5 * side, 0.5 * side, 0.0)
    for k in range(1, n_nodes):
        th = truth[k - 1, 2] + rng.normal(0.0, 0.4)
        xy = truth[k - 1, :2] + step * np.array([math.cos(th), math.sin(th)])
        if not (0.0 <= xy[0] <= side and 0.0 <= xy[1] <= side):  # turn back at the walls
            th += math.pi
            xy = truth[k - 1, :2] + step * np.array([math.cos(th), math.sin(th)])
        truth[k] = (xy[0], xy[1], float(wrap_angle(th)))
    pairs = np.array(sorted(cKDTree(truth[:, :2]).query_pairs(1.5 * step)), dtype=np.int64)
    pairs = pairs[pairs[:, 1] - pairs[:, 0] >= 20] if pairs.size else np.zeros((0, 2), np.int64)
    n_loops = min(int(round(loop_fraction * n_nodes)), pairs.shape[0])
    loops = pairs[np.sort(rng.choice(pairs.shape[0], n_loops, replace=False))]
    sig = np.array([sigma_xy, sigma_xy, sigma_heading])

    def measure(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        z = se2_relative(truth[a], truth[b]) + rng.normal(0.0, 1.0, (a.size, 3)) * sig
        z[:, 2] = wrap_angle(z[:, 2])
        return z

    seq = np.arange(n_nodes - 1)
    z_links = measure(seq, seq + 1)
    z_loops = measure(loops[:, 0], loops[:, 1])
    initial = np.empty_like(truth)
    initial[0] = truth[0]
    for k in range(n_nodes - 1):
        initial[k + 1] = se2_compose(initial[k], z_links[k])
    info = information_from_sigmas(sigma_xy, sigma_heading)
    m = n_nodes - 1 + n_loops
    graph = PoseGraph.from_arrays(
        initial,
        np.concatenate([np.stack([seq, seq + 1], 1), loops]),
        np.concatenate([z_links, z_loops]),
        np.broadcast_to(info, (m, 3, 3)),
        loop=np.arange(m) >= n_nodes - 1,
        params=params,
    )
    return graph, truth


def relaxation_cost(
    n_nodes: int, loop_fraction: float, seed: int, *, backend: Backend = "scipy", full: bool = False
) -> float:
    """CPU seconds of one relaxation of a :func:`random_pose_graph`, gate included.

    By default the cost of one new loop closure: the graph is relaxed once (not timed), one more
    closure is added and the graph relaxed again from its estimate (timed). ``full``: the first
    relaxation, from the chained links, instead. Timed with ``time.process_time`` (every thread of
    the process, so GTSAM's threads count too, and other jobs on the machine do not).
    """
    graph, _ = random_pose_graph(n_nodes, loop_fraction, seed, params=RelaxParams(backend=backend))
    if not full:
        loops = np.flatnonzero(graph.loop)
        if loops.size == 0:
            raise PoseGraphError("relaxation_cost: the graph has no loop closure to add")
        held = int(loops[-1])
        a, b, z, info = graph.edge(held)
        graph.remove_edge(held)
        graph.relax()
        graph.add_loop_closure(a, b, z, information=info)
    t0 = time.process_time()
    graph.relax()
    return time.process_time() - t0
