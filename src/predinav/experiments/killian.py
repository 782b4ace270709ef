"""The navigation model on the MIT Killian Court laser log, from the scans alone, and fused with
the log's own odometry.

Each scan becomes a context (:func:`predinav.sensors.scan_to_context`); the Navigator sees only
those contexts (no odometry, no poses). With ``KillianConfig.odometry`` a second, fresh Navigator
also gets, with each scan, the log's odometry edge from the previous scan as its self-motion
(:meth:`predinav.sensors.killian.KillianLog.self_motion`): the motion is the prediction and the
scan corrects it. Both runs are scored by the same code (``model`` and ``fused`` in
``killian.json``). For evaluation only, the model's local estimates (pose in
the active place cell's frame) are placed in the world through the final navigation graph: each
place cell where its edges (loop closures included) agree best, by linear least squares
(:func:`predinav.evaluation.global_estimate.relaxed_cell_positions`), anchored at the reference
pose of the first scan; when the map corrects itself (``MapRelaxationParams``), the model's own
relaxed poses of the place cells (x, y, heading) are used instead. The "online" trajectory
chains, instead, each place cell to the one it was created from, at creation: what the model's
own dead reckoning said at the time (loop closures make it jump back).

Loop closures: a RECOGNISED event at scan k, linking place cell c, claims that the agent is at
the recognised position in c's frame; the scan j < k localised in c whose estimated position is
nearest to that claim is the scan the model matched. The closure (j, k) is true when the
reference positions of the two scans are within ``closure_distance`` (2 m). Recall: the
fraction of the log's loop edges (a, b) joined by a true closure (j, k) whose scans lie within
``closure_distance`` of a and b (in either order).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import partial
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from predinav.errors import ContextTruncatedWarning, DatasetError
from predinav.evaluation.trajectory import Trajectory, associate, trajectory_errors
from predinav.model.fusion import noise_scales_json
from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    HeadDirectionParams,
    NavigatorParams,
    PlaceCellParams,
    RelocalisationParams,
)
from predinav.sensors.killian import KillianLog, load_killian
from predinav.sensors.scan import RangeScan, ScanContextParams

if TYPE_CHECKING:
    from predinav.self_motion import SelfMotion

ProgressFn = Callable[[int, int], None]


def building_params(spacing: float = 0.3) -> NavigatorParams:
    """The model's parameters for a building seen by a planar laser, lengths in metres.

    Each choice answers something measured on the log (first 500 scans, then slices of 700 and
    the whole log; the README's Killian section has the figures):

    - metres for BU, the 11 x 11 module of Sec. 5.1 at 0.3 m (3.3 m wide: about 6 scans), alpha'
      0.4 m; the robot moves up to 0.84 m and turns up to 172 degrees between two scans;
    - Eq. 5 with nearest pairing: the scans give dense cues along every wall, and the sum over
      pairs grows with the density of the stored samples, highest where the place cell was
      recorded (the estimate lagged 10 % behind the robot with it);
    - the head direction search: 20 degrees either side of the predicted turn, and all 360
      cells when the match quality drops by a fifth (27 turns of more than 40 degrees in one
      scan); Eq. 1 maximised within 6 degrees of the estimate (all cells share one frame);
    - the prediction: the forward speed along the predicted heading, the velocity smoothed
      (beta 0.3), and a prediction weight of 0.004: along corridors the view leaves the movement
      undetermined, and the estimate then follows the prediction;
    - the tracking window of two grid cells on every step, not one on steps within a frame
      (``steady_radius``): the robot moves up to 0.84 m and turns up to 172 degrees between
      two scans, so a prediction that repeats the last movement can be off by more than two
      grid cells; with the narrow window the scans alone gave an ATE of 25.0 m and no loop
      closure (10.1 m and 6 closures with the wide one); and no heading prior
      (``heading_weight``), for the same reason: with the default one the scans alone gave an
      ATE of 12.2 m, an RPE of 6.2 % and 4 closures;
    - no context update, but a new place cell whenever the match quality falls below 0.8: the
      robot turns on the spot and its 180 degree view leaves the place cell's context long before
      a border cell is reached (this renewal on the match, measured on the log, in place of the
      renewal after a turn, ``renew_turn_deg``); cues are matched up to 25 m but stored up to 40 m
      (:class:`KillianConfig`), so that the far ends of walls do not favour "no movement";
    - strict recognition (a wrong loop closure is worse than a missed one): the candidate must
      match within 1 m of its centre, as well as the active place cell (95 %), on 85 % of the
      cues, and better than itself moved by 1, 2, 4 or 6 m (80 %): corridors alias along their
      length. No disconnection (Sec. 4.7), which mostly cut correct links here.
    - no lost and found: with the log's odometry it halves the speed (real time x 372 against
      x 686 in one run) for an ATE of 5.9 m against 8.9 and an RPE of 1.43 % against 1.18; from
      the scans alone it changes nothing.
    """
    hd = HeadDirectionParams(
        tracking_window_deg=20.0, recognition_window_deg=6.0, wide_search_ratio=0.8
    )
    grid = GridModuleParams(
        spacing=spacing, alpha_prime=spacing * 4.0 / 3.0, pairing="nearest",
        prediction_weight=0.004, steady_radius=None, heading_weight=0.0,
    )
    pc = PlaceCellParams(
        alpha=5.0 * spacing, context_update=False, merge_radius=spacing,
        max_update_distance=10.0, max_cues=1000,
    )
    graph = GraphParams(
        drift_bound=5.0 * spacing, overlap_radius=spacing * 5.0 / 3.0,
        activity_window_deg=6.0, disconnect_negative=False, confirm_ratio=0.95,
        min_overlap=0.85, distinct_shifts=(1.0, 2.0, 4.0, 6.0), distinct_ratio=0.8,
        recognition_radius=1.0, max_candidates=3,
    )
    return NavigatorParams(
        head_direction=hd, place_cell=pc, grid_modules=(grid,), graph=graph,
        max_match_distance=25.0, max_speed=1.0, renew_quality=0.8, renew_turn_deg=None,
        smoothing=(1.0, 0.3), motion_model="forward",
        relocalisation=RelocalisationParams(enabled=False),
    )


def observed_scan_params() -> ScanContextParams:
    """How each scan becomes the context that is matched: surfaces up to 30 m (matched up to
    25 m, ``building_params``), a HIT every 0.25 m along them, corners and occluding edges."""
    return ScanContextParams(
        detector="segments", hit_spacing=0.25, max_cue_range=30.0, interpolate_hits=True
    )


def stored_scan_params() -> ScanContextParams:
    """How a scan becomes the context a new place cell stores: denser (a HIT every 0.1 m), farther
    (40 m), every hit kept, and the sparse beams of walls seen at grazing incidence joined into
    one surface (gaps up to 10 m that continue straight), so that the stored walls reach beyond
    the matched ones."""
    return ScanContextParams(
        detector="segments", hit_spacing=0.1, max_cue_range=40.0, interpolate_hits=True,
        min_segment_points=1, break_distance=1.5, bridge_gap=10.0,
    )


@dataclass(frozen=True)
class KillianConfig:
    """What ``predinav dataset killian`` runs."""

    scans: int | None = None
    """Use the first N scans only (None: the whole log, 3,873 scans)."""
    params: NavigatorParams = field(default_factory=building_params)
    scan: ScanContextParams = field(default_factory=observed_scan_params)
    """How scans become the matched contexts. The "segments" detector, not the simulator's: on
    these scans the perception path's HIT cues (every 5th beam of a run) move with the sensor,
    and matching a scan against the previous one then finds no motion (median error 0.43 m for
    0.5 m steps, against 0.065 m with "segments"); it is also 7 times slower."""
    store: ScanContextParams | None = field(default_factory=stored_scan_params)
    """How scans become the contexts new place cells store (None: the matched ones)."""
    rpe_delta: float = 10.0
    """Segment length (m) of the RPE: the error is reported per 10 m travelled."""
    closure_distance: float = 2.0
    """A found loop closure is true when the reference poses of its scans are this close (m)."""
    cache_dir: str | None = None
    """Where the reference trajectory is cached (None: the user cache folder)."""
    odometry: bool = False
    """Also run a second Navigator fed with the log's odometry as self-motion (the ``fused``
    section); the scans-only run is made as well, unchanged."""

    def to_dict(self) -> dict:
        from dataclasses import asdict

        out = {
            "scans": self.scans,
            "rpe_delta_m": self.rpe_delta,
            "closure_distance_m": self.closure_distance,
            "scan_to_context": asdict(self.scan),
            "scan_to_stored_context": None if self.store is None else asdict(self.store),
            "model": self.params.to_dict(),
        }
        if self.odometry:  # absent when off: the scans-only killian.json stays as it was
            out["odometry"] = {
                "source": "the log's sequential edges, one per scan",
                "sigma_rule": "sqrt of the diagonal of the inverse information matrix",
            }
        return out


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
    cpu_seconds: float
    """Processor time of the same work."""
    dead_reckoned: int = 0
    """Scans the model placed by the self-motion alone (nothing matched): 0 from scans alone."""
    fused: KillianResult | None = None
    """The run fed with the log's odometry as well (``KillianConfig.odometry``), scored alike."""
    measured_noise: tuple[np.ndarray, np.ndarray] | None = None
    """With the odometry, the variance scales of the view and of the odometry that the filter
    measured (``FusionParams.noise_evidence``)."""

    @property
    def realtime_factor(self) -> float:
        return self.log.duration / self.seconds if self.seconds > 0 else float("inf")

    def scores(self) -> dict:
        """RPE, ATE and loop closures of this run: the ``model`` section of ``killian.json`` (and
        ``fused``, for the run with odometry)."""
        out = _errors(self.log.reference, self.estimate, self.config.rpe_delta)
        found = int(self.closures.shape[0])
        tp = int(self.closure_true.sum())
        out["loop_closures"] = {
            "found": found,
            "true_positive": tp,
            "precision": tp / found if found else None,
            "recall": self.recall,
        }
        return out

    def run_details(self) -> dict:
        """What this run cost and covered: place cells, time, scans without an estimate."""
        return {
            "place_cells": len(self.place_cells),
            "seconds": self.seconds,
            "realtime_factor": self.realtime_factor,
            "cpu_seconds": self.cpu_seconds,
            "realtime_factor_cpu": (
                self.log.duration / self.cpu_seconds if self.cpu_seconds > 0 else None
            ),
            "no_estimate_scans": self.no_estimate,
            "dead_reckoned_scans": self.dead_reckoned,
            "estimated_scans": len(self.estimate),
            **(
                {}
                if self.measured_noise is None
                else {"measured_noise": noise_scales_json(self.measured_noise)}
            ),
            "model_online": _errors(
                self.log.reference, self.estimate_online, self.config.rpe_delta
            ),
        }

    def summary(self) -> dict:
        """``killian.json``: the headline figures (RPE, ATE, loop closures), then details; with
        a fused run, ``fused`` (the same keys as ``model``) and ``fused_run`` (its details)."""
        ref = self.log.reference
        model = self.scores()
        online = _errors(ref, self.estimate_online, self.config.rpe_delta)
        odo = _errors(ref, self.log.odometry, self.config.rpe_delta)
        dev = self.log.reference_deviation
        out = {
            "scans": len(self.log),
            "place_cells": len(self.place_cells),
            "seconds": self.seconds,
            "realtime_factor": self.realtime_factor,
            "model": model,
        }
        if self.fused is not None:
            out["fused"] = self.fused.scores()
        out.update({
            "odometry": odo,
            "model_online": online,
            "cpu_seconds": self.cpu_seconds,
            "realtime_factor_cpu": (
                self.log.duration / self.cpu_seconds if self.cpu_seconds > 0 else None
            ),
            "no_estimate_scans": self.no_estimate,
            "estimated_scans": len(self.estimate),
        })
        if self.fused is not None:
            out["fused_run"] = self.fused.run_details()
        out.update({
            "log": {
                "duration_s": self.log.duration,
                "path_length_m": ref.path_length,
                "loop_edges": int(self.log.loop_edges.shape[0]),
                "reference_vs_vertices_max_m": float(dev.max()),
                "reference_vs_vertices_mean_m": float(dev.mean()),
                "source": self.log.source,
            },
            "config": self.config.to_dict(),
        })
        return out


