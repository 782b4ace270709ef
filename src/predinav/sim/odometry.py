"""Simulated self-motion sensors: wheel odometry (with a robot's gyro) or a phone's gyro alone.

``Odometry.measure(before, after)`` turns the agent's true movement between two views into the
``SelfMotion`` a sensor would report: the translation scaled by an unknown scale error and blurred
by per-step noise, the turn blurred by per-step noise and shifted by a gyro's slowly wandering
bias. The deviations it reports are the sensor's nominal per-step noise only: a real sensor knows
neither its scale error nor its bias (else it would remove them), and that is what makes pure
dead reckoning drift.

The odometry draws from a generator of its own, so that switching it on leaves the vision noise,
hence every view of a run, exactly as it was.

Units: BU and degrees per step (the simulator has no clock). At the bundled scenarios' 0.05 BU per
step, reading 1 BU as 1 m and a step as 0.1 s (a walking pace of 0.5 m/s), 0.01 degree per step
is 0.1 degree/s and a bias of 1e-3 degree per step is 36 degrees per hour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Literal

import numpy as np

from predinav.errors import PredinavError
from predinav.self_motion import SelfMotion
from predinav.sim.agent import Pose

OdometryKind = Literal["wheel", "imu"]
ODOMETRY_KINDS: tuple[str, ...] = ("wheel", "imu")

ODOMETRY_STREAM = 0x6F646F
"""The spawn key (``"odo"`` in ASCII) that separates the odometry's random stream from the
simulation's vision stream of the same seed."""

_KIND_DEFAULTS: dict[str, dict[str, float]] = {
    # Wheel encoders for the distance, the turn from the robot's own MEMS gyro (as on most
    # wheeled robots: a turn from wheel differencing slips far more). 2 % scale: a wheel radius
    # off by tyre wear or load; 1 % per-step distance noise: encoder quantisation and slip; the
    # gyro: 1 % of each turn (scale-factor non-linearity), 0.01 deg per step of white noise
    # (about 2 deg/sqrt(h)), a turn-on bias of 1e-3 deg per step (36 deg/h) that wanders by
    # 2e-5 deg per step per sqrt(step).
    "wheel": {
        "scale_error": 0.02,
        "forward_noise": 0.01,
        "forward_floor": 2e-4,
        "turn_noise": 0.01,
        "turn_floor_deg": 0.01,
        "bias_initial_deg": 1e-3,
        "bias_walk_deg": 2e-5,
    },
    # A phone's gyro alone (no distance): a consumer MEMS part, noisier and with twice the
    # residual turn-on bias after the phone's at-rest calibration, wandering faster.
    "imu": {
        "scale_error": 0.0,
        "forward_noise": 0.0,
        "forward_floor": 0.0,
        "turn_noise": 0.02,
        "turn_floor_deg": 0.02,
        "bias_initial_deg": 2e-3,
        "bias_walk_deg": 5e-5,
    },
}


class OdometryError(PredinavError, ValueError):
    """Odometry parameters out of range, or a seed the odometry cannot derive its own from."""


