"""The experiments a sweep can run, each through its public function, one run per point.

A :class:`SweepExperiment` says which figures a run reports (the table's columns), which
parameter roots it takes besides the model's (``vision.`` for the simulator's perception noise,
``task.`` for the controllers), and how a point becomes the experiment's configuration. Building
the configuration runs the dataclasses' own checks, so a sweep builds every point's configuration
before the first run starts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from predinav.sweep.paths import with_value

if TYPE_CHECKING:
    from predinav.sweep.spec import Point

VISION_FIELDS = ("angle_noise_deg", "depth_noise")
"""The perception noise the experiments take (``ExperimentConfig``), as ``vision.FIELD``."""

NOT_YET_AVAILABLE = ("kidnap", "generalise")
"""Experiments a sweep will run once the library has them."""


@dataclass(frozen=True)
class SweepExperiment:
    name: str
    figures: tuple[str, ...]
    """The figures one run reports, in the table's column order."""
    roots: tuple[str, ...]
    """Parameter roots besides the model's (``vision``, ``task``)."""
    uses_scenarios: bool
    build: Callable[[Point], Any]
    """The experiment's configuration of a point (raises the dataclasses' errors)."""
    run: Callable[[Any, Point], dict]
    """One run of a built configuration: the figures by name."""
    base_model: Callable[[], Any]
    """The model parameters the point's overrides apply to."""
    base_roots: Callable[[], dict[str, Any]]
    """The dataclass instance each extra root's paths are checked against."""


def _split(point: Point) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """A point's overrides split by root: (model, vision, task); the prefix removed."""
    model, vision, task = {}, {}, {}
    for path, value in point.values:
        root, _, rest = path.partition(".")
        if root == "vision":
            vision[rest] = value
        elif root == "task":
            task[rest] = value
        else:
            model[path] = value
    return model, vision, task


def _apply(base: Any, overrides: dict[str, Any]) -> Any:
    for path, value in overrides.items():
        base = with_value(base, path, value)
    return base


def _navigator_params():
    from predinav.model.params import NavigatorParams

    return NavigatorParams()


def _vision_root() -> dict[str, Any]:
    from predinav.sim import VisionParams

    return {"vision": VisionParams()}


def _task_roots() -> dict[str, Any]:
    from predinav.tasks import TaskParams

    return {**_vision_root(), "task": TaskParams()}


def _noise(vision: dict[str, Any]) -> dict[str, float]:
    from predinav.experiments.common import ExperimentConfig

    base = ExperimentConfig()
    return {f: vision.get(f, getattr(base, f)) for f in VISION_FIELDS}


# drift -------------------------------------------------------------------------------------------
DRIFT_FIGURES = (
    "mean_error_bu",
    "max_error_bu",
    "mean_heading_error_deg",
    "place_cells",
    "loop_closed",
    "closure_error_bu",
    "closure_error_after_bu",
    "recognitions",
    "wrong_recognitions",
    "steps",
)


def _drift_build(point: Point):
    from predinav.experiments.drift import DriftConfig

    model, vision, _ = _split(point)
    return DriftConfig(
        scenario=point.scenario,
        runs=1,
        seed=point.seed,
        params=_apply(_navigator_params(), model),
        max_steps=point.max_steps,
        **_noise(vision),
    )


def _drift_run(config, point: Point) -> dict:
    from predinav.experiments.drift import run_one

    figures = run_one(config, point.seed).to_json()
    return {k: figures[k] for k in DRIFT_FIGURES}


# the task experiments ----------------------------------------------------------------------------
TASK_FIGURES = {
    "repeat": ("reached", "mean_deviation_bu", "max_deviation_bu", "steps"),
    "homing": ("reached", "final_error_bu", "steps", "new_place_cells", "recognitions"),
    "robustness": (
        "reached",
        "mean_deviation_bu",
        "max_deviation_bu",
        "reference_reached",
        "steps",
    ),
    "shortcut": (
        "reached",
        "path_length_bu",
        "graph_route_length_bu",
        "linked",
        "steps",
        "new_place_cells",
        "recognitions",
        "final_error_bu",
    ),
}


