"""Generalisation: the drift experiment (Sec. 5.3) once in each of many generated worlds.

The bundled scenarios are few, and the model's defaults were chosen on ``loop``. Here the worlds
come from the scenario generator (``predinav.sim.generate``), seeds ``seed .. seed + worlds - 1``
of each kind, so nobody can tune to them; each is explored once along its planned route with the
default parameters (the perception noise seeded by the world's seed), through the drift
experiment's own ``run_one``. Per world: the drift figures, the loop closures (recognitions of an
older place cell) and the wrong ones (the recognised cell's frame, taken at its creation's true
pose, puts the agent more than 1 BU from where it truly is: ``Recognition.correct``), and
whether the run was lost (its last estimate more than ``lost_bu`` off, or none).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np

from predinav.experiments.common import ExplorationRecord
from predinav.experiments.drift import DriftConfig, run_one
from predinav.model.params import NavigatorParams, ParameterError
from predinav.sim.odometry import OdometryParams
from predinav.sim.simulation import BlindSpan

ALL_KINDS: tuple[str, ...] = ("rooms", "maze", "arena")
"""What ``--kind all`` runs: every kind but ``campus`` (a campus run takes an hour or more)."""

KINDS: tuple[str, ...] = ("rooms", "maze", "arena", "campus")

WRONG_CLOSURE_BU = 1.0
"""A closure is wrong when it puts the agent more than this far from its true position; the
threshold of ``Recognition.correct`` (a test holds them equal)."""


@dataclass(frozen=True)
class GeneraliseConfig:
    """Which worlds and how they are run: ``worlds`` seeds from ``seed`` of each of ``kinds``,
    at ``size`` (None: each kind's default), with the drift experiment's defaults."""

    kinds: tuple[str, ...] = ("rooms",)
    worlds: int = 20
    seed: int = 0
    size: tuple[int, int] | None = None
    angle_noise_deg: float = 0.5
    depth_noise: float = 0.01
    params: NavigatorParams = field(default_factory=NavigatorParams)
    max_steps: int | None = None
    lost_bu: float = 3.0
    """A run is lost when its last estimate is more than this far (BU) from the truth."""
    odometry: OdometryParams | None = None
    """A simulated self-motion sensor fused with vision (``DriftConfig.odometry``)."""
    blind: BlindSpan | None = None
    """Views that reach the model empty (``DriftConfig.blind``)."""

    def __post_init__(self) -> None:
        from predinav.sim.generate import check_request

        if not self.kinds or any(k not in KINDS for k in self.kinds):
            raise ParameterError(
                f"GeneraliseConfig.kinds must be some of {', '.join(KINDS)}, got {self.kinds!r}"
            )
        if not isinstance(self.worlds, int) or self.worlds < 1:
            raise ParameterError(
                f"GeneraliseConfig.worlds must be an int >= 1, got {self.worlds!r}"
            )
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"GeneraliseConfig.seed must be an int >= 0, got {self.seed!r}")
        if not (math.isfinite(self.lost_bu) and self.lost_bu > 0):
            raise ParameterError(f"GeneraliseConfig.lost_bu must be > 0, got {self.lost_bu!r}")
        for kind in self.kinds:
            check_request(kind, self.seed, self.size, "plan")

    def worlds_to_run(self) -> list[tuple[str, int]]:
        """(kind, world seed) of every run, kind by kind."""
        return [(k, self.seed + i) for k in self.kinds for i in range(self.worlds)]

    def scenario_name(self, kind: str, seed: int) -> str:
        """The generated world's scenario name (``generate:KIND:SEED[:WxH]``)."""
        tail = "" if self.size is None else f":{self.size[0]}x{self.size[1]}"
        return f"generate:{kind}:{seed}{tail}"

    def drift_config(self, kind: str, seed: int) -> DriftConfig:
        return DriftConfig(
            scenario=self.scenario_name(kind, seed),
            runs=1,
            seed=seed,
            angle_noise_deg=self.angle_noise_deg,
            depth_noise=self.depth_noise,
            params=self.params,
            max_steps=self.max_steps,
            odometry=self.odometry,
            blind=self.blind,
        )

    def to_dict(self) -> dict:
        out = self._to_dict()
        if self.odometry is not None:  # only when used: a run without writes what it always did
            out["odometry"] = self.odometry.to_dict()
        if self.blind is not None:
            out["blind"] = self.blind.to_dict()
        return out

    def _to_dict(self) -> dict:
        return {
            "kinds": list(self.kinds),
            "worlds": self.worlds,
            "seed": self.seed,
            "size": None if self.size is None else list(self.size),
            "angle_noise_deg": self.angle_noise_deg,
            "depth_noise": self.depth_noise,
            "max_steps": self.max_steps,
            "lost_bu": self.lost_bu,
            "wrong_closure_bu": WRONG_CLOSURE_BU,
            "model": self.params.to_dict(),
        }


@dataclass
class GeneraliseRun:
    """The figures of one world, its record and its world (for the figure)."""

    world_seed: int
    kind: str
    size: tuple[int, int]
    route_length_bu: float
    mean_error_bu: float
    max_error_bu: float
    mean_heading_error_deg: float
    place_cells: int
    loop_closures: int
    wrong_closures: int
    lost: bool
    final_error_bu: float
    steps: int
    seconds: float
    """Wall time of the exploration (s)."""
    global_estimate_pct: float
    """Share of the steps with a global estimate (%; the errors are over these only)."""
    record: ExplorationRecord
    world: object
    """The sim World the run explored."""

    def to_json(self) -> dict:
        return {
            "world_seed": self.world_seed,
            "kind": self.kind,
            "size": list(self.size),
            "route_length_bu": round(self.route_length_bu, 3),
            "mean_error_bu": self.mean_error_bu,
            "max_error_bu": self.max_error_bu,
            "mean_heading_error_deg": self.mean_heading_error_deg,
            "place_cells": self.place_cells,
            "loop_closures": self.loop_closures,
            "wrong_closures": self.wrong_closures,
            "lost": self.lost,
            "global_estimate_pct": self.global_estimate_pct,
            "steps": self.steps,
            "seconds": round(self.seconds, 3),
        }


def _spread(values: list[float]) -> dict:
    v = np.asarray(values, dtype=float)
    return {
        "median": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "max": float(np.max(v)),
    }


def summarise(runs: list[GeneraliseRun]) -> dict:
    """Median, 90th percentile (linear interpolation) and maximum of the runs' mean and max
    errors; the total of wrong closures; how many runs were lost; the least share of steps with
    a global estimate (a run lost in a fragment of its own has none)."""
    return {
        "mean_error_bu": _spread([r.mean_error_bu for r in runs]),
        "max_error_bu": _spread([r.max_error_bu for r in runs]),
        "wrong_closures": int(sum(r.wrong_closures for r in runs)),
        "lost": int(sum(r.lost for r in runs)),
        "global_estimate_pct_min": float(min(r.global_estimate_pct for r in runs)),
    }


@dataclass
class GeneraliseResult:
    config: GeneraliseConfig
    runs: list[GeneraliseRun]

    @property
    def summary(self) -> dict:
        return summarise(self.runs)

    def summary_by_kind(self) -> dict:
        return {k: summarise([r for r in self.runs if r.kind == k]) for k in self.config.kinds}

    def to_json(self) -> dict:
        return {
            "experiment": "generalise",
            "parameters": self.config.to_dict(),
            "runs": [r.to_json() for r in self.runs],
            "summary": self.summary,
            "summary_by_kind": self.summary_by_kind(),
        }


def run_world(config: GeneraliseConfig, kind: str, seed: int) -> GeneraliseRun:
    """The drift experiment once in generated world ``seed`` of ``kind``."""
    from predinav.sim.scenario import load_scenario

    scenario = load_scenario(config.scenario_name(kind, seed))
    pts = np.vstack([[scenario.start.x, scenario.start.y], scenario.waypoints])
    route_length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
    drift = run_one(config.drift_config(kind, seed), seed)
    final = float(drift.record.errors.position_bu[-1])
    lost = not (math.isfinite(final) and final <= config.lost_bu)
    return GeneraliseRun(
        world_seed=seed,
        kind=kind,
        size=(scenario.world.width, scenario.world.height),
        route_length_bu=route_length,
        mean_error_bu=drift.mean_error_bu,
        max_error_bu=drift.max_error_bu,
        mean_heading_error_deg=drift.mean_heading_error_deg,
        place_cells=drift.place_cells,
        loop_closures=drift.recognitions,
        wrong_closures=drift.wrong_recognitions,
        lost=lost,
        final_error_bu=final,
        steps=drift.steps,
        seconds=drift.elapsed_s,
        global_estimate_pct=drift.global_estimate_pct,
        record=drift.record,
        world=scenario.world,
    )


def run_generalise(
    config: GeneraliseConfig | None = None,
    jobs: int = 1,
    progress: Callable[[GeneraliseRun], None] | None = None,
) -> GeneraliseResult:
    """Every world of the experiment, ``jobs`` at a time in worker processes when > 1;
    ``progress(run)`` is called as each world finishes."""
    config = config or GeneraliseConfig()
    todo = config.worlds_to_run()
    done: dict[tuple[str, int], GeneraliseRun] = {}
    if jobs <= 1 or len(todo) == 1:
        for kind, seed in todo:
            done[kind, seed] = run = run_world(config, kind, seed)
            if progress is not None:
                progress(run)
    else:
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo))) as pool:
            futures = {pool.submit(run_world, config, k, s): (k, s) for k, s in todo}
            for fut in as_completed(futures):
                done[futures[fut]] = run = fut.result()
                if progress is not None:
                    progress(run)
    return GeneraliseResult(config, [done[t] for t in todo])