@dataclass(frozen=True)
class OdometryParams:
    """What the simulated self-motion sensor measures and how badly. A field left None takes the
    kind's default (``OdometryParams.defaults(kind)``; the reasons are in this module's source).

    - ``kind``: ``"wheel"`` (distance and turn) or ``"imu"`` (a gyro: the turn only; the
      translation fields are then unused).
    - ``scale_error``: the measured translation is (1 + scale_error) times the true one (2 %
      for wheels; in (-0.5, 0.5)).
    - ``forward_noise``, ``forward_floor``: per-step standard deviation of each translation
      component, ``forward_noise`` times the step's distance plus ``forward_floor`` BU (a floor,
      so that no measurement claims to be exact and a filter never trusts it absolutely).
    - ``turn_noise``, ``turn_floor_deg``: per-step standard deviation of the turn,
      ``turn_noise`` times the step's turn plus ``turn_floor_deg`` degrees.
    - ``bias_initial_deg``: standard deviation of the gyro's bias at the start, degrees per
      step; ``bias_walk_deg``: the bias then does a random walk with this standard deviation
      per step (degrees per step, per sqrt(step)). The bias is added to every measured turn
      and never reported in ``sigma_turn``.
    """

    kind: OdometryKind = "wheel"
    scale_error: float | None = None
    forward_noise: float | None = None
    forward_floor: float | None = None
    turn_noise: float | None = None
    turn_floor_deg: float | None = None
    bias_initial_deg: float | None = None
    bias_walk_deg: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ODOMETRY_KINDS:
            kinds = ", ".join(ODOMETRY_KINDS)
            raise OdometryError(f"OdometryParams.kind must be one of {kinds}, got {self.kind!r}")
        defaults = _KIND_DEFAULTS[self.kind]
        for f in fields(self):
            if f.name == "kind":
                continue
            v = getattr(self, f.name)
            v = defaults[f.name] if v is None else v
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise OdometryError(f"OdometryParams.{f.name} must be a finite number, got {v!r}")
            v = float(v)
            if f.name == "scale_error":
                if not -0.5 < v < 0.5:
                    raise OdometryError(
                        f"OdometryParams.scale_error must be in (-0.5, 0.5), got {v!r}"
                    )
            elif v < 0.0:
                raise OdometryError(f"OdometryParams.{f.name} must be >= 0, got {v!r}")
            object.__setattr__(self, f.name, v)

    @classmethod
    def defaults(cls, kind: OdometryKind = "wheel") -> OdometryParams:
        """The kind's realistic defaults."""
        return cls(kind=kind)

    @classmethod
    def exact(cls, kind: OdometryKind = "wheel") -> OdometryParams:
        """A perfect sensor of the kind: no scale error, no noise, no bias (for tests)."""
        return cls(kind=kind, **dict.fromkeys(_KIND_DEFAULTS[kind], 0.0))

    @property
    def measures_translation(self) -> bool:
        """Whether the sensor measures the translation (wheels) or the turn alone (a gyro)."""
        return self.kind == "wheel"

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def odometry_seed(
    seed: int | np.random.SeedSequence | np.random.Generator | None,
) -> np.random.SeedSequence | None:
    """The odometry's seed derived from a simulation's seed: the same entropy, one spawn key
    further (``ODOMETRY_STREAM``), so the two streams are independent and the vision stream is
    untouched. None stays None (fresh entropy)."""
    if seed is None:
        return None
    if isinstance(seed, np.random.Generator):
        seq = seed.bit_generator.seed_seq
        if not isinstance(seq, np.random.SeedSequence):
            raise OdometryError("the odometry needs a generator made from a SeedSequence")
    elif isinstance(seed, np.random.SeedSequence):
        seq = seed
    else:
        seq = np.random.SeedSequence(seed)
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, ODOMETRY_STREAM))


class Odometry:
    """A seeded self-motion sensor: ``measure(before, after) -> SelfMotion``, one call per
    step. Same parameters, seed and poses: the same measurements, bit for bit."""

    def __init__(
        self,
        params: OdometryParams | None = None,
        seed: int | np.random.SeedSequence | np.random.Generator | None = 0,
    ) -> None:
        self.params = params or OdometryParams()
        self.rng = np.random.default_rng(seed)
        self.bias = math.radians(self.params.bias_initial_deg) * float(self.rng.standard_normal())
        """The gyro's bias now (rad per step): unknown to whoever reads the measurements."""

    def measure(self, before: Pose, after: Pose) -> SelfMotion:
        """The noisy movement from ``before`` to ``after`` (in ``before``'s frame) with the
        sensor's nominal per-step deviations. The bias first takes its step of the walk."""
        p = self.params
        true = SelfMotion.between(
            (before.x, before.y, before.heading), (after.x, after.y, after.heading)
        )
        rng = self.rng
        self.bias += math.radians(p.bias_walk_deg) * float(rng.standard_normal())
        sigma_turn = p.turn_noise * abs(true.turn) + math.radians(p.turn_floor_deg)
        if not p.measures_translation:
            turn = true.turn + self.bias + sigma_turn * float(rng.standard_normal())
            return SelfMotion.turn_only(turn, sigma_turn)
        distance = math.hypot(true.forward, true.lateral)
        sigma_t = p.forward_noise * distance + p.forward_floor
        n_forward, n_lateral, n_turn = (float(v) for v in rng.standard_normal(3))
        gain = 1.0 + p.scale_error
        return SelfMotion(
            forward=gain * true.forward + sigma_t * n_forward,
            lateral=gain * true.lateral + sigma_t * n_lateral,
            turn=true.turn + self.bias + sigma_turn * n_turn,
            sigma_forward=sigma_t,
            sigma_lateral=sigma_t,
            sigma_turn=sigma_turn,
        )
