"""Sec. 5.3 (Fig. 10-11): drift of the estimate while exploring a route, and loop closure.

One run per seed (the seeds vary the perception noise); each run explores the scenario's route
with a fresh Navigator. The global estimate chains the graph's edges from the first place cell,
anchored at the true start pose (evaluation only).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from predinav.experiments.common import (
    ExperimentConfig,
    ExplorationRecord,
    explore,
    vision_params,
)
from predinav.model.navigator import Estimate, Navigator
from predinav.model.params import ParameterError
from predinav.parallel import ProcessExecutor
from predinav.sim.odometry import OdometryParams
from predinav.sim.simulation import BlindSpan


@dataclass(frozen=True)
class DriftConfig(ExperimentConfig):
    """What the drift experiment runs (Sec. 5.3: five runs on the main loop)."""

    max_steps: int | None = None
    closure_radius: float = 3.0
    """A recognition closes the loop when the recognised place cell was created within this
    distance (BU) of the start (the route comes back to it)."""
    odometry: OdometryParams | None = None
    """A simulated self-motion sensor whose measurements the model fuses with vision (None:
    vision alone, the paper's model)."""
    blind: BlindSpan | None = None
    """A stretch of the route whose views reach the model empty (None: sight all along)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.blind is not None and not isinstance(self.blind, BlindSpan):
            raise ParameterError(f"DriftConfig.blind must be a BlindSpan or None, got "
                                 f"{self.blind!r}")  # fmt: skip

    def to_dict(self) -> dict:
        out = self._to_dict()
        # only when used, so that a run without them writes what it always wrote
        if self.odometry is not None:
            out["odometry"] = self.odometry.to_dict()
        if self.blind is not None:
            out["blind"] = self.blind.to_dict()
        return out

    def _to_dict(self) -> dict:
        return {
            "scenario": self.scenario,
            "runs": self.runs,
            "seed": self.seed,
            "angle_noise_deg": self.angle_noise_deg,
            "depth_noise": self.depth_noise,
            "max_steps": self.max_steps,
            "closure_radius": self.closure_radius,
            "model": self.params.to_dict(),
        }


@dataclass
class DriftRun:
    """The figures of one run, and its record (for the figures and TUM files)."""

    seed: int
    mean_error_bu: float
    max_error_bu: float
    mean_heading_error_deg: float
    place_cells: int
    loop_closed: bool
    closure_error_bu: float | None
    """Error of the global estimate at the connection point, just before the link corrects it:
    the drift accumulated around the loop (Sec. 5.3's "error at the connection point")."""
    closure_error_after_bu: float | None
    """The same just after the link (the estimate is then in the first place cell's frame)."""
    recognitions: int
    wrong_recognitions: int
    """Recognitions that put the agent 1 BU or more from where it was (ground truth)."""
    steps: int
    elapsed_s: float
    record: ExplorationRecord
    steps_per_s_by_tenth: list[float | None] = field(default_factory=list)
    """Steps per second in each tenth of the run (flat: a step's cost does not grow)."""
    context_bytes_per_place_cell: float | None = None
    """Array memory of the stored contexts per place cell at the end (``PlaceCell.nbytes``)."""
    global_estimate_pct: float = 100.0
    """Share of the steps with a global estimate (%): the errors are over these steps only. A
    lost model tracks in a fragment not connected to the first place cell, which the map frame
    cannot place."""

    def to_json(self) -> dict:
        return {
            "seed": self.seed,
            "mean_error_bu": self.mean_error_bu,
            "max_error_bu": self.max_error_bu,
            "mean_heading_error_deg": self.mean_heading_error_deg,
            "place_cells": self.place_cells,
            "loop_closed": self.loop_closed,
            "closure_error_bu": self.closure_error_bu,
            "closure_error_after_bu": self.closure_error_after_bu,
            "recognitions": self.recognitions,
            "wrong_recognitions": self.wrong_recognitions,
            "steps": self.steps,
            "elapsed_s": round(self.elapsed_s, 3),
            "steps_per_s_by_tenth": self.steps_per_s_by_tenth,
            "context_bytes_per_place_cell": self.context_bytes_per_place_cell,
            "global_estimate_pct": self.global_estimate_pct,
        }


@dataclass
class DriftResult:
    config: DriftConfig
    runs: list[DriftRun]

    @property
    def summary(self) -> dict:
        """Means over runs, the max of the maxima, the closure rate (drift.json's "summary")."""
        closed = [r.closure_error_bu for r in self.runs if r.closure_error_bu is not None]
        n_rec = sum(r.recognitions for r in self.runs)
        n_wrong = sum(r.wrong_recognitions for r in self.runs)
        return {
            "mean_error_bu": float(np.mean([r.mean_error_bu for r in self.runs])),
            "max_error_bu": float(np.max([r.max_error_bu for r in self.runs])),
            "closure_error_bu": float(np.mean(closed)) if closed else None,
            "loop_closure_rate": float(np.mean([r.loop_closed for r in self.runs])),
            "mean_heading_error_deg": float(np.mean([r.mean_heading_error_deg for r in self.runs])),
            "recognition_precision": (n_rec - n_wrong) / n_rec if n_rec else None,
            "global_estimate_pct": float(np.mean([r.global_estimate_pct for r in self.runs])),
        }

    def to_json(self) -> dict:
        return {
            "experiment": "drift",
            "parameters": self.config.to_dict(),
            "runs": [r.to_json() for r in self.runs],
            "summary": self.summary,
        }


def summarise_run(record: ExplorationRecord, closure_radius: float = 3.0) -> DriftRun:
    """The drift figures of one exploration record."""
    errors = record.errors
    closure = record.loop_closure(closure_radius)
    before = after = None
    if closure is not None:
        pos = errors.position_bu
        before = float(pos[max(closure.step - 1, 0)])
        after = float(pos[closure.step])
    return DriftRun(
        seed=record.seed,
        mean_error_bu=errors.mean_position,
        max_error_bu=errors.max_position,
        mean_heading_error_deg=errors.mean_heading,
        place_cells=len(record.graph),
        loop_closed=closure is not None,
        closure_error_bu=before,
        closure_error_after_bu=after,
        recognitions=len(record.recognitions),
        wrong_recognitions=sum(r.judged and not r.correct for r in record.recognitions),
        steps=record.steps,
        elapsed_s=record.elapsed_s,
        record=record,
        steps_per_s_by_tenth=record.rates_by_tenth(),
        context_bytes_per_place_cell=(
            round(sum(record.graph[c].nbytes for c in record.graph.ids) / len(record.graph), 1)
            if len(record.graph)
            else None
        ),
        global_estimate_pct=round(errors.estimated_pct, 2) if errors.position_bu.size else 0.0,
    )


def run_one(
    config: DriftConfig,
    seed: int,
    progress: Callable[[int], None] | None = None,
    navigator: Navigator | None = None,
    on_step: Callable[[Navigator, Estimate], None] | None = None,
) -> DriftRun:
    """One exploration run of the drift experiment; ``navigator`` and ``on_step`` as in
    ``explore`` (a navigator loaded from a saved map, and its writer)."""
    record = explore(
        config.scenario,
        seed=seed,
        vision=vision_params(config.angle_noise_deg, config.depth_noise),
        params=config.params if navigator is None else None,
        max_steps=config.max_steps,
        progress=progress,
        navigator=navigator,
        on_step=on_step,
        odometry=config.odometry,
        blind=config.blind,
    )
    return summarise_run(record, config.closure_radius)


def run_drift(
    config: DriftConfig | None = None,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> DriftResult:
    """Every run of the experiment; ``jobs`` > 1 runs the seeds in parallel processes.

    ``progress(seed, step)`` is called during runs in this process, and once per finished run
    (with its number of steps) when the runs are in worker processes.
    """
    config = config or DriftConfig()
    seeds = config.seeds
    if jobs <= 1 or len(seeds) == 1:
        runs = [run_one(config, s, None if progress is None else _bind(progress, s)) for s in seeds]
    else:

        def finished(_: int, run: DriftRun) -> None:  # a worker's run has finished
            if progress is not None:
                progress(run.seed, run.steps)

        with ProcessExecutor(min(jobs, len(seeds))) as pool:
            runs = pool.map(partial(run_one, config), seeds, on_done=finished)
    return DriftResult(config, runs)


def _bind(progress: Callable[[int, int], None], seed: int) -> Callable[[int], None]:
    def report(step: int) -> None:
        progress(seed, step)

    return report
