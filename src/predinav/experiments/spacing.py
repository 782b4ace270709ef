"""Sec. 5.2 (Fig. 9): the effect of the grid spacing on precision and on sensitivity to noise.

For each spacing: the drift experiment's runs (mean and max error of the global estimate, how many
place cells, loop closure), and a noise-sensitivity probe: at poses along the route a place cell is
recorded, then the agent is observed again and again from a known offset with fresh perception
noise, and one module (Eq. 2 over the whole module) localises it. The spread (standard deviation)
of those estimates is the noise sensitivity; it is reported for the refined estimate and for the
paper's own estimate (Eq. 2's best pair and the 3 x 3 barycenter, Sec. 5.1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from typing import ClassVar

import numpy as np

from predinav.experiments.common import ExperimentConfig, resolve_scenario, vision_params
from predinav.experiments.drift import DriftConfig, run_one
from predinav.model.params import NavigatorParams, ParameterError
from predinav.parallel import ProcessExecutor
from predinav.sim.odometry import OdometryParams

PAPER_SPACINGS = (0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0)
"""Sec. 5.2 tests spacings from 0.1 to 1 BU."""


@dataclass(frozen=True)
class SpacingConfig(ExperimentConfig):
    """What the spacing experiment runs (``params``: the base parameters; the spacing of its
    first grid module is replaced). ``runs`` may be 0: the noise probe alone."""

    spacings: tuple[float, ...] = PAPER_SPACINGS
    probe_every: float = 4.0
    """Distance (BU) between probe poses along the route."""
    probe_repeats: int = 20
    """Noisy observations per probe pose."""
    probe_offset: tuple[float, float, float] = (0.3, -0.15, 2.0)
    """Where the agent is observed from, relative to the recorded pose: x forward, y left (BU),
    heading (deg). Inside the smallest module (0.1 BU spacing covers +-0.5 BU)."""
    figure_spacings: tuple[float, ...] = (0.1, 0.3, 0.9)
    """The spacings of Fig. 9."""
    max_steps: int | None = None
    odometry: OdometryParams | None = None
    """Simulated odometry given to the model in the drift runs (None: vision alone); the noise
    probe localises one module from single views and takes none."""

    min_runs: ClassVar[int] = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.spacings or any(not (math.isfinite(s) and s > 0) for s in self.spacings):
            raise ParameterError(f"SpacingConfig.spacings must be positive, got {self.spacings!r}")
        if not isinstance(self.probe_repeats, int) or self.probe_repeats < 2:
            raise ParameterError("SpacingConfig.probe_repeats must be an int >= 2")

    def params_for(self, spacing: float) -> NavigatorParams:
        modules = self.params.grid_modules
        first = replace(modules[0], spacing=float(spacing))
        return replace(self.params, grid_modules=(first, *modules[1:]))

    def to_dict(self) -> dict:
        return {
            "scenario": self.scenario,
            "spacings": list(self.spacings),
            "runs": self.runs,
            "seed": self.seed,
            "angle_noise_deg": self.angle_noise_deg,
            "depth_noise": self.depth_noise,
            "probe_every": self.probe_every,
            "probe_repeats": self.probe_repeats,
            "probe_offset": list(self.probe_offset),
            "max_steps": self.max_steps,
            "odometry": None if self.odometry is None else self.odometry.to_dict(),
            "model": self.params.to_dict(),
        }


@dataclass(frozen=True)
class ProbeResult:
    """Localisation of known offsets under fresh noise, for one spacing."""

    error_bu: float
    """Mean error of the refined estimate."""
    noise_sensitivity_bu: float
    """Spread of the refined estimate: RMS over probes of the per-probe standard deviation."""
    barycenter_error_bu: float
    barycenter_noise_sensitivity_bu: float
    """The same for the paper's estimate (best pair of Eq. 2 and the 3 x 3 barycenter)."""
    n_probes: int


@dataclass
class SpacingPoint:
    spacing: float
    mean_error_bu: float | None
    max_error_bu: float | None
    place_cells: float | None
    loop_closure_rate: float | None
    probe: ProbeResult

    def to_json(self) -> dict:
        return {
            "spacing": self.spacing,
            "mean_error_bu": self.mean_error_bu,
            "max_error_bu": self.max_error_bu,
            "mean_place_cells": self.place_cells,
            "loop_closure_rate": self.loop_closure_rate,
            "noise_sensitivity_bu": self.probe.noise_sensitivity_bu,
            "probe_error_bu": self.probe.error_bu,
            "barycenter_noise_sensitivity_bu": self.probe.barycenter_noise_sensitivity_bu,
            "barycenter_noise_sensitivity_cells": (
                self.probe.barycenter_noise_sensitivity_bu / self.spacing
            ),
            "barycenter_probe_error_bu": self.probe.barycenter_error_bu,
            "probes": self.probe.n_probes,
        }


@dataclass
class SpacingResult:
    config: SpacingConfig
    points: list[SpacingPoint]
    activities: dict[float, np.ndarray]
    """Fig. 9: the module's activity (N, N) at the figure's spacings."""

    def to_json(self) -> dict:
        return {
            "experiment": "spacing",
            "parameters": self.config.to_dict(),
            "spacings": [p.to_json() for p in self.points],
        }


def probe_poses(scenario, every: float) -> list[tuple[float, float, float]]:
    """Poses (x, y, heading) every ``every`` BU along the route's segments, facing along them."""
    wp = np.asarray(scenario.waypoints, float)
    poses = []
    for a, b in zip(wp[:-1], wp[1:], strict=True):
        d = b - a
        length = float(np.hypot(*d))
        if length < 1e-9:
            continue
        h = math.atan2(d[1], d[0])
        for u in np.arange(0.5 * every, length, every):
            p = a + d * (u / length)
            poses.append((float(p[0]), float(p[1]), h))
    return poses


