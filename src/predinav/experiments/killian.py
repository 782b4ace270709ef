"""Issue 7: the navigation model on the MIT Killian Court laser log, from the scans alone.

Each scan becomes a context (:func:`predinav.sensors.scan_to_context`); the Navigator sees only
those contexts (no odometry, no poses). For evaluation only, the model's local estimates (pose in
the active place cell's frame) are chained into a global trajectory through the navigation
graph's edges from the first place cell, anchored at the reference pose of the first scan
(:class:`predinav.evaluation.global_estimate.GlobalEstimator`), with the final graph. The
"online" trajectory chains, instead, each place cell to the one it was created from, at creation:
what the model's own dead reckoning said at the time (loop closures make it jump back).

Loop closures: a RECOGNISED event at scan k, linking place cell c, claims that the agent is at
the recognised position in c's frame; the scan j < k localised in c whose estimated position is
nearest to that claim is the scan the model matched. The closure (j, k) is true when the
reference positions of the two scans are within ``closure_distance`` (2 m, issue 7). Recall: the
fraction of the log's loop edges (a, b) joined by a true closure (j, k) whose scans lie within
``closure_distance`` of a and b (in either order).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np

from predinav.errors import DatasetError
from predinav.evaluation.trajectory import Trajectory, associate, trajectory_errors
from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    HeadDirectionParams,
    NavigatorParams,
    PlaceCellParams,
)
from predinav.sensors.killian import KillianLog, load_killian
from predinav.sensors.scan import ScanContextParams

ProgressFn = Callable[[int, int], None]


def building_params(spacing: float = 0.3) -> NavigatorParams:
    """The model's parameters for a building, lengths in metres.

    The block world's lengths (BU) become metres; the real robot moves about 0.5 m and turns up to
    35 degrees between two scans (the simulated agent: 0.1 BU and 5 degrees per step), so the
    heading search window is widened to 40 degrees; a laser's far hits are metric (no tanh), so
    the context update takes cues up to 10 m.
    """
    hd = HeadDirectionParams(tracking_window_deg=40.0)
    grid = GridModuleParams(spacing=spacing, alpha_prime=spacing * 4.0 / 3.0)
    pc = PlaceCellParams(alpha=5.0 * spacing, update_max_distance=10.0, merge_radius=spacing)
    graph = GraphParams(drift_bound=5.0 * spacing, overlap_radius=spacing * 5.0 / 3.0)
    return NavigatorParams(head_direction=hd, place_cell=pc, grid_modules=(grid,), graph=graph)


@dataclass(frozen=True)
class KillianConfig:
    """What ``predinav dataset killian`` runs."""

    scans: int | None = None
    """Use the first N scans only (None: the whole log, 3,873 scans)."""
    params: NavigatorParams = field(default_factory=building_params)
    scan: ScanContextParams = field(default_factory=ScanContextParams)
    rpe_delta: float = 10.0
    """Segment length (m) of the RPE (issue 7: per 10 m travelled)."""
    closure_distance: float = 2.0
    """A found loop closure is true when the reference poses of its scans are this close (m)."""
    cache_dir: str | None = None
    """Where the reference trajectory is cached (None: the user cache folder)."""

    def to_dict(self) -> dict:
        from dataclasses import asdict

        return {
            "scans": self.scans,
            "rpe_delta_m": self.rpe_delta,
            "closure_distance_m": self.closure_distance,
            "scan_to_context": asdict(self.scan),
            "model": self.params.to_dict(),
        }


@dataclass(frozen=True, eq=False)
class KillianResult:
    """What a run produced. Trajectories in metres, in the log's world frame."""

    config: KillianConfig
    log: KillianLog
    estimate: Trajectory
    """The model's global trajectory through the final graph (scans with an estimate)."""
    estimate_online: Trajectory
    """The model's online global trajectory (creation chain, see the module docstring)."""
    place_cells: dict[int, np.ndarray]
    """World position (2,) of each place cell connected to the first one (final graph)."""
    edges: list[tuple[int, int]]
    closures: np.ndarray
    """Found loop closures (F, 2) as scan index pairs (j, k), j < k."""
    closure_true: np.ndarray
    """(F,) whether each found closure is true."""
    recall: float
    no_estimate: int
    """Scans for which the model reported no estimate (its own lost-track signal)."""
    seconds: float
    """Wall time of the model: scans to contexts and Navigator steps (not loading, not scoring)."""

    @property
    def realtime_factor(self) -> float:
        return self.log.duration / self.seconds if self.seconds > 0 else float("inf")

    def summary(self) -> dict:
        """``killian.json``: the keys of issue 7, then details."""
        ref = self.log.reference
        model = _errors(ref, self.estimate, self.config.rpe_delta)
        online = _errors(ref, self.estimate_online, self.config.rpe_delta)
        odo = _errors(ref, self.log.odometry, self.config.rpe_delta)
        found = int(self.closures.shape[0])
        tp = int(self.closure_true.sum())
        model["loop_closures"] = {
            "found": found,
            "true_positive": tp,
            "precision": tp / found if found else None,
            "recall": self.recall,
        }
        dev = self.log.reference_deviation
        return {
            "scans": len(self.log),
            "place_cells": len(self.place_cells),
            "seconds": self.seconds,
            "realtime_factor": self.realtime_factor,
            "model": model,
            "odometry": odo,
            "model_online": online,
            "no_estimate_scans": self.no_estimate,
            "estimated_scans": len(self.estimate),
            "log": {
                "duration_s": self.log.duration,
                "path_length_m": ref.path_length,
                "loop_edges": int(self.log.loop_edges.shape[0]),
                "reference_vs_vertices_max_m": float(dev.max()),
                "reference_vs_vertices_mean_m": float(dev.mean()),
                "source": self.log.source,
            },
            "config": self.config.to_dict(),
        }


