"""The agent's eye (Sec. 5.1): 180 degrees of rays, the polar image and the context.

``Eye.observe`` casts the rays (exact grid traversal), extracts the cues from the ray data
(``predinav.perception``), then passes each cue through seeded noise and the tanh depth model.
Defaults follow the paper (180 degrees, one ray per degree) and ``docs/interpretation.md`` ("The
visual system": 0.5 degree bearing noise, 1 % depth noise; noise-free is 0, never a default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from predinav.context import Context
from predinav.errors import PredinavError
from predinav.perception.cues import CueParams, _face_cues_unchecked
from predinav.perception.depth import encode_depth, perceive
from predinav.self_motion import SelfMotion
from predinav.sim.agent import Pose
from predinav.sim.raycast import RayScan, cast_rays
from predinav.sim.world import World


@dataclass(frozen=True)
class VisionParams:
    """Parameters of the visual system.

    - ``fov_deg``: field of view, 180 degrees (Sec. 5.1).
    - ``n_rays``: rays across it; None = one per degree (Sec. 5.1: 1 degree resolution). Ray k
      looks at ``-fov/2 + (k + 1/2) fov / n_rays`` (egocentric, CCW, 0 = ahead).
    - ``max_range``: BU; nothing farther is seen (50 BU exceeds every bundled world).
    - ``depth_scale``, ``depth_levels``: perceived depth d' = tanh(d / depth_scale) quantised to
      ``depth_levels`` steps (Sec. 5.1 writes tanh(d) in image units; we keep a scale in BU). With
      10 BU and 256 levels the depth resolution is 0.04 BU at 3 BU, 0.1 BU at 10 BU, 0.6 BU at
      20 BU, 3.9 BU at 30 BU, and every depth beyond about 35 BU reads as 34.7 BU.
    - ``angle_noise_deg``: standard deviation of each cue's bearing noise, 0.5 degree.
    - ``depth_noise``: standard deviation of each cue's multiplicative depth noise, 0.01.
    - ``min_rays_per_face``: a face seen by fewer rays gives no face cue (1: every face seen).
    """

    fov_deg: float = 180.0
    n_rays: int | None = None
    max_range: float = 50.0
    depth_scale: float = 10.0
    depth_levels: int = 256
    angle_noise_deg: float = 0.5
    depth_noise: float = 0.01
    min_rays_per_face: int = 1

    def __post_init__(self) -> None:
        if not 0 < self.fov_deg <= 360:
            raise PredinavError(f"VisionParams.fov_deg must be in (0, 360], got {self.fov_deg}")
        if self.n_rays is not None and self.n_rays < 2:
            raise PredinavError(f"VisionParams.n_rays must be >= 2, got {self.n_rays}")
        if not self.max_range > 0:
            raise PredinavError(f"VisionParams.max_range must be > 0, got {self.max_range}")
        if not self.depth_scale > 0:
            raise PredinavError(f"VisionParams.depth_scale must be > 0, got {self.depth_scale}")
        if self.depth_levels < 2:
            raise PredinavError(f"VisionParams.depth_levels must be >= 2, got {self.depth_levels}")
        if not self.angle_noise_deg >= 0:
            raise PredinavError(
                f"VisionParams.angle_noise_deg must be >= 0, got {self.angle_noise_deg}"
            )
        if not self.depth_noise >= 0:
            raise PredinavError(f"VisionParams.depth_noise must be >= 0, got {self.depth_noise}")
        if self.min_rays_per_face < 1:
            raise PredinavError(
                f"VisionParams.min_rays_per_face must be >= 1, got {self.min_rays_per_face}"
            )

    @property
    def ray_count(self) -> int:
        """The number of rays (``n_rays`` or one per degree)."""
        return self.n_rays if self.n_rays is not None else max(2, int(round(self.fov_deg)))

    @property
    def angles(self) -> np.ndarray:
        """Egocentric ray angles (rad), increasing (right to left)."""
        n = self.ray_count
        fov = math.radians(self.fov_deg)
        return -0.5 * fov + (np.arange(n) + 0.5) * (fov / n)

    @property
    def angle_noise(self) -> float:
        """Bearing noise standard deviation in radians."""
        return math.radians(self.angle_noise_deg)

    @property
    def cue_params(self) -> CueParams:
        """The cue detector's parameters for this eye."""
        return CueParams(min_rays_per_face=self.min_rays_per_face, max_range=self.max_range)


@dataclass(frozen=True, eq=False)
class Observation:
    """One view: the rays, the polar image and the context.

    - ``scan``: the RayScan (egocentric angles; world-frame hit points and normals).
    - ``polar_depth`` (n,): perceived quantised tanh depth per ray (1.0 where nothing is seen),
      with the same multiplicative depth noise as the cues: the polar view of Figure 8b.
    - ``context``: the perceived cues (noise and depth model applied), egocentric: the model's
      input.
    - ``exact_context``: the same cues without noise or quantisation, for tests and evaluation
      only (it is ground truth).
    - ``motion``: what the self-motion sensor measured since the previous view (None: no
      sensor, or the first view); ``Simulation.observe`` fills it in.
    """

    scan: RayScan
    polar_depth: np.ndarray
    context: Context
    exact_context: Context
    motion: SelfMotion | None = None


class Eye:
    """The simulated visual system: ``observe(world, pose, rng) -> Observation``."""

    def __init__(self, params: VisionParams | None = None) -> None:
        self.params = params or VisionParams()
        self._angles = self.params.angles
        self._cue_params = self.params.cue_params

    def scan(self, world: World, pose: Pose) -> RayScan:
        """Cast the eye's rays from ``pose`` (noise-free)."""
        return cast_rays(world, pose.x, pose.y, pose.heading, self._angles, self.params.max_range)

    def observe(self, world: World, pose: Pose, rng: np.random.Generator) -> Observation:
        """Render the view from ``pose``: rays, polar image, exact and perceived contexts."""
        p = self.params
        scan = self.scan(world, pose)
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        nw = scan.normals
        ego_normals = np.empty_like(nw)
        ego_normals[:, 0] = c * nw[:, 0] + s * nw[:, 1]
        ego_normals[:, 1] = -s * nw[:, 0] + c * nw[:, 1]
        exact = _face_cues_unchecked(
            scan.angles, scan.ranges, scan.colours, scan.face_ids, scan.face_u, ego_normals,
            self._cue_params,
        )  # fmt: skip
        ray_noise = rng.standard_normal(scan.ranges.shape[0])
        noisy_ranges = np.maximum(scan.ranges * (1.0 + p.depth_noise * ray_noise), 0.0)
        polar_depth = encode_depth(noisy_ranges, p.depth_scale, p.depth_levels)
        context = perceive(exact, rng, p.depth_scale, p.depth_levels, p.angle_noise, p.depth_noise)
        return Observation(scan, polar_depth, context, exact)