def _errors(ref: Trajectory, est: Trajectory, delta: float) -> dict:
    """The three figures; None where they cannot be computed (too few estimated scans)."""
    from predinav.evaluation.trajectory import TrajectoryError

    try:
        r, e = associate(ref, est, max_dt=1e-3)
        return trajectory_errors(r, e, delta)
    except TrajectoryError as exc:
        return {
            "rpe_trans_pct": None,
            "rpe_rot_deg_per_m": None,
            "ate_rmse_m": None,
            "error": str(exc),
        }


@dataclass(frozen=True, eq=False)
class Tracking:
    """What the Navigator made of a sequence of scans (T scans), for evaluation.

    ``local`` (T, 3): pose in the active place cell's frame (NaN without an estimate); ``cell``
    (T,): active place cell (-1: none); ``final`` and ``online`` (T, 3): global poses in the
    first place cell's frame (the final graph's shortest sequences; the creation chain at the
    time), NaN where unknown; ``recognised``: (scan, place cell) of each RECOGNISED event.
    """

    local: np.ndarray
    cell: np.ndarray
    final: np.ndarray
    online: np.ndarray
    recognised: list[tuple[int, int]]
    no_estimate: int
    seconds: float
    """Wall time of the model's work (scans to contexts and steps)."""
    cpu_seconds: float
    """Processor time of the same work (this process): the wall time on a shared machine is
    longer."""
    place_cells: dict[int, np.ndarray]
    """Position (2,) of each place cell connected to the first one, in its frame."""
    edges: list[tuple[int, int]]
    dead_reckoned: int = 0
    """Scans placed by the self-motion alone (nothing matched)."""
    measured_noise: tuple[np.ndarray, np.ndarray] | None = None
    """With self-motion, the variance scales the filter measured (``Navigator.measured_noise``)."""

    def world(self, start_pose: np.ndarray, online: bool = False) -> np.ndarray:
        """The global poses (T, 3) anchored at ``start_pose`` (x, y, heading of the first scan)."""
        from predinav.evaluation.global_estimate import anchor

        poses = self.online if online else self.final
        out = anchor(start_pose, poses[:, :2], poses[:, 2])
        out[~np.isfinite(poses).all(axis=1)] = np.nan
        return out


