"""Self-motion: what odometry or an inertial sensor measured since the last step.

Like the Context, this is a type the simulator, real logs and the model share. A ``SelfMotion``
is the movement from the agent's pose at the previous step to its pose now, expressed in the
agent's frame at the previous step (x forward, y to the left, BU; turns counter-clockwise, rad),
with the standard deviation of each component. An inertial sensor (a gyro) measures the turn only:
``forward`` and ``lateral`` are then None, and the model keeps its own estimate of the movement
for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from predinav.errors import PredinavError


class SelfMotionError(PredinavError, ValueError):
    """A self-motion measurement is malformed (a non-finite value, a negative deviation)."""


@dataclass(frozen=True)
class SelfMotion:
    """The movement since the last step in the agent's previous frame, with its uncertainty."""

    forward: float | None
    """BU moved along the previous heading (None: not measured, e.g. a gyro alone)."""
    lateral: float | None = 0.0
    """BU moved to the left of the previous heading (None: not measured)."""
    turn: float = 0.0
    """Radians turned, counter-clockwise."""
    sigma_forward: float = 0.0
    """Standard deviation of ``forward`` (BU)."""
    sigma_lateral: float = 0.0
    """Standard deviation of ``lateral`` (BU)."""
    sigma_turn: float = 0.0
    """Standard deviation of ``turn`` (rad)."""

    def __post_init__(self) -> None:
        for name in ("forward", "lateral"):
            v = getattr(self, name)
            if v is not None:
                _check_finite(name, v)
                object.__setattr__(self, name, float(v))
        _check_finite("turn", self.turn)
        object.__setattr__(self, "turn", float(self.turn))
        for name in ("sigma_forward", "sigma_lateral", "sigma_turn"):
            v = _check_finite(name, getattr(self, name))
            if v < 0.0:
                raise SelfMotionError(f"self-motion {name} must be >= 0, got {v!r}")
            object.__setattr__(self, name, v)
        if (self.forward is None) != (self.lateral is None):
            raise SelfMotionError(
                "self-motion forward and lateral are measured together or not at all "
                f"(forward={self.forward!r}, lateral={self.lateral!r})"
            )

    @property
    def translation_measured(self) -> bool:
        """Whether the translation was measured (odometry), not only the turn (a gyro)."""
        return self.forward is not None

    @classmethod
    def between(
        cls,
        before: tuple[float, float, float],
        after: tuple[float, float, float],
        *,
        sigma_forward: float = 0.0,
        sigma_lateral: float = 0.0,
        sigma_turn: float = 0.0,
    ) -> SelfMotion:
        """The exact movement between two poses (x, y, heading) in one frame."""
        x0, y0, h0 = (float(v) for v in before)
        x1, y1, h1 = (float(v) for v in after)
        dx, dy = x1 - x0, y1 - y0
        c, s = math.cos(h0), math.sin(h0)
        turn = math.remainder(h1 - h0, 2.0 * math.pi)
        return cls(
            forward=c * dx + s * dy,
            lateral=-s * dx + c * dy,
            turn=turn,
            sigma_forward=sigma_forward,
            sigma_lateral=sigma_lateral,
            sigma_turn=sigma_turn,
        )

    @classmethod
    def turn_only(cls, turn: float, sigma_turn: float = 0.0) -> SelfMotion:
        """A gyro's measurement: the turn, no translation."""
        return cls(forward=None, lateral=None, turn=turn, sigma_turn=sigma_turn)

    def apply(self, pose: tuple[float, float, float]) -> tuple[float, float, float]:
        """The pose (x, y, heading) reached from ``pose`` by this movement (dead reckoning; a
        turn-only measurement turns in place)."""
        x, y, h = (float(v) for v in pose)
        f = self.forward or 0.0
        lat = self.lateral or 0.0
        c, s = math.cos(h), math.sin(h)
        return x + c * f - s * lat, y + s * f + c * lat, h + self.turn


def _check_finite(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SelfMotionError(f"self-motion {name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise SelfMotionError(f"self-motion {name} must be finite, got {v!r}")
    return v