def _module_probe(
    config: SpacingConfig, spacing: float, seed: int
) -> tuple[ProbeResult, np.ndarray]:
    from predinav.model.grid_module import GridModule
    from predinav.model.head_direction import HeadDirectionCells
    from predinav.model.place_cell import PlaceCell
    from predinav.sim import Pose, Simulation

    scenario = resolve_scenario(config.scenario)
    vision = vision_params(config.angle_noise_deg, config.depth_noise)
    base = config.params.grid_modules[0]
    gparams = replace(base, spacing=float(spacing))
    dx, dy, dh = config.probe_offset
    truth = np.array([dx, dy])
    hd = HeadDirectionCells(config.params.head_direction)
    idx, angles = hd.window(math.radians(dh), 15.0)
    refined: list[np.ndarray] = []
    bary: list[np.ndarray] = []
    figure_activity = np.zeros((gparams.size, gparams.size))
    rng_seq = np.random.SeedSequence(seed)
    poses = probe_poses(scenario, config.probe_every)
    for x, y, h in poses:
        c, s = math.cos(h), math.sin(h)
        ox, oy = x + c * dx - s * dy, y + s * dx + c * dy
        if not (
            scenario.world.is_free(x, y, scenario.radius)
            and scenario.world.is_free(ox, oy, scenario.radius)
        ):
            continue
        child = rng_seq.spawn(1)[0]
        rec = Simulation(scenario, vision, child, start=Pose(x, y, h)).observe().context
        if rec.is_empty:
            continue
        sim = Simulation(
            scenario, vision, child.spawn(1)[0], start=Pose(ox, oy, h + math.radians(dh))
        )
        module = GridModule(gparams)
        module.load(PlaceCell(0, rec.types, rec.xy))
        module_b = GridModule(replace(gparams, refinement=False))
        module_b.load(PlaceCell(0, rec.types, rec.xy))
        est_r, est_b = [], []
        for _ in range(config.probe_repeats):
            ctx = sim.observe().context
            m = module.localise(ctx.types, ctx.xy, angles, idx, np.zeros(2), None)
            mb = module_b.localise(ctx.types, ctx.xy, angles, idx, np.zeros(2), None)
            if m is None or mb is None:
                continue
            est_r.append(m.position)
            est_b.append(mb.position)
            if not refined and len(est_r) == 1:  # the first usable probe: Fig. 9
                figure_activity = module.full_activity(ctx.types, ctx.xy, m.heading).copy()
        if len(est_r) >= 2:
            refined.append(np.array(est_r))
            bary.append(np.array(est_b))

    def stats(groups: list[np.ndarray]) -> tuple[float, float]:
        if not groups:
            return float("nan"), float("nan")
        err = float(np.mean([np.mean(np.hypot(*(g - truth).T)) for g in groups]))
        spread = float(np.sqrt(np.mean([np.sum(np.var(g, axis=0)) for g in groups])))
        return err, spread

    e_r, s_r = stats(refined)
    e_b, s_b = stats(bary)
    return ProbeResult(e_r, s_r, e_b, s_b, len(refined)), figure_activity


def _spacing_point(config: SpacingConfig, spacing: float) -> tuple[SpacingPoint, np.ndarray]:
    probe, activity = _module_probe(config, spacing, config.seed)
    if config.runs:
        drift_cfg = DriftConfig(
            scenario=config.scenario,
            runs=config.runs,
            seed=config.seed,
            angle_noise_deg=config.angle_noise_deg,
            depth_noise=config.depth_noise,
            params=config.params_for(spacing),
            max_steps=config.max_steps,
            odometry=config.odometry,
        )
        runs = [run_one(drift_cfg, s) for s in drift_cfg.seeds]
        point = SpacingPoint(
            spacing=float(spacing),
            mean_error_bu=float(np.mean([r.mean_error_bu for r in runs])),
            max_error_bu=float(np.max([r.max_error_bu for r in runs])),
            place_cells=float(np.mean([r.place_cells for r in runs])),
            loop_closure_rate=float(np.mean([r.loop_closed for r in runs])),
            probe=probe,
        )
    else:
        point = SpacingPoint(float(spacing), None, None, None, None, probe)
    return point, activity


def run_spacing(
    config: SpacingConfig | None = None,
    jobs: int = 1,
    progress: Callable[[float], None] | None = None,
) -> SpacingResult:
    """Every spacing; ``jobs`` > 1 runs spacings in parallel processes. ``progress(spacing)`` is
    called before each spacing that runs in this process, or when a worker has finished one."""
    config = config or SpacingConfig()
    spacings = list(dict.fromkeys([*config.spacings, *config.figure_spacings]))
    if jobs <= 1:
        out = []
        for s in spacings:
            if progress is not None:
                progress(s)
            out.append(_spacing_point(config, s))
    else:

        def finished(i: int, _: object) -> None:  # finished in a worker
            if progress is not None:
                progress(spacings[i])

        with ProcessExecutor(jobs) as pool:
            out = pool.map(partial(_spacing_point, config), spacings, on_done=finished)
    by_spacing = dict(zip(spacings, out, strict=True))
    points = [by_spacing[s][0] for s in config.spacings]
    activities = {s: by_spacing[s][1] for s in config.figure_spacings}
    return SpacingResult(config, points, activities)