def stored_context(scan: RangeScan, store_params: ScanContextParams, params: NavigatorParams,
                   index: int = 0):
    """The context a place cell created at ``scan`` stores (``store_params``), with a
    ContextTruncatedWarning when it holds more cues than ``params.place_cell.max_cues`` within
    ``params.max_cue_distance``: the place cell would keep only the first ``max_cues``."""
    from predinav.sensors.adapter import scan_to_context

    ctx = scan_to_context(scan, store_params)
    n = len(ctx)
    if params.max_cue_distance is not None and n:
        n = int(np.count_nonzero(np.hypot(ctx.xy[:, 0], ctx.xy[:, 1]) <= params.max_cue_distance))
    cap = params.place_cell.max_cues
    if n > cap:
        warnings.warn(
            f"scan {index}: the stored context has {n} cues, more than PlaceCellParams.max_cues "
            f"{cap}; the place cell keeps the first {cap}",
            ContextTruncatedWarning,
            stacklevel=3,
        )
    return ctx


def track_scans(
    scans: Iterable[RangeScan],
    params: NavigatorParams | None = None,
    scan_params: ScanContextParams | None = None,
    progress: ProgressFn | None = None,
    total: int = 0,
    store_params: ScanContextParams | None = None,
    motions: Iterable[SelfMotion | None] | None = None,
) -> Tracking:
    """Feed each scan's context to a fresh Navigator (nothing else: no odometry, no poses), or,
    with ``motions`` (one per scan, None where there is none), each scan with its self-motion.

    ``seconds`` counts only the model's work: scans to contexts and Navigator steps.
    """
    from predinav.evaluation.global_estimate import relaxed_cell_positions
    from predinav.model.navigator import Event, Navigator
    from predinav.sensors.adapter import scan_to_context

    scan_params = scan_params or observed_scan_params()
    nav = Navigator(params or building_params())
    nav_params = nav.params
    local: list[tuple[float, float, float]] = []
    cells: list[int] = []
    online: list[tuple[float, float, float]] = []
    recognised: list[tuple[int, int]] = []  # (scan k, place cell c)
    cell_online: dict[int, np.ndarray] = {}  # place cell -> position in the first cell's frame
    no_estimate = 0
    dead_reckoned = 0
    nan3 = (np.nan, np.nan, np.nan)
    model_time = 0.0
    cpu_time = 0.0
    if motions is None:
        paired: Iterable[tuple[RangeScan, SelfMotion | None]] = ((s, None) for s in scans)
    else:
        paired = _pairs(scans, motions)
    fused = motions is not None
    for k, (scan, motion) in enumerate(paired):
        t0, c0 = time.perf_counter(), time.process_time()
        store = (
            None
            if store_params is None
            else partial(stored_context, scan, store_params, nav_params, k)
        )
        ctx = scan_to_context(scan, scan_params)
        if fused:
            est = nav.step(ctx, store=store, motion=motion)
        else:
            est = nav.step(ctx, store=store)
        model_time += time.perf_counter() - t0
        cpu_time += time.process_time() - c0
        if Event.NO_ESTIMATE in est.events:
            no_estimate += 1
        if fused and Event.DEAD_RECKONED in est.events:
            dead_reckoned += 1
        ok = est.place_cell is not None and est.has_estimate
        local.append((est.position[0], est.position[1], est.heading) if ok else nan3)
        cells.append(int(est.place_cell) if ok else -1)
        new = None
        if Event.CREATED in est.events and est.linked is not None:
            new = est.linked
        elif Event.SWITCHED in est.events and est.place_cell not in cell_online:
            new = est.place_cell
        if new is not None:
            if est.previous_place_cell is None:
                cell_online[new] = np.zeros(2)
            elif est.previous_place_cell in cell_online:
                offset = nav.graph.neighbours(est.previous_place_cell).get(new)
                if offset is not None:
                    cell_online[new] = cell_online[est.previous_place_cell] + offset
        if Event.RECOGNISED in est.events and est.linked is not None:
            recognised.append((k, est.linked))
        if ok and cells[-1] in cell_online:
            p = cell_online[cells[-1]] + est.position
            online.append((p[0], p[1], est.heading))
        else:
            online.append(nan3)
        if progress is not None:
            progress(k + 1, total)
    local_a = np.array(local, dtype=np.float64).reshape(-1, 3)
    cell_a = np.array(cells, dtype=np.int64)
    final = np.full_like(local_a, np.nan)
    if nav.graph.has_poses:
        # the model's own relaxed poses (MapRelaxationParams): each scan's local pose composed
        # with its place cell's pose
        from predinav.model.posegraph import se2_compose

        poses = nav.graph.poses()
        positions = {c: p[:2].copy() for c, p in poses.items()}
        for k in range(cell_a.shape[0]):
            if cell_a[k] >= 0 and int(cell_a[k]) in poses:
                final[k] = se2_compose(poses[int(cell_a[k])], local_a[k])
    else:
        positions = relaxed_cell_positions(nav.graph, 0) if len(nav.graph) else {}
        for k in range(cell_a.shape[0]):
            if cell_a[k] >= 0 and int(cell_a[k]) in positions:
                final[k, :2] = positions[int(cell_a[k])] + local_a[k, :2]
                final[k, 2] = local_a[k, 2]
    edges = [(a, b) for a, b, _ in nav.graph.edges()]
    return Tracking(
        local_a,
        cell_a,
        final,
        np.array(online, dtype=np.float64).reshape(-1, 3),
        recognised,
        no_estimate,
        model_time,
        cpu_time,
        {c: np.asarray(p, float) for c, p in positions.items()},
        edges,
        dead_reckoned,
        nav.measured_noise if fused else None,
    )