def _errors(ref: Trajectory, est: Trajectory, delta: float) -> dict:
    """The three figures; None where they cannot be computed (too few estimated scans)."""
    from predinav.evaluation.trajectory import TrajectoryError

    try:
        r, e = associate(ref, est, max_dt=1e-3)
        return trajectory_errors(r, e, delta)
    except TrajectoryError as exc:
        return {"rpe_trans_pct": None, "rpe_rot_deg_per_m": None, "ate_rmse_m": None,
                "error": str(exc)}


def run(config: KillianConfig | None = None, log: KillianLog | None = None,
        progress: ProgressFn | None = None) -> KillianResult:
    """Run the model on the log's scans (``log`` is loaded from rtb-data unless given)."""
    from predinav.evaluation.global_estimate import GlobalEstimator
    from predinav.model.navigator import Event, Navigator
    from predinav.sensors.adapter import scan_to_context

    config = config or KillianConfig()
    if log is None:
        log = load_killian(scans=config.scans, cache_dir=config.cache_dir)
    elif config.scans is not None and config.scans != len(log):
        raise DatasetError(f"config.scans = {config.scans} but the log given has {len(log)} scans")
    n = len(log)
    nav = Navigator(config.params)
    local = np.full((n, 3), np.nan)  # (n, 3) pose in the active place cell's frame
    cell = np.full(n, -1, dtype=np.int64)
    online = np.full((n, 3), np.nan)
    recognised: list[tuple[int, int]] = []  # (scan k, place cell c)
    cell_online: dict[int, np.ndarray] = {}  # place cell -> position in the first cell's frame
    no_estimate = 0
    t0 = time.perf_counter()
    elapsed_eval = 0.0
    for k in range(n):
        ctx = scan_to_context(log.scan(k), config.scan)
        est = nav.step(ctx)
        t1 = time.perf_counter()
        if Event.NO_ESTIMATE in est.events:
            no_estimate += 1
        if est.place_cell is not None and est.has_estimate:
            local[k] = (est.position[0], est.position[1], est.heading)
            cell[k] = est.place_cell
        if Event.CREATED in est.events and est.linked is not None:
            if est.previous_place_cell is None:
                cell_online[est.linked] = np.zeros(2)
            elif est.previous_place_cell in cell_online:
                offset = nav.graph.neighbours(est.previous_place_cell).get(est.linked)
                if offset is not None:
                    cell_online[est.linked] = cell_online[est.previous_place_cell] + offset
        if Event.SWITCHED in est.events and est.place_cell not in cell_online and \
                est.previous_place_cell in cell_online:
            offset = nav.graph.neighbours(est.previous_place_cell).get(est.place_cell)
            if offset is not None:
                cell_online[est.place_cell] = cell_online[est.previous_place_cell] + offset
        if Event.RECOGNISED in est.events and est.linked is not None:
            recognised.append((k, est.linked))
        if cell[k] >= 0 and int(cell[k]) in cell_online:
            online[k, :2] = cell_online[int(cell[k])] + local[k, :2]
            online[k, 2] = local[k, 2]
        if progress is not None:
            progress(k + 1, n)
        elapsed_eval += time.perf_counter() - t1
    seconds = time.perf_counter() - t0 - elapsed_eval

    start = log.reference.poses[0]
    glob = GlobalEstimator(start)
    positions = glob.cell_positions(nav.graph)
    from predinav.evaluation.global_estimate import anchor

    final = np.full((n, 3), np.nan)
    for k in range(n):
        if cell[k] >= 0 and int(cell[k]) in positions:
            final[k] = anchor(start, positions[int(cell[k])] + local[k, :2], local[k, 2])
    online_world = anchor(start, online[:, :2], online[:, 2])
    online_world[~np.isfinite(online).all(axis=1)] = np.nan

    def traj(poses: np.ndarray) -> Trajectory:
        ok = np.isfinite(poses).all(axis=1)
        return Trajectory(log.timestamps[ok], poses[ok])

    closures, truth = _closures(log, recognised, cell, local, config.closure_distance)
    recall = _recall(log, closures[truth], config.closure_distance)
    place_cells = {c: anchor(start, p, 0.0)[:2] for c, p in positions.items()}
    edges = [(a, b) for a, b, _ in nav.graph.edges()]
    return KillianResult(config, log, traj(final), traj(online_world), place_cells, edges,
                         closures, truth, recall, no_estimate, seconds)


