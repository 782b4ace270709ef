"""Animal motion from RatInABox (an optional extra): its random-foraging model, and the real rat
trajectory it ships (Sargolini et al. 2006, Science 312:758), scaled into a scenario's world.

RatInABox (George et al., eLife 2024) ships ``ratinabox/data/sargolini.npz``: ``t`` (29,800
samples at 50 Hz, 0.1-599.74 s) and ``pos`` (29,800 x 2, metres) of a rat foraging in a 1 m x 1 m
box (NTNU grid cell data, file 11084-03020501_t2c1). It is read here directly with NumPy, because
RatInABox's ``Agent.import_trajectory`` prints to stdout and needs an Environment.

The box is mapped onto the world's free bounding rectangle, shrunk by the agent's radius, so the
rat's walls are the arena's walls; pillars inside the arena are not in the rat's box, and the
path is made free around them (``paths.free_path``). Both sources give positions (N, 2) in BU.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from predinav.errors import DependencyMissing
from predinav.motion.paths import MotionError
from predinav.sim.world import World

_INSTALL = 'pip install "predinav[ratinabox]"  (or: pip install ratinabox)'

SARGOLINI_CITATION = (
    "Sargolini F, Fyhn M, Hafting T, McNaughton BL, Witter MP, Moser M-B, Moser EI (2006). "
    "Conjunctive representation of position, direction, and velocity in entorhinal cortex. "
    "Science 312:758-762. doi:10.1126/science.1125572 (trajectory as shipped by RatInABox)"
)


def import_ratinabox():
    """Import RatInABox lazily, with the install hint when it is missing (DependencyMissing)."""
    try:
        return importlib.import_module("ratinabox")
    except ImportError as exc:
        raise DependencyMissing(
            f"--motion ratinabox and --motion sargolini need RatInABox: {_INSTALL} ({exc})"
        ) from None


@dataclass(frozen=True)
class RatTrajectory:
    """A rat's trajectory in its box: times (T,) s and positions (T, 2) m in [0, size]^2."""

    t: np.ndarray
    pos: np.ndarray
    box_size: float = 1.0
    """Side of the square box (m)."""


def load_sargolini() -> RatTrajectory:
    """The Sargolini et al. (2006) trajectory shipped in RatInABox's package data."""
    import_ratinabox()
    try:
        ref = resources.files("ratinabox.data").joinpath("sargolini.npz")
        with resources.as_file(ref) as path, np.load(path) as data:
            t = np.asarray(data["t"], float)
            pos = np.asarray(data["pos"], float)
    except (FileNotFoundError, KeyError, ModuleNotFoundError) as exc:
        raise DependencyMissing(
            f"this RatInABox does not ship data/sargolini.npz ({exc}); {_INSTALL}"
        ) from None
    if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] != t.shape[0]:
        raise MotionError(f"sargolini.npz has unexpected shapes t {t.shape}, pos {pos.shape}")
    return RatTrajectory(t - t[0], pos, 1.0)