def _pairs(
    scans: Iterable[RangeScan], motions: Iterable[SelfMotion | None]
) -> Iterable[tuple[RangeScan, SelfMotion | None]]:
    """Each scan with its self-motion; a DatasetError when there are more of one than the other."""
    try:
        yield from zip(scans, motions, strict=True)
    except ValueError as exc:
        if "zip()" not in str(exc):
            raise
        raise DatasetError(f"track_scans: the scans and the self-motions differ in number "
                           f"({exc})") from None


def run(
    config: KillianConfig | None = None,
    log: KillianLog | None = None,
    progress: ProgressFn | None = None,
) -> KillianResult:
    """Run the model on the log's scans (``log`` is loaded from rtb-data unless given), and with
    ``config.odometry`` a second one on the scans and the log's odometry (``result.fused``).

    ``progress(k, total)`` counts the steps of both runs (``total`` is twice the scans then).
    """
    config = config or KillianConfig()
    if log is None:
        log = load_killian(scans=config.scans, cache_dir=config.cache_dir)
    elif config.scans is not None and config.scans != len(log):
        raise DatasetError(f"config.scans = {config.scans} but the log given has {len(log)} scans")
    n = len(log)
    total = 2 * n if config.odometry else n
    tracking = track_scans(
        (log.scan(k) for k in range(n)), config.params, config.scan, progress, total, config.store
    )
    fused = None
    if config.odometry:
        after = None if progress is None else (lambda k, _total: progress(n + k, total))
        fused_tracking = track_scans(
            (log.scan(k) for k in range(n)), config.params, config.scan, after, total,
            config.store, motions=log.self_motions,
        )
        fused = _result(config, log, fused_tracking)
    return _result(config, log, tracking, fused)


