"""The MIT Killian Court laser log (2002), as shipped by the ``rtb-data`` package.

``rtbdata/data/killian.g2o.zip`` holds one g2o file, ``killian.g2o``: 3,873 ``VERTEX_SE2``
(the corrected poses, one per scan), each followed by its ``ROBOTLASER1`` scan (180 beams from
-90 to +89 degrees at 1 degree, 50 m maximum range, no remissions; the laser pose equals the
vertex), then 3,872 sequential ``EDGE_SE2`` (vertex k to k+1: the odometry, probably already
scan-matched) and 1,115 loop-closure edges. The scans span 7,673 s and the path about 1.9 km.

What :func:`load_killian` makes of it (:class:`KillianLog`):

- the scans, their timestamps (the log's Unix times, s);
- ``reference``: the least-squares optimum of the log's own pose graph (all vertices and edges,
  the vertices as initial guess, vertex 0 fixed; :func:`predinav.sensors.g2o.optimize`), cached
  on disk, keyed by a hash of the file; it stays within 2 cm of the vertices;
- ``odometry``: the sequential edges chained from vertex 0;
- ``odometry_steps`` and ``odometry_information``: those edges themselves, and
  :meth:`KillianLog.self_motion` each as the :class:`~predinav.self_motion.SelfMotion` from the
  previous scan (the self-motion input of the model);
- ``loop_edges``: the scan index pairs of the other edges.

With ``scans=N`` only the first N scans are kept (their reference poses are those of the whole
graph's optimum; the odometry and loop edges are cut to them): tests use a few hundred scans, cut
at run time.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Literal

import numpy as np

from predinav.errors import DatasetError
from predinav.evaluation.trajectory import Trajectory
from predinav.self_motion import SelfMotion
from predinav.sensors.g2o import G2oFile, optimize, parse_g2o
from predinav.sensors.scan import RangeScan

PACKAGE = "rtbdata"
RESOURCE = ("data", "killian.g2o.zip")
MEMBER = "killian.g2o"
CACHE_VERSION = 2
"""Bump when the reference computation changes, so that old cache files are not reused."""


def default_cache_dir() -> Path:
    """Where computed references are cached: ``$XDG_CACHE_HOME/predinav`` or ``~/.cache/predinav``.

    The cache only saves time: an entry is keyed by the file's hash, the solver and
    ``CACHE_VERSION``, so it never changes a result.
    """
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "predinav"


def killian_path() -> Path:
    """The path of ``killian.g2o.zip`` in the installed ``rtb-data`` package."""
    from importlib import resources

    try:
        root = resources.files(PACKAGE)
    except ModuleNotFoundError as exc:
        raise DatasetError(
            "the MIT Killian Court log comes with the rtb-data package: "
            "pip install rtb-data (or pip install 'predinav[data]')"
        ) from exc
    path = Path(str(root.joinpath(*RESOURCE)))
    if not path.is_file():
        raise DatasetError(
            f"rtb-data is installed but has no {'/'.join(RESOURCE)} ({path}): "
            "reinstall it with pip install --force-reinstall rtb-data"
        )
    return path


def read_g2o_bytes(path: str | PathLike[str]) -> bytes:
    """The bytes of the g2o file at ``path`` (a ``.g2o`` file or a zip holding one)."""
    path = Path(path)
    try:
        if zipfile.is_zipfile(path):
            with zipfile.ZipFile(path) as z:
                names = [n for n in z.namelist()
                         if n.endswith(".g2o") and not n.startswith("__MACOSX")]
                if not names:
                    raise DatasetError(f"{path}: no .g2o file in the zip")
                return z.read(names[0])
        return path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except zipfile.BadZipFile as exc:
        raise DatasetError(f"{path}: corrupt zip file ({exc})") from exc


@dataclass(frozen=True, eq=False)
class KillianLog:
    """The scans of the log with its reference, odometry and loop closures (see module doc).

    ``angles`` (B,) beam bearings; ``ranges`` (N, B); ``timestamps`` (N,) s; ``vertices`` (N, 3)
    the poses of the file; ``reference`` and ``odometry`` trajectories (N poses, metres);
    ``loop_edges`` (M, 2) scan index pairs (i < j); ``odometry_steps`` (N-1, 3) the sequential
    edge from scan k to k + 1 (the pose of k + 1 in the frame of k) and ``odometry_information``
    (N-1, 3, 3) its information matrix.
    """

    angles: np.ndarray
    ranges: np.ndarray
    max_range: float
    timestamps: np.ndarray
    vertices: np.ndarray
    reference: Trajectory
    odometry: Trajectory
    loop_edges: np.ndarray
    source: str
    odometry_steps: np.ndarray
    odometry_information: np.ndarray

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    def scan(self, i: int) -> RangeScan:
        """Scan i as a :class:`RangeScan`."""
        return RangeScan(self.angles, self.ranges[i], self.max_range, float(self.timestamps[i]))

    @property
    def scans(self) -> list[RangeScan]:
        """Every scan, in order."""
        return [self.scan(i) for i in range(len(self))]

    def self_motion(self, k: int) -> SelfMotion | None:
        """The odometry's movement from scan k - 1 to scan k in the frame of k - 1 (metres,
        radians), None for the first scan.

        The deviations are the marginal ones of the edge's covariance, the inverse of its
        information matrix: ``sigma_i = sqrt((I^-1)_ii)``. The log gives every sequential edge
        ``I = diag(500, 500, 5000)``: 0.045 m along and across, 0.014 rad (0.81 deg) in turn. The
        correlations (zero in this log) are dropped: a SelfMotion carries deviations only.
        """
        n = len(self)
        if not -n <= k < n:
            raise IndexError(f"scan {k} out of range for a log of {n} scans")
        k = k % n
        if k == 0:
            return None
        dx, dy, dth = (float(v) for v in self.odometry_steps[k - 1])
        cov = np.linalg.inv(self.odometry_information[k - 1])
        sf, sl, st = (float(v) for v in np.sqrt(np.diag(cov)))
        return SelfMotion(forward=dx, lateral=dy, turn=dth, sigma_forward=sf, sigma_lateral=sl,
                          sigma_turn=st)

    @property
    def self_motions(self) -> list[SelfMotion | None]:
        """:meth:`self_motion` of every scan, in order (None first)."""
        return [self.self_motion(k) for k in range(len(self))]

    @property
    def duration(self) -> float:
        """Seconds from the first scan to the last."""
        return float(self.timestamps[-1] - self.timestamps[0])

    @property
    def reference_deviation(self) -> np.ndarray:
        """Distance (N,) between each reference pose and the file's vertex."""
        return np.linalg.norm(self.reference.xy - self.vertices[:, :2], axis=1)


