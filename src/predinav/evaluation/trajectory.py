"""Planar trajectories: TUM files, SE(2) alignment, ATE and RPE, computed the way evo computes them.

A :class:`Trajectory` is N timestamped planar poses (x, y, yaw). It is written and read as a TUM
file (``t x y z qx qy qz qw`` per line, z = 0, the yaw as a quaternion about z) so that standard
tools (evo, the TUM RGB-D and KITTI scripts) can score our runs.

How the metrics are computed (and how to get the same numbers from evo 1.38):

ATE (:func:`ate`)
    The estimate is aligned to the reference by the least-squares rigid motion of the plane
    (Umeyama 1991 / Kabsch in 2-D, :func:`align_se2`; no scale unless asked) over the positions of
    all associated poses; ATE RMSE is ``sqrt(mean |p_ref - (R p_est + t)|^2)``.
    evo: ``evo_ape tum ref.tum est.tum --align`` (``--correct_scale`` for ``with_scale=True``),
    statistic ``rmse``.

RPE (:func:`rpe`)
    Pairs (i, j) of poses ``delta`` apart in distance travelled along the *reference* path: for
    every start i (``all_pairs=True``, KITTI-like), j is the later pose whose path distance from i
    is closest to ``delta``, kept when it is within ``rel_tol * delta`` of it (evo's
    ``filter_pairs_by_path``); with ``all_pairs=False``, consecutive non-overlapping segments.
    For each pair the relative pose error is ``E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` (TUM RGB-D
    benchmark notation: Q reference, P estimate, poses in SE(2)); its translation error is
    ``|t(E)|`` and its rotation error ``|angle(E)|``. We report
    ``rpe_trans_pct = 100 * mean(|t(E)|) / delta`` (percent of the distance travelled; "per 10 m"
    when delta = 10 m) and ``rpe_rot_deg_per_m = mean(|angle(E)| in degrees) / delta``.
    KITTI divides each pair by its own segment length instead of delta; with evo's tolerance the
    two differ by at most ``rel_tol`` (10 %). RPE needs no alignment (it is invariant to a rigid
    motion of either trajectory).
    evo: ``evo_rpe tum ref.tum est.tum --delta 10 --delta_unit m --all_pairs
    --pairs_from_reference`` gives ``mean`` = ``rpe_trans_pct * delta / 100``; add
    ``--pose_relation angle_deg`` for the rotation (``mean`` = ``rpe_rot_deg_per_m * delta``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from predinav.errors import PredinavError


class TrajectoryError(PredinavError, ValueError):
    """A trajectory or trajectory file is malformed, or two trajectories cannot be compared."""


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped into [-pi, pi)."""
    return (np.asarray(angle, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi


# -------------------------------------------------------------------------------------------------
# SE(2) poses as (..., 3) arrays (x, y, yaw)
# -------------------------------------------------------------------------------------------------
def se2_compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The poses ``a * b`` (b expressed in a's frame), broadcasting over leading axes."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap_angle(a[..., 2] + b[..., 2])], axis=-1)


def se2_inverse(a: np.ndarray) -> np.ndarray:
    """The inverse poses ``a^-1``."""
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -(c * a[..., 0] + s * a[..., 1])
    y = -(-s * a[..., 0] + c * a[..., 1])
    return np.stack([x, y, wrap_angle(-a[..., 2])], axis=-1)


def se2_relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The relative poses ``a^-1 * b`` (b seen from a)."""
    return se2_compose(se2_inverse(a), b)


# -------------------------------------------------------------------------------------------------
# Trajectory
# -------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Trajectory:
    """Timestamped planar poses: ``t`` (N,) s, strictly increasing; ``poses`` (N, 3) x, y, yaw.

    Lengths are in whatever unit the poses use (metres for real logs, BU in the simulator).
    Validated when built; the arrays are read-only.
    """

    t: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        poses = np.asarray(self.poses, dtype=np.float64)
        if poses.size == 0:
            poses = poses.reshape(0, 3)
        if t.ndim != 1:
            raise TrajectoryError(f"timestamps must be 1-D, got shape {t.shape}")
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise TrajectoryError(f"poses must have shape (N, 3) (x, y, yaw), got {poses.shape}")
        if poses.shape[0] != t.shape[0]:
            raise TrajectoryError(f"{t.shape[0]} timestamps but {poses.shape[0]} poses")
        if not np.all(np.isfinite(t)):
            raise TrajectoryError(f"timestamp {int(np.flatnonzero(~np.isfinite(t))[0])} is not "
                                  "finite")
        if not np.all(np.isfinite(poses)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(poses), axis=1))[0])
            raise TrajectoryError(f"pose {bad} is not finite: {poses[bad].tolist()}")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise TrajectoryError(
                f"timestamps must increase strictly: t[{bad}] = {t[bad]!r} after {t[bad - 1]!r}"
            )
        poses = poses.copy()
        poses[:, 2] = wrap_angle(poses[:, 2])
        t = np.ascontiguousarray(t)
        t.flags.writeable = False
        poses.flags.writeable = False
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "poses", poses)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def xy(self) -> np.ndarray:
        """Positions (N, 2)."""
        return self.poses[:, :2]

    @property
    def yaw(self) -> np.ndarray:
        """Headings (N,) in [-pi, pi)."""
        return self.poses[:, 2]

    @property
    def distances(self) -> np.ndarray:
        """Distance travelled from the first pose to each pose (N,)."""
        return accumulated_distances(self.xy)

    @property
    def path_length(self) -> float:
        """Total distance travelled."""
        return float(self.distances[-1]) if len(self) else 0.0

    def transformed(self, angle: float, offset: np.ndarray | tuple[float, float],
                    scale: float = 1.0) -> Trajectory:
        """The trajectory moved by ``p -> scale * R(angle) p + offset`` (headings + angle)."""
        c, s = math.cos(angle), math.sin(angle)
        rot = np.array([[c, -s], [s, c]])
        xy = scale * self.xy @ rot.T + np.asarray(offset, dtype=np.float64).reshape(2)
        return Trajectory(self.t, np.column_stack([xy, self.yaw + angle]))

    def subset(self, index: np.ndarray | slice) -> Trajectory:
        """The poses selected by an index, a mask or a slice."""
        return Trajectory(self.t[index], self.poses[index])


def accumulated_distances(xy: np.ndarray) -> np.ndarray:
    """Cumulative path length (N,) along positions (N, 2) (evo's ``accumulated_distances``)."""
    xy = np.asarray(xy, dtype=np.float64)
    if xy.shape[0] == 0:
        return np.zeros(0)
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(xy[:-1] - xy[1:], axis=1))))


# -------------------------------------------------------------------------------------------------
# TUM files
# -------------------------------------------------------------------------------------------------
def yaw_to_quaternion(yaw: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) as (qx, qy, qz, qw) of rotations by ``yaw`` about z, with qw >= 0."""
    half = 0.5 * wrap_angle(yaw)
    return np.column_stack([np.zeros_like(half), np.zeros_like(half), np.sin(half), np.cos(half)])


def quaternion_to_yaw(q: np.ndarray) -> np.ndarray:
    """The yaw (N,) of quaternions (N, 4) given as (qx, qy, qz, qw)."""
    qx, qy, qz, qw = np.asarray(q, dtype=np.float64).T
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def write_tum(path: str | PathLike[str], traj: Trajectory, header: str | None = None) -> Path:
    """Write ``traj`` as a TUM trajectory file (z = 0); returns the path.

    ``header`` (optional) is written as ``#`` comment lines first. Values are written with 9
    significant decimals (timestamps with 9 decimals too), enough to round-trip to 1e-9.
    """
    path = Path(path)
    q = yaw_to_quaternion(traj.yaw)
    rows = np.column_stack([traj.t, traj.xy, np.zeros(len(traj)), q])
    lines = []
    if header:
        lines.extend(f"# {h}" for h in header.splitlines())
    lines.extend(
        f"{r[0]:.9f} {r[1]:.9f} {r[2]:.9f} {r[3]:.9f} {r[4]:.9f} {r[5]:.9f} {r[6]:.9f} {r[7]:.9f}"
        for r in rows
    )
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_tum(path: str | PathLike[str], planar_tolerance: float = 1e-6) -> Trajectory:
    """Read a TUM trajectory file into a planar :class:`Trajectory`.

    Blank lines and ``#`` comments are skipped. A line that does not hold 8 numbers, a quaternion
    that is not of unit norm (to 1e-3), or, unless ``planar_tolerance`` is None, a pose that is not
    planar (|z|, |qx|, |qy| above the tolerance) raises :class:`TrajectoryError` naming the file
    and line.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TrajectoryError(f"{path}: cannot read trajectory file: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise TrajectoryError(f"{path}: not a text (TUM) trajectory file") from exc
    rows: list[list[float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = stripped.replace(",", " ").split()
        where = f"{path}:{number}"
        if len(fields) != 8:
            raise TrajectoryError(
                f"{where}: expected 8 values 't x y z qx qy qz qw', got {len(fields)}"
            )
        try:
            row = [float(f) for f in fields]
        except ValueError as exc:
            raise TrajectoryError(f"{where}: not a number ({exc})") from exc
        if not all(math.isfinite(v) for v in row):
            raise TrajectoryError(f"{where}: non-finite value")
        norm = math.sqrt(sum(v * v for v in row[4:8]))
        if abs(norm - 1.0) > 1e-3:
            raise TrajectoryError(f"{where}: quaternion norm {norm:.6f} is not 1")
        if planar_tolerance is not None and max(abs(row[3]), abs(row[4] / norm),
                                                abs(row[5] / norm)) > planar_tolerance:
            raise TrajectoryError(
                f"{where}: pose is not planar (z = {row[3]}, qx = {row[4]}, qy = {row[5]}); "
                "predinav trajectories are 2-D"
            )
        if rows and row[0] <= rows[-1][0]:
            raise TrajectoryError(
                f"{where}: timestamp {fields[0]} does not increase (previous {rows[-1][0]!r})"
            )
        rows.append(row)
    if not rows:
        raise TrajectoryError(f"{path}: no pose in trajectory file")
    arr = np.asarray(rows)
    q = arr[:, 4:8] / np.linalg.norm(arr[:, 4:8], axis=1, keepdims=True)
    return Trajectory(arr[:, 0], np.column_stack([arr[:, 1:3], quaternion_to_yaw(q)]))


def associate(ref: Trajectory, est: Trajectory, max_dt: float = 0.01) -> tuple[
        Trajectory, Trajectory]:
    """The poses of ``ref`` and ``est`` whose timestamps match within ``max_dt`` (s), in order.

    Each estimated pose is matched to the nearest reference timestamp (evo's
    ``associate_trajectories`` does the same with its ``t_max_diff``). Raises when nothing matches.
    """
    if len(ref) == 0 or len(est) == 0:
        raise TrajectoryError("cannot associate an empty trajectory")
    k = np.clip(np.searchsorted(ref.t, est.t), 1, len(ref) - 1) if len(ref) > 1 else np.zeros(
        len(est), dtype=np.intp)
    if len(ref) > 1:
        left_closer = np.abs(est.t - ref.t[k - 1]) <= np.abs(ref.t[k] - est.t)
        k = np.where(left_closer, k - 1, k)
    ok = np.abs(ref.t[k] - est.t) <= max_dt
    _, first = np.unique(k[ok], return_index=True)  # one estimate per reference pose
    est_idx = np.flatnonzero(ok)[first]
    if est_idx.size == 0:
        raise TrajectoryError(f"no timestamps of the two trajectories match within {max_dt} s")
    return ref.subset(k[est_idx]), est.subset(est_idx)


def _check_pair(ref: Trajectory, est: Trajectory) -> None:
    if len(ref) != len(est):
        raise TrajectoryError(
            f"reference has {len(ref)} poses, estimate {len(est)}: associate() them first"
        )
    if len(ref) < 2:
        raise TrajectoryError("need at least 2 associated poses")


# -------------------------------------------------------------------------------------------------
# Alignment and ATE
# -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Alignment:
    """A similarity of the plane ``p -> scale * R(angle) p + offset`` (scale 1 for SE(2))."""

    angle: float
    offset: tuple[float, float]
    scale: float = 1.0

    def apply(self, traj: Trajectory) -> Trajectory:
        """``traj`` moved by this alignment."""
        return traj.transformed(self.angle, self.offset, self.scale)


def align_se2(source_xy: np.ndarray, target_xy: np.ndarray, with_scale: bool = False
              ) -> Alignment:
    """The least-squares rigid motion (and scale) taking ``source_xy`` (N, 2) onto ``target_xy``.

    Umeyama (1991), in 2-D: minimises ``sum |target - (s R source + t)|^2`` over rotations R (no
    reflection), translations t and, when ``with_scale``, scales s.
    """
    src = np.asarray(source_xy, dtype=np.float64)
    dst = np.asarray(target_xy, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 2:
        raise TrajectoryError(f"alignment needs two (N, 2) arrays, got {src.shape}, {dst.shape}")
    if src.shape[0] < 2:
        raise TrajectoryError("alignment needs at least 2 positions")
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - mu_s, dst - mu_d
    cov = b.T @ a / src.shape[0]  # (2, 2)
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(2)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[1, 1] = -1.0
    rot = u @ sign @ vt
    scale = 1.0
    if with_scale:
        var = float(np.mean(np.sum(a * a, axis=1)))
        if var == 0.0:
            raise TrajectoryError("cannot estimate a scale: the source positions coincide")
        scale = float(np.trace(np.diag(d) @ sign) / var)
    offset = mu_d - scale * rot @ mu_s
    return Alignment(float(math.atan2(rot[1, 0], rot[0, 0])), (float(offset[0]), float(offset[1])),
                     scale)


@dataclass(frozen=True)
class AteResult:
    """Absolute trajectory error after alignment: per-pose errors and their statistics."""

    errors: np.ndarray
    alignment: Alignment
    aligned: Trajectory

    @property
    def rmse(self) -> float:
        return float(np.sqrt(np.mean(self.errors**2)))

    @property
    def mean(self) -> float:
        return float(np.mean(self.errors))

    @property
    def max(self) -> float:
        return float(np.max(self.errors))


def ate(ref: Trajectory, est: Trajectory, align: bool = True, with_scale: bool = False
        ) -> AteResult:
    """ATE of associated trajectories (same length, pose i with pose i), after SE(2) alignment."""
    _check_pair(ref, est)
    alignment = align_se2(est.xy, ref.xy, with_scale) if align else Alignment(0.0, (0.0, 0.0))
    aligned = alignment.apply(est)
    errors = np.linalg.norm(ref.xy - aligned.xy, axis=1)
    return AteResult(errors, alignment, aligned)


# -------------------------------------------------------------------------------------------------
# RPE
# -------------------------------------------------------------------------------------------------
def segment_pairs(xy: np.ndarray, delta: float, rel_tol: float = 0.1,
                  all_pairs: bool = True) -> np.ndarray:
    """Index pairs (M, 2) of poses ``delta`` apart along a path (evo's ``filter_pairs_by_path``).

    ``xy`` (N, 2) are the path's positions. With ``all_pairs``, for each i the j > i
    whose ``distances[j] - distances[i]`` is closest to delta (the first such j on ties), kept when
    within ``rel_tol * delta``; otherwise consecutive segments each at least delta long.
    """
    xy = np.asarray(xy, dtype=np.float64)
    d = accumulated_distances(xy)
    if delta <= 0:
        raise TrajectoryError(f"RPE segment length delta must be > 0, got {delta}")
    n = d.shape[0]
    if n < 2:
        return np.zeros((0, 2), dtype=np.intp)
    if not all_pairs:
        ids = [0]
        current = 0.0
        steps = np.linalg.norm(xy[1:] - xy[:-1], axis=1)  # path increments
        for i in range(1, n):
            current += float(steps[i - 1])
            if current >= delta:
                ids.append(i)
                current = 0.0
        return np.array(list(zip(ids, ids[1:], strict=False)), dtype=np.intp).reshape(-1, 2)
    i = np.arange(n - 1)
    target = d[i] + delta
    above = np.searchsorted(d, target, side="left")  # first index with d >= d_i + delta
    above = np.maximum(above, i + 1)
    below = above - 1  # last index with d < d_i + delta (when > i)
    above_c = np.minimum(above, n - 1)
    err_above = np.abs((d[above_c] - d[i]) - delta)
    err_below = np.abs((d[below] - d[i]) - delta)
    use_below = (below > i) & ((err_below <= err_above) | (above >= n))
    # among equal distances (a pose that did not move), evo's argmin takes the first index
    below_first = np.maximum(np.searchsorted(d, d[below], side="left"), i + 1)
    j = np.where(use_below, below_first, above_c)
    err = np.where(use_below, err_below, err_above)
    keep = (j > i) & (err <= rel_tol * delta)
    return np.column_stack([i[keep], j[keep]]).astype(np.intp)


@dataclass(frozen=True)
class RpeResult:
    """Relative pose errors over segments of length ``delta`` (see the module docstring)."""

    delta: float
    pairs: np.ndarray
    trans_errors: np.ndarray
    rot_errors: np.ndarray  # radians

    @property
    def trans_pct(self) -> float:
        """Mean translation error as a percentage of the segment length delta."""
        return float(100.0 * np.mean(self.trans_errors) / self.delta)

    @property
    def rot_deg_per_m(self) -> float:
        """Mean rotation error in degrees per unit of distance travelled (deg/m for metres)."""
        return float(np.degrees(np.mean(self.rot_errors)) / self.delta)

    @property
    def trans_rmse(self) -> float:
        return float(np.sqrt(np.mean(self.trans_errors**2)))


def rpe(ref: Trajectory, est: Trajectory, delta: float = 10.0, rel_tol: float = 0.1,
        all_pairs: bool = True) -> RpeResult:
    """RPE of associated trajectories over reference path segments of length ``delta``.

    Raises :class:`TrajectoryError` when the reference is shorter than one segment.
    """
    _check_pair(ref, est)
    pairs = segment_pairs(ref.xy, delta, rel_tol, all_pairs)
    if pairs.shape[0] == 0:
        raise TrajectoryError(
            f"no pair of poses {delta} apart along the reference path "
            f"(path length {ref.path_length:.3f}): use a shorter RPE segment"
        )
    i, j = pairs[:, 0], pairs[:, 1]
    q_rel = se2_relative(ref.poses[i], ref.poses[j])
    p_rel = se2_relative(est.poses[i], est.poses[j])
    e = se2_relative(q_rel, p_rel)
    return RpeResult(float(delta), pairs, np.hypot(e[:, 0], e[:, 1]), np.abs(e[:, 2]))


def trajectory_errors(ref: Trajectory, est: Trajectory, delta: float = 10.0) -> dict[str, float]:
    """The three figures of our JSON reports: ``rpe_trans_pct``, ``rpe_rot_deg_per_m`` and
    ``ate_rmse_m`` (the ATE RMSE in the trajectories' length unit, after SE(2) alignment)."""
    r = rpe(ref, est, delta)
    return {
        "rpe_trans_pct": r.trans_pct,
        "rpe_rot_deg_per_m": r.rot_deg_per_m,
        "ate_rmse_m": ate(ref, est).rmse,
    }