def _result(
    config: KillianConfig, log: KillianLog, tracking: Tracking, fused: KillianResult | None = None
) -> KillianResult:
    """Score one tracking against the log: its global trajectories and its loop closures."""
    from predinav.evaluation.global_estimate import anchor

    start = log.reference.poses[0]

    def traj(poses: np.ndarray) -> Trajectory:
        ok = np.isfinite(poses).all(axis=1)
        return Trajectory(log.timestamps[ok], poses[ok])

    closures, truth = _closures(
        log, tracking.recognised, tracking.cell, tracking.local, config.closure_distance
    )
    recall = _recall(log, closures[truth], config.closure_distance)
    place_cells = {c: anchor(start, p, 0.0)[:2] for c, p in tracking.place_cells.items()}
    return KillianResult(
        config,
        log,
        traj(tracking.world(start)),
        traj(tracking.world(start, online=True)),
        place_cells,
        tracking.edges,
        closures,
        truth,
        recall,
        tracking.no_estimate,
        tracking.seconds,
        tracking.cpu_seconds,
        tracking.dead_reckoned,
        fused=fused,
        measured_noise=tracking.measured_noise,
    )


def _closures(
    log: KillianLog,
    recognised: list[tuple[int, int]],
    cell: np.ndarray,
    local: np.ndarray,
    distance: float,
) -> tuple[np.ndarray, np.ndarray]:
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
    """Write est.tum, ref.tum, odometry.tum, est-online.tum, est-fused.tum (with a fused run) and
    killian.json (the figure, killian.png, is drawn by ``predinav dataset killian``: experiments
    do not draw)."""
    import json

    from predinav.evaluation.trajectory import write_tum

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "est": write_tum(
            out / "est.tum",
            result.estimate,
            header="predinav model on MIT Killian Court, scans only (final graph)",
        ),
        "est_online": write_tum(
            out / "est-online.tum",
            result.estimate_online,
            header="predinav model, online creation chain",
        ),
        "ref": write_tum(
            out / "ref.tum",
            result.log.reference,
            header="least-squares optimum of the log's own pose graph",
        ),
        "odometry": write_tum(
            out / "odometry.tum", result.log.odometry, header="the log's sequential edges chained"
        ),
    }
    if result.fused is not None:
        files["est_fused"] = write_tum(
            out / "est-fused.tum",
            result.fused.estimate,
            header="predinav model on MIT Killian Court, scans and odometry (final graph)",
        )
    summary = result.summary()
    files["json"] = out / "killian.json"
    files["json"].write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    return files


def _json_default(obj: object) -> object:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


__all__ = [
    "KillianConfig",
    "KillianResult",
    "Tracking",
    "building_params",
    "observed_scan_params",
    "run",
    "stored_scan_params",
    "track_scans",
    "write_outputs",
]