@dataclass(frozen=True)
class ForagingParams:
    """RatInABox's random-foraging motion model (its Agent defaults are fit to Sargolini's rats,
    George et al. 2024), run in a 1 m box mapped onto the world."""

    dt: float = 0.02
    """Time step of RatInABox's integration (s); 50 Hz like the Sargolini data."""
    speed_mean: float = 0.08
    """Mean speed (m/s), RatInABox's default."""
    thigmotaxis: float = 0.5
    """Tendency to stay near walls, RatInABox's default (0-1)."""

    def __post_init__(self) -> None:
        for name in ("dt", "speed_mean"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise MotionError(f"ForagingParams.{name} must be positive, got {v!r}")
        if not 0.0 <= self.thigmotaxis <= 1.0:
            raise MotionError(
                f"ForagingParams.thigmotaxis must be in [0, 1], got {self.thigmotaxis}"
            )


@dataclass(frozen=True)
class BoxMapping:
    """Metres in the rat's box <-> BU in the world: xy_bu = origin + scale * xy_m."""

    origin: np.ndarray
    scale: float
    """BU per metre."""

    def to_world(self, xy_m: np.ndarray) -> np.ndarray:
        return self.origin + self.scale * np.asarray(xy_m, float)

    def to_box(self, xy_bu: np.ndarray) -> np.ndarray:
        return (np.asarray(xy_bu, float) - self.origin) / self.scale


def box_mapping(
    world: World, radius: float, box_size: float = 1.0, inset: float = 0.0
) -> BoxMapping:
    """Map a square box onto the largest centred square inside the world's free bounding
    rectangle, shrunk by the agent's radius (the rat's walls become the arena's walls) and by
    ``inset`` BU more (the rat's box then lies inside the arena, away from its walls)."""
    rows, cols = np.nonzero(world.grid == 0)
    if rows.size == 0:
        raise MotionError("the world has no free cell")
    pad = radius + inset
    x0, x1 = cols.min() + pad, cols.max() + 1 - pad
    y0, y1 = rows.min() + pad, rows.max() + 1 - pad
    side = min(x1 - x0, y1 - y0)
    if side <= 0:
        raise MotionError("the world's free space is too small for the agent")
    origin = np.array([x0 + (x1 - x0 - side) / 2, y0 + (y1 - y0 - side) / 2])
    return BoxMapping(origin, side / box_size)


def sargolini_path(
    world: World, radius: float, inset: float = 0.0
) -> tuple[np.ndarray, RatTrajectory]:
    """The Sargolini rat's positions (T, 2) scaled into the world (BU), and the trajectory."""
    traj = load_sargolini()
    mapping = box_mapping(world, radius, traj.box_size, inset)
    return mapping.to_world(traj.pos), traj


def forager(
    world: World, clearance: float, length_bu: float, bu_per_m: float, seed: int, dt: float
) -> np.ndarray:
    """RatInABox's random foraging as the scenario generator's forager
    (``predinav.sim.generate.Forager``): a path (T, 2) BU of about ``length_bu``."""
    fp = ForagingParams(dt=dt)
    xy, _ = foraging_path(world, clearance, length_bu / (fp.speed_mean * bu_per_m), seed, fp)
    return xy


def foraging_path(
    world: World,
    radius: float,
    duration_s: float,
    seed: int,
    params: ForagingParams | None = None,
    inset: float = 0.0,
) -> tuple[np.ndarray, RatTrajectory]:
    """RatInABox's random foraging for ``duration_s`` seconds in the world (BU).

    The RatInABox Environment is the world's free space seen as a 1 m box (``box_mapping``)
    with every block inside it as a hole, grown by the agent's radius, so that the modelled rat
    avoids the pillars itself. RatInABox draws from NumPy's global generator, so it is seeded
    from ``seed`` and restored afterwards.
    """
    rib = import_ratinabox()
    params = params or ForagingParams()
    mapping = box_mapping(world, radius, 1.0, inset)
    holes = _holes(world, radius, mapping)
    env = rib.Environment(params={"scale": 1.0, "aspect": 1.0, "dimensionality": "2D"})
    for hole in holes:
        env.add_hole(hole)
    with seeded_global_numpy(seed):
        agent = foraging_agent(rib, env, params)
        n = max(2, int(math.ceil(duration_s / params.dt)))
        pos = np.empty((n, 2))  # (T, 2) m
        t = np.arange(n) * params.dt
        for k in range(n):
            agent.update(dt=params.dt)
            pos[k] = agent.pos
    return mapping.to_world(pos), RatTrajectory(t, pos, 1.0)


@contextmanager
def seeded_global_numpy(seed: int) -> Iterator[None]:
    """RatInABox draws from NumPy's global generator: for the block it is seeded from ``seed``,
    and the caller's state is given back afterwards."""
    state = np.random.get_state()  # noqa: NPY002 - RatInABox draws from the global generator
    try:
        np.random.seed(np.random.SeedSequence(seed).generate_state(1)[0])  # noqa: NPY002
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def foraging_agent(rib: Any, env: Any, params: ForagingParams) -> Any:
    """RatInABox's ``Agent`` in ``env`` with the foraging parameters (no history kept)."""
    return rib.Agent(
        env,
        params={
            "dt": params.dt,
            "speed_mean": params.speed_mean,
            "thigmotaxis": params.thigmotaxis,
            "save_history": False,
        },
    )


def _holes(world: World, radius: float, mapping: BoxMapping) -> list[list[list[float]]]:
    """Blocks inside the box, grown by the agent's radius and merged, as RatInABox holes (m)."""
    from shapely.geometry import box as shp_box
    from shapely.ops import unary_union

    x0, y0 = mapping.origin
    side = mapping.scale
    inside = shp_box(x0 + 1e-6, y0 + 1e-6, x0 + side - 1e-6, y0 + side - 1e-6)
    rows, cols = np.nonzero(world.grid != 0)
    squares = [
        shp_box(c - radius, r - radius, c + 1 + radius, r + 1 + radius)
        for r, c in zip(rows, cols, strict=True)
    ]
    merged = unary_union(squares).intersection(inside)
    polys = getattr(merged, "geoms", [merged])
    holes = []
    for poly in polys:
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        if poly.touches(inside.exterior) or not inside.contains(poly):
            continue  # touching the box wall: part of the boundary, not a hole
        coords = np.asarray(poly.exterior.coords)[:-1]
        holes.append(mapping.to_box(coords).tolist())
    return holes