def _closures(log: KillianLog, recognised: list[tuple[int, int]], cell: np.ndarray,
              local: np.ndarray, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Scan pairs (F, 2) of the model's loop closures and whether each is true (F,)."""
    pairs = []
    valid = []
    for k, c in recognised:
        earlier = np.flatnonzero(cell[:k] == c)
        if earlier.size == 0:  # never active before (cannot happen: a cell is active when made)
            pairs.append((k, k))
            valid.append(False)
            continue
        d = np.linalg.norm(local[earlier, :2] - local[k, :2], axis=1)
        pairs.append((int(earlier[int(np.argmin(d))]), k))
        valid.append(True)
    closures = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    ref = log.reference.xy
    truth = np.linalg.norm(ref[closures[:, 0]] - ref[closures[:, 1]], axis=1) <= distance
    return closures, truth & np.array(valid, dtype=bool)


def _recall(log: KillianLog, true_closures: np.ndarray, distance: float) -> float:
    """Fraction of the log's loop edges joined by one of the model's true closures."""
    edges = log.loop_edges
    if edges.shape[0] == 0:
        return float("nan")
    if true_closures.shape[0] == 0:
        return 0.0
    ref = log.reference.xy
    a, b = ref[edges[:, 0]], ref[edges[:, 1]]  # (E, 2)
    j, k = ref[true_closures[:, 0]], ref[true_closures[:, 1]]  # (F, 2)

    def near(p: np.ndarray, q: np.ndarray) -> np.ndarray:  # (E, F)
        return np.linalg.norm(p[:, None] - q[None], axis=2) <= distance

    hit = (near(a, j) & near(b, k)) | (near(a, k) & near(b, j))
    return float(hit.any(axis=1).mean())


def write_outputs(result: KillianResult, out: str | PathLike[str]) -> dict[str, Path]:
    """Write est.tum, ref.tum, odometry.tum, est-online.tum, killian.json and killian.png."""
    import json

    from predinav.evaluation.trajectory import write_tum

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "est": write_tum(out / "est.tum", result.estimate,
                         header="predinav model on MIT Killian Court, scans only (final graph)"),
        "est_online": write_tum(out / "est-online.tum", result.estimate_online,
                                header="predinav model, online creation chain"),
        "ref": write_tum(out / "ref.tum", result.log.reference,
                         header="least-squares optimum of the log's own pose graph"),
        "odometry": write_tum(out / "odometry.tum", result.log.odometry,
                              header="the log's sequential edges chained"),
    }
    summary = result.summary()
    files["json"] = out / "killian.json"
    files["json"].write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    from predinav.plotting.killian import plot_killian

    fig, _ = plot_killian(result)
    files["figure"] = out / "killian.png"
    fig.savefig(files["figure"], dpi=150)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return files


def _json_default(obj: object) -> object:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


__all__ = ["KillianConfig", "KillianResult", "building_params", "run", "write_outputs"]
