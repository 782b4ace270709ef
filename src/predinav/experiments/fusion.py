"""Self-motion fused with vision (the paper's future work): vision alone, odometry alone, both.

Each run explores a route three ways on the same seed: ``vision`` (the model on the views only,
the drift experiment's run), ``odometry`` (the odometry's measurements chained from the true
start: dead reckoning, no vision) and ``fused`` (the model given each view and the measurement
since the last one). The views are the same in the three (the odometry draws from a stream of its
own), and the odometry mode is the dead reckoning of the fused run's own measurements, so the
three differ only in what is fused. Every mode is summarised with the drift experiment's figures
(``experiments.drift.summarise_run``).

With a blind span (``predinav.sim.BlindSpan``) the views of the span reach both models empty. Per
mode: the error just before the span and at its last view; the odometry's own drift over the
span (its measurements over the span chained from the true pose just before it); and the steps
to recover after sight returns, measured against a third run, vision alone without the span: the
first view from which the error stays within ``recovery_ratio`` times that run's error, or within
``recovery_margin_bu`` of it, whichever is looser, for ``recovery_hold`` views in a row (or to
the end of the run). The odometry mode never sees, so it has nothing to recover (None). Beside
it, the views until the model recognises a place it knew (``steps_to_relock``): the recovery
the model can make by itself, at once on known ground; after a stretch on ground seen for the
first time, not before the route comes back to known places, whatever the error.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from typing import ClassVar

import numpy as np

from predinav.experiments.common import ExperimentConfig, ExplorationRecord
from predinav.experiments.drift import DriftConfig, DriftResult, DriftRun, run_one, summarise_run
from predinav.experiments.generalise import GeneraliseConfig
from predinav.model.fusion import noise_scales_json
from predinav.model.graph import NavigationGraph
from predinav.model.params import ParameterError
from predinav.parallel import ProcessExecutor
from predinav.sim.odometry import OdometryParams
from predinav.sim.simulation import BlindSpan

MODES: tuple[str, ...] = ("vision", "odometry", "fused")


@dataclass(frozen=True)
class FusionConfig(ExperimentConfig):
    """What the fusion experiment runs: ``runs`` seeds on ``scenario``, or, when ``kinds`` is
    given, one run in each of ``worlds`` generated worlds of each kind (world seed = perception
    seed, as ``experiment generalise`` does), at ``size`` (None: each kind's default)."""

    kinds: tuple[str, ...] = ()
    worlds: int = 20
    size: tuple[int, int] | None = None
    max_steps: int | None = None
    closure_radius: float = 3.0
    odometry: OdometryParams = field(default_factory=OdometryParams)
    odometry_required: ClassVar[bool] = True
    blind: BlindSpan | None = None
    recovery_ratio: float = 1.2
    """Recovered: within this many times the unblinded vision error ..."""
    recovery_margin_bu: float = 0.05
    """... or within this many BU of it, whichever is looser ..."""
    recovery_hold: int = 20
    """... for this many views in a row (or to the end of the run)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.blind is not None and not isinstance(self.blind, BlindSpan):
            raise ParameterError(f"FusionConfig.blind must be a BlindSpan or None, got "
                                 f"{self.blind!r}")  # fmt: skip
        if not (math.isfinite(self.recovery_ratio) and self.recovery_ratio >= 1.0):
            raise ParameterError(
                f"FusionConfig.recovery_ratio must be >= 1, got {self.recovery_ratio!r}"
            )
        if not (math.isfinite(self.recovery_margin_bu) and self.recovery_margin_bu >= 0.0):
            raise ParameterError(
                f"FusionConfig.recovery_margin_bu must be >= 0, got {self.recovery_margin_bu!r}"
            )
        if not isinstance(self.recovery_hold, int) or self.recovery_hold < 1:
            raise ParameterError(
                f"FusionConfig.recovery_hold must be an int >= 1, got {self.recovery_hold!r}"
            )
        if self.kinds:
            self.generated.worlds_to_run()  # GeneraliseConfig checks the kinds and the size

    @property
    def generated(self) -> GeneraliseConfig | None:
        """The generated worlds, named and checked as ``experiment generalise`` does."""
        if not self.kinds:
            return None
        return GeneraliseConfig(
            kinds=tuple(self.kinds), worlds=self.worlds, seed=self.seed, size=self.size
        )

    def units(self) -> list[tuple[str, int]]:
        """(scenario, seed) of every run."""
        gen = self.generated
        if gen is None:
            return [(self.scenario, s) for s in self.seeds]
        return [(gen.scenario_name(k, s), s) for k, s in gen.worlds_to_run()]

    def drift_config(
        self, scenario: str, seed: int, odometry: OdometryParams | None, blind: BlindSpan | None
    ) -> DriftConfig:
        return DriftConfig(
            scenario=scenario,
            runs=1,
            seed=seed,
            angle_noise_deg=self.angle_noise_deg,
            depth_noise=self.depth_noise,
            params=self.params,
            max_steps=self.max_steps,
            closure_radius=self.closure_radius,
            odometry=odometry,
            blind=blind,
        )

    def to_dict(self) -> dict:
        return {
            "scenario": None if self.kinds else self.scenario,
            "runs": None if self.kinds else self.runs,
            "kinds": list(self.kinds),
            "worlds": self.worlds if self.kinds else None,
            "size": None if self.size is None else list(self.size),
            "seed": self.seed,
            "angle_noise_deg": self.angle_noise_deg,
            "depth_noise": self.depth_noise,
            "max_steps": self.max_steps,
            "closure_radius": self.closure_radius,
            "odometry": self.odometry.to_dict(),
            "blind": None if self.blind is None else self.blind.to_dict(),
            "recovery": {
                "ratio": self.recovery_ratio,
                "margin_bu": self.recovery_margin_bu,
                "hold": self.recovery_hold,
            },
            "model": self.params.to_dict(),
        }


@dataclass
class FusionRun:
    """One seed (or world) in the three modes; with a blind span, the unblinded vision errors
    and the figures of the span."""

    scenario: str
    seed: int
    modes: dict[str, DriftRun]
    reference_error_bu: np.ndarray | None = None
    """Vision alone without the blind span: the error per view (None without a span)."""
    blind: dict | None = None
    """The span's figures per mode and the odometry's drift over it (None without a span)."""

    @property
    def errors(self) -> dict[str, np.ndarray]:
        """Position error per view (BU) of each mode."""
        return {m: r.record.errors.position_bu for m, r in self.modes.items()}

    def to_json(self) -> dict:
        out: dict = {"scenario": self.scenario, "seed": self.seed}
        for mode in MODES:
            run = self.modes[mode].to_json()
            run.pop("seed")
            noise = self.modes[mode].record.measured_noise if mode == "fused" else None
            if noise is not None:
                run["measured_noise"] = noise_scales_json(noise)
            out[mode] = run
        if self.blind is not None:
            out["blind"] = self.blind
        return out


def _spread(values: list[float | None]) -> dict:
    v = np.array([np.nan if x is None else x for x in values], float)
    ok = v[np.isfinite(v)]
    if ok.size == 0:
        return {"median": None, "mean": None, "max": None}
    return {"median": float(np.median(ok)), "mean": float(np.mean(ok)), "max": float(np.max(ok))}


@dataclass
class FusionResult:
    config: FusionConfig
    runs: list[FusionRun]

    def mode_summary(self, mode: str) -> dict:
        """The drift experiment's summary of one mode's runs, with the medians over the runs of
        their mean and max errors (the statistic over generated worlds), and the blind span's
        figures."""
        runs = [r.modes[mode] for r in self.runs]
        out = DriftResult(self.config.drift_config(self.config.scenario, 0, None, None), runs)
        summary = out.summary
        summary["median_mean_error_bu"] = float(np.median([r.mean_error_bu for r in runs]))
        summary["median_max_error_bu"] = float(np.median([r.max_error_bu for r in runs]))
        if self.config.blind is not None:
            blind = [r.blind[mode] for r in self.runs]
            summary["error_at_blind_end_bu"] = _spread([b["error_at_end_bu"] for b in blind])
            steps = [b["steps_to_recover"] for b in blind]
            summary["recovered"] = sum(s is not None for s in steps)
            summary["steps_to_recover"] = _spread(steps)
            relock = [b["steps_to_relock"] for b in blind]
            summary["relocked"] = sum(s is not None for s in relock)
            summary["steps_to_relock"] = _spread(relock)
        return summary

    @property
    def statistic(self) -> str:
        """How the runs are compared: their mean (seeds on one scenario; the max error is the
        largest of all) or their median (one run per generated world)."""
        return "median" if self.config.kinds else "mean"

    def fused_beats_both(self) -> dict:
        """Whether the fused mode's error is below both others', on the mean and the max error
        (over seeds: the mean of the means and the max of the maxima; over worlds: medians)."""
        s = {m: self.mode_summary(m) for m in MODES}
        keys = (
            ("median_mean_error_bu", "median_max_error_bu")
            if self.statistic == "median"
            else ("mean_error_bu", "max_error_bu")
        )
        out: dict = {"statistic": self.statistic}
        for name, key in zip(("mean_error_bu", "max_error_bu"), keys, strict=True):
            fused = s["fused"][key]
            out[name] = bool(fused < s["vision"][key] and fused < s["odometry"][key])
        if self.config.blind is not None:
            within = [r.blind["fused_within_odometry_drift"] for r in self.runs]
            out["fused_within_odometry_drift"] = f"{sum(within)}/{len(within)}"
            limit = 100
            fast = [
                r.blind["fused"]["steps_to_recover"] is not None
                and r.blind["fused"]["steps_to_recover"] <= limit
                for r in self.runs
            ]
            out[f"fused_recovered_within_{limit}_steps"] = f"{sum(fast)}/{len(fast)}"
        return out

    @property
    def summary(self) -> dict:
        return {m: self.mode_summary(m) for m in MODES}

    def to_json(self) -> dict:
        return {
            "experiment": "fusion",
            "parameters": self.config.to_dict(),
            "runs": [r.to_json() for r in self.runs],
            "summary": self.summary,
            "fused_beats_both": self.fused_beats_both(),
        }


def odometry_record(record: ExplorationRecord) -> ExplorationRecord:
    """The dead reckoning of a run's odometry as a record of its own: the odometry's poses in
    place of the global estimate, no place cells, no recognitions."""
    if record.dead_reckoning is None:
        raise ValueError("odometry_record needs a run with odometry (dead_reckoning is None)")
    n = record.steps
    return replace(
        record,
        local=np.full((n, 3), np.nan),
        global_estimate=record.dead_reckoning.copy(),
        place_cell=np.full(n, -1, dtype=int),
        quality=np.zeros(n),
        events=[() for _ in range(n)],
        graph=NavigationGraph(),
        cell_true_origin={},
        recognitions=[],
        elapsed_s=0.0,
        step_times=None,
    )


def _se2_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose b in the frame of pose a (x, y, heading)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, b[2] - a[2]])


def _se2_apply(a: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """Pose a moved by ``rel`` (in a's frame)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * rel[0] - s * rel[1], a[1] + s * rel[0] + c * rel[1], a[2] + rel[2]])


def odometry_drift(ground_truth: np.ndarray, dead_reckoning: np.ndarray, span: BlindSpan) -> float:
    """The odometry's own drift over the span (BU): its movement from the view before the span
    to the span's last view, applied to the true pose before the span, against the truth."""
    a, b = span.start - 1, span.end - 1
    rel = _se2_between(dead_reckoning[a], dead_reckoning[b])
    end = _se2_apply(ground_truth[a], rel)
    return float(math.hypot(end[0] - ground_truth[b, 0], end[1] - ground_truth[b, 1]))


def steps_to_recover(
    error: np.ndarray, reference: np.ndarray, start: int, ratio: float, margin: float, hold: int
) -> int | None:
    """Views from ``start`` to the first one from which ``error`` stays within the band of
    ``reference`` (``ratio`` times it, or ``margin`` above it, whichever is looser) for ``hold``
    views in a row, or to the end of the run; None if never. A view without an estimate (NaN)
    is outside the band."""
    n = min(np.asarray(error).size, np.asarray(reference).size)
    e = np.asarray(error, float)[start:n]
    r = np.asarray(reference, float)[start:n]
    band = r + np.maximum((ratio - 1.0) * r, margin)
    return _first_recovered(np.isfinite(e) & np.isfinite(r) & (e <= band), hold)


def _first_recovered(ok: np.ndarray, hold: int) -> int | None:
    """The first index from which ``ok`` holds for ``hold`` in a row (or to the end)."""
    n = ok.size
    streak = np.zeros(n + 1, dtype=int)
    for k in range(n - 1, -1, -1):
        streak[k] = streak[k + 1] + 1 if ok[k] else 0
    good = (streak[:n] >= hold) | ((streak[:n] > 0) & (np.arange(n) + streak[:n] == n))
    idx = np.flatnonzero(good)
    return int(idx[0]) if idx.size else None


def steps_to_relock(events: list[tuple[str, ...]], start: int) -> int | None:
    """Views from ``start`` to the first one at which the model recognised a place cell it knew
    (a loop closure or a relocalisation: its estimate is tied to the map again); None if never.
    After a stretch on a part of the route never seen before, nothing can be recognised before
    the route comes back to known places."""
    for k in range(max(start, 0), len(events)):
        if "recognised" in events[k] or "relocalised" in events[k]:
            return k - start
    return None


def _error_at(error: np.ndarray, k: int) -> float | None:
    v = float(error[k]) if 0 <= k < error.size else math.nan
    return v if math.isfinite(v) else None


def run_unit(config: FusionConfig, unit: tuple[str, int]) -> FusionRun:
    """One seed (or world) of the experiment in the three modes."""
    scenario, seed = unit
    blind = config.blind
    vision = run_one(config.drift_config(scenario, seed, None, blind), seed)
    fused = run_one(config.drift_config(scenario, seed, config.odometry, blind), seed)
    odometry = summarise_run(odometry_record(fused.record), config.closure_radius)
    run = FusionRun(scenario, seed, {"vision": vision, "odometry": odometry, "fused": fused})
    if blind is None:
        return run
    reference = run_one(config.drift_config(scenario, seed, None, None), seed)
    ref = reference.record.errors.position_bu
    run.reference_error_bu = ref
    gt = fused.record.ground_truth
    steps = gt.shape[0]
    info: dict = {**blind.to_dict(), "views": steps}
    if blind.end > steps:
        info["note"] = f"the run ended at view {steps - 1}, inside the span"
    drift = odometry_drift(gt, fused.record.dead_reckoning, blind) if blind.end <= steps else None
    info["odometry_drift_bu"] = drift
    info["vision_unblinded_error_at_end_bu"] = _error_at(ref, blind.end - 1)
    for mode in MODES:
        record = run.modes[mode].record
        err = record.errors.position_bu
        info[mode] = {
            "error_at_start_bu": _error_at(err, blind.start - 1),
            "error_at_end_bu": _error_at(err, blind.end - 1),
            "steps_to_relock": None if mode == "odometry" else steps_to_relock(
                record.events, blind.end
            ),
            "steps_to_recover": None
            if mode == "odometry"  # it never saw: nothing to recover
            else steps_to_recover(
                err,
                ref,
                blind.end,
                config.recovery_ratio,
                config.recovery_margin_bu,
                config.recovery_hold,
            ),
        }
    f = info["fused"]
    info["fused_within_odometry_drift"] = bool(
        drift is not None
        and f["error_at_end_bu"] is not None
        and f["error_at_start_bu"] is not None
        and f["error_at_end_bu"] <= f["error_at_start_bu"] + drift
    )
    run.blind = info
    return run


def run_fusion(
    config: FusionConfig | None = None,
    jobs: int = 1,
    progress: Callable[[FusionRun], None] | None = None,
) -> FusionResult:
    """Every run of the experiment, ``jobs`` at a time in worker processes when > 1;
    ``progress(run)`` as each finishes."""
    config = config or FusionConfig()
    units = config.units()
    if jobs <= 1 or len(units) == 1:
        runs = []
        for unit in units:
            runs.append(run_unit(config, unit))
            if progress is not None:
                progress(runs[-1])
    else:

        def finished(_: int, run: FusionRun) -> None:
            if progress is not None:
                progress(run)

        with ProcessExecutor(min(jobs, len(units))) as pool:
            runs = pool.map(partial(run_unit, config), units, on_done=finished)
    return FusionResult(config, runs)