def _reference(g2o: G2oFile, digest: str, method: str, cache_dir: Path | None) -> np.ndarray:
    """The optimum of the whole pose graph, from the cache when it is there."""
    graph = g2o.graph
    n = graph.ids.shape[0]
    cache_file = None
    if cache_dir is not None:
        cache_file = cache_dir / f"killian-ref-v{CACHE_VERSION}-{digest[:16]}-{method}.npy"
        if cache_file.is_file():
            try:
                poses = np.load(cache_file, allow_pickle=False)
            except (OSError, ValueError):
                poses = None  # unreadable cache entry: recompute and overwrite it
            if poses is not None and poses.shape == (n, 3) and np.all(np.isfinite(poses)):
                return poses
    result = optimize(graph, method=method)  # type: ignore[arg-type]
    if not result.success:
        raise DatasetError(f"Killian reference: the pose graph solver did not converge "
                           f"({result.message})")
    if cache_file is not None:
        try:
            cache_dir.mkdir(parents=True, exist_ok=True)
            tmp = cache_file.with_suffix(f".tmp{os.getpid()}.npy")
            np.save(tmp, result.poses)
            os.replace(tmp, cache_file)
        except OSError as exc:
            raise DatasetError(f"cannot write the reference cache {cache_file}: {exc}") from exc
    return result.poses


def load_killian(scans: int | None = None, path: str | PathLike[str] | None = None,
                 cache_dir: str | PathLike[str] | None | Literal[False] = None,
                 method: Literal["trf", "gauss-newton"] = "trf") -> KillianLog:
    """Load the Killian Court log (from rtb-data unless ``path`` is given).

    ``scans``: keep the first N scans only. ``cache_dir``: where the reference is cached
    (default :func:`default_cache_dir`; ``False`` disables the cache). ``method``: the pose graph
    solver (see :func:`predinav.sensors.g2o.optimize`).
    """
    src = Path(path) if path is not None else killian_path()
    data = read_g2o_bytes(src)
    digest = hashlib.sha256(data).hexdigest()
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{src}: not a text g2o file") from exc
    g2o = parse_g2o(text.splitlines(), str(src))
    graph = g2o.graph
    n_all = graph.ids.shape[0]
    if len(g2o.lasers) != n_all or not np.array_equal(g2o.laser_vertex, np.arange(n_all)):
        raise DatasetError(f"{src}: expected one ROBOTLASER1 scan after each of the {n_all} "
                           f"vertices, found {len(g2o.lasers)} scans")
    n = n_all if scans is None else int(scans)
    if not 2 <= n <= n_all:
        raise DatasetError(f"scans must be between 2 and {n_all}, got {scans}")
    lasers = g2o.lasers[:n]
    first = lasers[0].scan
    for k, msg in enumerate(lasers):
        if msg.scan.angles.shape != first.angles.shape or msg.scan.max_range != first.max_range:
            raise DatasetError(f"{src}: scan {k} has a different beam layout from scan 0")
        if np.abs(msg.laser_pose[:2] - graph.poses[k, :2]).max() > 1e-3:
            raise DatasetError(f"{src}: scan {k}'s laser pose is not at its vertex")
    ranges = np.stack([m.scan.ranges for m in lasers])
    timestamps = np.array([m.scan.timestamp for m in lasers])
    if cache_dir is False:
        cdir = None
    else:
        cdir = default_cache_dir() if cache_dir is None else Path(cache_dir)
    ref = _reference(g2o, digest, method, cdir)[:n]
    sub = graph.subgraph(n)
    odo = sub.chain()
    steps, info = sub.sequential_steps()
    loops = sub.edges[~sub.sequential]
    loops = np.sort(loops, axis=1)
    return KillianLog(
        angles=first.angles, ranges=ranges, max_range=first.max_range, timestamps=timestamps,
        vertices=graph.poses[:n].copy(), reference=Trajectory(timestamps, ref),
        odometry=Trajectory(timestamps, odo), loop_edges=loops, source=str(src),
        odometry_steps=steps, odometry_information=info,
    )