def _task_build(name: str) -> Callable[[Point], Any]:
    def build(point: Point):
        from predinav.experiments.homing import homing_config
        from predinav.experiments.repeat import TaskConfig
        from predinav.experiments.robustness import robustness_config
        from predinav.experiments.shortcut import shortcut_config
        from predinav.tasks import TaskParams

        factory = {
            "repeat": TaskConfig,
            "homing": homing_config,
            "robustness": robustness_config,
            "shortcut": shortcut_config,
        }[name]
        model, vision, task = _split(point)
        return factory(
            scenario=point.scenario,
            runs=1,
            seed=point.seed,
            params=_apply(_navigator_params(), model),
            task=_apply(TaskParams(), task),
            **_noise(vision),
        )

    return build


def _task_run(name: str) -> Callable[[Any, Point], dict]:
    def run(config, point: Point) -> dict:
        from predinav.experiments.homing import homing_run
        from predinav.experiments.repeat import repeat_run
        from predinav.experiments.robustness import robustness_run
        from predinav.experiments.shortcut import shortcut_run

        fn = {
            "repeat": repeat_run,
            "homing": homing_run,
            "robustness": robustness_run,
            "shortcut": shortcut_run,
        }[name]
        figures = fn(config, point.seed).figures
        return {k: figures[k] for k in TASK_FIGURES[name]}

    return run


# track -------------------------------------------------------------------------------------------
TRACK_FIGURES = (
    "mean_error_bu",
    "max_error_bu",
    "final_error_bu",
    "mean_heading_error_deg",
    "place_cells",
    "recognitions",
    "wrong_recognitions",
    "global_estimate_pct",
    "path_length_bu",
    "steps",
)


def _track_build(point: Point):
    from predinav.motion import TrackConfig
    from predinav.motion.sources import import_ratinabox

    import_ratinabox()  # both motions come from RatInABox: say so before any run
    model, vision, _ = _split(point)
    return TrackConfig(**_noise(vision)), _apply(_navigator_params(), model)


def _track_run(config, point: Point) -> dict:
    from predinav.motion import track_motion

    track, params = config
    figures = track_motion(
        point.scenario, point.motion, point.max_steps, point.seed, config=track, params=params
    ).summary()
    return {k: figures[k] for k in TRACK_FIGURES}


# killian -----------------------------------------------------------------------------------------
KILLIAN_FIGURES = (
    "scans",
    "place_cells",
    "rpe_trans_pct",
    "rpe_rot_deg_per_m",
    "ate_rmse_m",
    "closures_found",
    "closures_true",
    "closure_recall",
    "no_estimate_scans",
    "model_seconds",
)


def _building_params():
    from predinav.experiments.killian import building_params

    return building_params()


def _killian_build(point: Point):
    from predinav.experiments.killian import KillianConfig

    model, _, _ = _split(point)
    return KillianConfig(scans=point.scans, params=_apply(_building_params(), model))


def _killian_run(config, point: Point) -> dict:
    from predinav.experiments.killian import run

    s = run(config).summary()
    model = s["model"]
    closures = model["loop_closures"]
    return {
        "scans": s["scans"],
        "place_cells": s["place_cells"],
        "rpe_trans_pct": model["rpe_trans_pct"],
        "rpe_rot_deg_per_m": model["rpe_rot_deg_per_m"],
        "ate_rmse_m": model["ate_rmse_m"],
        "closures_found": closures["found"],
        "closures_true": closures["true_positive"],
        "closure_recall": closures["recall"],
        "no_estimate_scans": s["no_estimate_scans"],
        "model_seconds": s["seconds"],
    }


EXPERIMENTS: dict[str, SweepExperiment] = {
    "drift": SweepExperiment(
        "drift", DRIFT_FIGURES, ("vision",), True, _drift_build, _drift_run,
        _navigator_params, _vision_root,
    ),
    **{
        name: SweepExperiment(
            name, figures, ("vision", "task"), True, _task_build(name), _task_run(name),
            _navigator_params, _task_roots,
        )
        for name, figures in TASK_FIGURES.items()
    },
    "track": SweepExperiment(
        "track", TRACK_FIGURES, ("vision",), True, _track_build, _track_run,
        _navigator_params, _vision_root,
    ),
    "killian": SweepExperiment(
        "killian", KILLIAN_FIGURES, (), False, _killian_build, _killian_run,
        _building_params, dict,
    ),
}  # fmt: skip
"""Every experiment a sweep runs, by the name a spec gives."""
